"""Scenes as glTF 2.0 binaries (GLB) for 3-D viewers: the table and each object, named.

::

    data = scene_glb(scene, highlight=scene.query.args)   # bytes of a .glb file

The meshes are :func:`scenegen.render.object_mesh`'s (the PNG pictures' own triangles), in
the colours of :func:`~scenegen.render.object_color` (sRGB, as matplotlib's, written as the
linear ``baseColorFactor`` that glTF wants: :func:`srgb_to_linear`), exported by
:mod:`trimesh`'s glTF writer. Each object is one node *named by its scene name* (``"s1"``,
``"b1"``), so a viewer (the teaching page) or a test finds it by name; the table top is the
node :data:`TABLE_NODE`, a thin slab whose top face is the plane ``z = 0``. The highlighted
objects (a question's arguments) glow: their material's ``emissiveFactor`` is
:data:`HIGHLIGHT_EMISSIVE`, the others' is black. Each mesh's ``extras`` hold ``object`` (its
scene name), ``kind``, ``label`` (a readable name, where given) and ``highlighted``.

glTF is y-up and the scenes are z-up (metres, the table top at ``z = 0``): the vertices are
written in glTF's frame, ``(x, y, z)`` of the scene becoming ``(x, z, -y)``
(:data:`Z_UP_TO_Y_UP`, a rotation of -90 degrees about x). No normals are written, so a
viewer shades each triangle flat, as the PNG pictures are.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray
from trimesh.visual.material import PBRMaterial

from scenegen.render import TABLE_COLOR, object_color, object_mesh
from scenegen.scene import Scene

__all__ = [
    "HIGHLIGHT_EMISSIVE",
    "TABLE_NODE",
    "TABLE_THICKNESS",
    "Z_UP_TO_Y_UP",
    "glb_json",
    "scene_glb",
    "scene_trimesh",
    "srgb_to_linear",
]

HIGHLIGHT_EMISSIVE: tuple[float, float, float] = (0.2, 0.13, 0.0)
"""``emissiveFactor`` (linear RGB) of the highlighted objects: an amber glow."""

TABLE_NODE = "_table"
"""Name of the table top's node (scene objects may not use it)."""

TABLE_THICKNESS = 0.02
"""Thickness (m) of the slab drawn for the table top, below ``z = 0``."""

Z_UP_TO_Y_UP: NDArray[np.float64] = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
"""Homogeneous transform (``4 x 4``) from the scenes' z-up frame to glTF's y-up frame."""

_GLB_MAGIC = 0x46546C67  # "glTF"
_JSON_CHUNK = 0x4E4F534A  # "JSON"


def srgb_to_linear(rgb: Iterable[float]) -> tuple[float, ...]:
    """Colour components from sRGB (a colour as named) to linear (glTF's), all in ``[0, 1]``.

    Example:
        >>> [round(c, 4) for c in srgb_to_linear((1.0, 0.5, 0.0))]
        [1.0, 0.214, 0.0]
    """
    return tuple(c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in rgb)


def _material(
    name: str, rgb: tuple[float, float, float], glow: bool, roughness: float = 0.75
) -> PBRMaterial:
    """A plain (non-metallic) glTF material of one colour."""
    return PBRMaterial(
        name=name,
        baseColorFactor=[*(float(c) for c in srgb_to_linear(rgb)), 1.0],
        emissiveFactor=list(HIGHLIGHT_EMISSIVE) if glow else [0.0, 0.0, 0.0],
        metallicFactor=0.0,
        roughnessFactor=roughness,
    )


def scene_trimesh(
    scene: Scene,
    *,
    highlight: Iterable[str] = (),
    labels: Mapping[str, str] | None = None,
    table: bool = True,
) -> trimesh.Scene:
    """A scene as a :class:`trimesh.Scene` in glTF's y-up frame, one named node per object.

    Args:
        scene: The scene.
        highlight: Names of the objects that glow (:data:`HIGHLIGHT_EMISSIVE`), typically
            ``scene.query.args``.
        labels: Readable names by scene name (written to each mesh's ``extras``), or
            ``None``.
        table: Whether to add the table top (node :data:`TABLE_NODE`).

    Returns:
        The trimesh scene; its geometry and node names are the objects' scene names.

    Raises:
        ValueError: If ``highlight`` names an object the scene does not have, or an object
            is named :data:`TABLE_NODE`.
    """
    marked = set(highlight)
    unknown = sorted(marked - set(scene.names))
    if unknown:
        raise ValueError(
            f"highlight names no object of the scene: {unknown} (names: {scene.names})"
        )
    if table and TABLE_NODE in scene.names:
        raise ValueError(f"an object is named {TABLE_NODE!r}, the table's node")
    out = trimesh.Scene()
    if table:
        x, y = (float(e) for e in scene.table.extents)
        slab = trimesh.creation.box(extents=[x, y, TABLE_THICKNESS])
        slab.apply_translation([0.0, 0.0, -0.5 * TABLE_THICKNESS])
        slab.apply_transform(Z_UP_TO_Y_UP)
        slab.visual = trimesh.visual.TextureVisuals(
            material=_material(TABLE_NODE, TABLE_COLOR, False, roughness=0.9)
        )
        slab.metadata = {"object": TABLE_NODE, "highlighted": False}
        out.add_geometry(slab, node_name=TABLE_NODE, geom_name=TABLE_NODE)
    for obj in scene.objects:
        mesh = object_mesh(obj)
        mesh.apply_transform(Z_UP_TO_Y_UP)
        glow = obj.name in marked
        mesh.visual = trimesh.visual.TextureVisuals(
            material=_material(obj.name, object_color(obj), glow)
        )
        extras: dict[str, Any] = {"object": obj.name, "kind": obj.kind, "highlighted": glow}
        if labels is not None and obj.name in labels:
            extras["label"] = labels[obj.name]
        mesh.metadata = extras
        out.add_geometry(mesh, node_name=obj.name, geom_name=obj.name)
    return out


def scene_glb(
    scene: Scene,
    *,
    highlight: Iterable[str] = (),
    labels: Mapping[str, str] | None = None,
    table: bool = True,
) -> bytes:
    """A scene as a GLB file (binary glTF 2.0): :func:`scene_trimesh`, exported.

    Args:
        scene: The scene.
        highlight: Names of the objects that glow, typically ``scene.query.args``.
        labels: Readable names by scene name (in each mesh's ``extras``), or ``None``.
        table: Whether to add the table top.

    Returns:
        The bytes of the ``.glb`` file.

    Raises:
        ValueError: As :func:`scene_trimesh`.

    Example:
        >>> from scenegen.samplers import sample_scenes
        >>> scene = next(sample_scenes("on", 1, seed=0))
        >>> doc = glb_json(scene_glb(scene, highlight=scene.query.args))
        >>> sorted(n["name"] for n in doc["nodes"] if "mesh" in n) == sorted(
        ...     [*scene.names, TABLE_NODE])
        True
    """
    data = scene_trimesh(scene, highlight=highlight, labels=labels, table=table).export(
        file_type="glb"
    )
    return bytes(data)


def glb_json(data: bytes) -> dict[str, Any]:
    """The JSON chunk of a GLB file (nodes, meshes, materials, ...), as a dict.

    Args:
        data: The bytes of a ``.glb`` file.

    Returns:
        The parsed glTF JSON.

    Raises:
        ValueError: If ``data`` is not a GLB file (magic, version 2, first chunk JSON).
    """
    if len(data) < 20:
        raise ValueError(f"not a GLB file: {len(data)} bytes")
    magic, version, length = struct.unpack_from("<III", data, 0)
    chunk_length, chunk_type = struct.unpack_from("<II", data, 12)
    if magic != _GLB_MAGIC or version != 2 or chunk_type != _JSON_CHUNK:
        raise ValueError("not a GLB file (glTF 2.0 binary with a JSON chunk first)")
    if length != len(data) or 20 + chunk_length > len(data):
        raise ValueError(f"GLB file of {len(data)} bytes says {length}: truncated")
    return json.loads(data[20 : 20 + chunk_length])
