"""What the teaching page loads besides its HTML: the question's 3-D model and three.js.

- :func:`question_glb`: the scene of a question as a GLB (binary glTF) file, exported by
  :func:`scenegen.gltf.scene_glb`; one node per object named by its scene name (``"s1"``),
  the question's arguments glowing, the readable names (``"ball 1"``) in the meshes'
  ``extras``. The page draws it with three.js, orbit controls around the objects.
- :func:`static_file`: the files of three.js that the package ships
  (``torchsym/teach/static/vendor/three/``, copied unchanged from the npm package ``three``
  at :data:`THREE_VERSION` with its LICENSE), by their path under :data:`STATIC_PREFIX`.
  Only files that are shipped are served, looked up by exact name: a path with ``..``,
  a folder or anything else is not found. The page needs no network.
"""

from __future__ import annotations

import functools
import re
from importlib import resources
from importlib.resources.abc import Traversable

from scenegen.gltf import scene_glb
from torchsym.teach.questions import Question, object_labels

__all__ = [
    "MIME_TYPES",
    "STATIC_PREFIX",
    "THREE_VERSION",
    "question_glb",
    "static_file",
    "static_files",
]

THREE_VERSION = "0.187.0"
"""The version of the npm package ``three`` whose files are shipped."""

STATIC_PREFIX = "/static/"
"""Where the server serves the shipped files: ``/static/vendor/three/three.module.js``."""

MIME_TYPES: dict[str, str] = {
    ".js": "text/javascript; charset=utf-8",
    ".md": "text/plain; charset=utf-8",
    "": "text/plain; charset=utf-8",  # LICENSE
}
"""Content types of the served files by suffix; a module script needs a JavaScript type."""

_VENDOR = "vendor"
_PATH = re.compile(r"^[A-Za-z0-9_.-]+(/[A-Za-z0-9_.-]+)*$")


def question_glb(question: Question) -> bytes:
    """The scene of a question as a GLB file, its arguments highlighted.

    Args:
        question: The question on screen.

    Returns:
        The bytes of the ``.glb`` (nodes named by the objects' scene names, the
        arguments' materials emissive: :data:`scenegen.gltf.HIGHLIGHT_EMISSIVE`).
    """
    scene = question.situation.scene
    return scene_glb(scene, highlight=question.situation.args, labels=object_labels(scene))


def _walk(folder: Traversable, prefix: str) -> dict[str, Traversable]:
    out: dict[str, Traversable] = {}
    for entry in folder.iterdir():
        name = f"{prefix}{entry.name}"
        if entry.is_dir():
            out.update(_walk(entry, name + "/"))
        elif entry.is_file() and entry.name.rsplit(".", 1)[-1] in ("js", "md", "LICENSE"):
            out[name] = entry
    return out


@functools.cache
def static_files() -> dict[str, Traversable]:
    """The files served under :data:`STATIC_PREFIX`, by their path (``vendor/three/...``)."""
    root = resources.files("torchsym.teach").joinpath("static").joinpath(_VENDOR)
    if not root.is_dir():
        return {}
    return _walk(root, f"{_VENDOR}/")


def static_file(path: str) -> tuple[bytes, str] | None:
    """A shipped file by its URL path, with its content type.

    Args:
        path: The request's path, e.g. ``"/static/vendor/three/three.module.js"``.

    Returns:
        ``(content, content_type)``, or ``None`` when no shipped file has this path (also
        for any path with ``.`` or ``..`` segments, a folder, or characters outside
        ``[A-Za-z0-9_.-/]``).
    """
    if not path.startswith(STATIC_PREFIX):
        return None
    rel = path[len(STATIC_PREFIX) :]
    if _PATH.fullmatch(rel) is None or any(p in (".", "..") for p in rel.split("/")):
        return None
    entry = static_files().get(rel)
    if entry is None:
        return None
    name = rel.rsplit("/", 1)[-1]
    suffix = f".{name.rsplit('.', 1)[1]}" if "." in name else ""
    return entry.read_bytes(), MIME_TYPES.get(suffix, "application/octet-stream")
