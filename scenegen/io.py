"""Scene files: JSON lines, one scene per line (see :mod:`scenegen.scene` for the form).

Reading a bad file raises :class:`~scenegen.scene.SceneFormatError` naming the file, the line
and the field. Writing (:class:`SceneWriter`) goes to a temporary file beside the output,
flushed line by line, which is synced and renamed into place once complete: an existing file
is never cut short, and is replaced only when asked to. A run that is interrupted keeps every
scene it finished, in ``OUTPUT.partial``.
"""

from __future__ import annotations

import errno
import json
import os
import sys
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import IO

from scenegen.errors import OutputExistsError
from scenegen.scene import Scene, SceneFormatError

__all__ = [
    "SceneWriter",
    "dumps_scene",
    "iter_scenes",
    "load_scenes",
    "prepare_output",
    "save_scenes",
]


def dumps_scene(scene: Scene) -> str:
    """One scene as a single JSON line (no trailing newline, keys in a fixed order)."""
    return json.dumps(scene.to_dict(), separators=(", ", ": "), allow_nan=False)


def iter_scenes(path: str | os.PathLike[str]) -> Iterator[Scene]:
    """Yield the scenes of a JSON-lines file one at a time (blank lines are skipped).

    Args:
        path: The file, or ``-`` for standard input.

    Yields:
        Scenes in file order.

    Raises:
        SceneFormatError: On the first bad line, naming file, line and field.
    """
    name = str(path)
    own = name != "-"
    # bytes, decoded line by line, so that a line that is not UTF-8 is named like any other
    stream: IO[bytes] | IO[str] = (
        open(path, "rb") if own else getattr(sys.stdin, "buffer", sys.stdin)  # noqa: SIM115
    )
    try:
        for lineno, raw in enumerate(stream, start=1):
            try:
                line = raw.decode("utf-8") if isinstance(raw, bytes) else raw
            except UnicodeDecodeError as e:
                raise SceneFormatError(f"not UTF-8 text ({e.reason})", None, name, lineno) from None
            if not line.strip():
                continue
            try:
                d = json.loads(line)
            except json.JSONDecodeError as e:
                raise SceneFormatError(
                    f"invalid JSON ({e.msg} at column {e.colno})", None, name, lineno
                ) from None
            except RecursionError:
                raise SceneFormatError("JSON nested too deeply", None, name, lineno) from None
            try:
                yield Scene.from_dict(d)
            except SceneFormatError as e:
                raise e.located(name, lineno) from None
    finally:
        if own:
            stream.close()


def load_scenes(path: str | os.PathLike[str]) -> list[Scene]:
    """Read every scene of a JSON-lines file.

    Args:
        path: The file, or ``-`` for standard input.

    Returns:
        The scenes in file order.

    Raises:
        SceneFormatError: Naming the file, the line and the field of the first problem.
    """
    return list(iter_scenes(path))


class SceneWriter:
    """Write scenes to a JSON-lines file, flushing each line as it is written.

    Use as a context manager. The lines go to a temporary file in the output's folder; when
    the block ends normally that file is synced and renamed to ``path`` (so a reader never
    sees half a file, and an existing file stays whole until the new one is complete). When
    the block raises (an error, Ctrl-C), the scenes written so far are kept in
    ``path + ".partial"`` (:attr:`partial`) and ``path`` is left as it was. ``path="-"``
    writes to standard output; ``append=True`` appends to ``path`` in place.

    Args:
        path: The output file (its folder is created), or ``-``.
        append: Append to an existing file instead of writing a new one.
        overwrite: Whether an existing ``path`` may be replaced.

    Raises:
        OutputExistsError: ``path`` exists and ``overwrite`` is false.
        OSError: The folder cannot be created or written (before anything is written).
    """

    def __init__(
        self, path: str | os.PathLike[str], append: bool = False, overwrite: bool = True
    ) -> None:
        self.path = str(path)
        self.count = 0
        self.partial: str | None = None
        self._own = self.path != "-"
        self._tmp: str | None = None
        if not self._own:
            self._f: IO[str] = sys.stdout
            return
        target = Path(self.path)
        prepare_output(target, overwrite=overwrite or append)
        if append:
            self._f = open(target, "a", encoding="utf-8")  # noqa: SIM115 - closed in close()
            return
        fd, self._tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
        os.chmod(self._tmp, 0o666 & ~_umask())  # as open() would have made it
        self._f = os.fdopen(fd, "w", encoding="utf-8")

    @property
    def file(self) -> str:
        """The file the lines go to now: the temporary one until :meth:`close`, or ``path``."""
        return self._tmp if self._tmp is not None else self.path

    def write(self, scene: Scene) -> None:
        """Write one scene as one line and flush it."""
        self.write_line(dumps_scene(scene))

    def write_line(self, line: str) -> None:
        """Write one already serialised scene (see :func:`dumps_scene`) and flush it."""
        self._f.write(line + "\n")
        self._f.flush()
        self.count += 1

    def close(self, complete: bool = True) -> None:
        """Finish the file: rename it into place, or keep it as ``.partial`` if incomplete.

        Args:
            complete: Whether every scene was written (``False`` keeps :attr:`partial`).
        """
        if not self._own:
            self._f.flush()
            return
        if self._f.closed:
            return
        if self._tmp is None:  # appending in place
            self._f.close()
            return
        os.fsync(self._f.fileno())
        self._f.close()
        if complete:
            os.replace(self._tmp, self.path)
        else:
            self.partial = self.path + ".partial"
            os.replace(self._tmp, self.partial)
        self._tmp = None

    def __enter__(self) -> SceneWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close(complete=exc_type is None)


def prepare_output(path: Path, overwrite: bool) -> None:
    """Check that a file can be written at ``path`` and create its folder.

    Args:
        path: The output file.
        overwrite: Whether an existing file may be replaced.

    Raises:
        IsADirectoryError: ``path`` is a folder.
        NotADirectoryError: A parent of ``path`` is a file.
        OutputExistsError: ``path`` exists and ``overwrite`` is false.
        OSError: The folder cannot be created.
    """
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, "is a folder, not a file", str(path))
    if path.exists() and not overwrite:
        raise OutputExistsError(f"{path} exists; pass --overwrite to replace it")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise NotADirectoryError(errno.ENOTDIR, f"{parent} is a file", str(path))
            break
    path.parent.mkdir(parents=True, exist_ok=True)


def _umask() -> int:
    """The process's file-mode creation mask."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def save_scenes(
    path: str | os.PathLike[str], scenes: Iterable[Scene], overwrite: bool = True
) -> int:
    """Write scenes to a JSON-lines file, one per line (see :class:`SceneWriter`).

    Args:
        path: Output file (parents are created), or ``-`` for standard output.
        scenes: The scenes.
        overwrite: Whether an existing file may be replaced.

    Returns:
        The number of scenes written.

    Raises:
        OutputExistsError: ``path`` exists and ``overwrite`` is false.
    """
    with SceneWriter(path, overwrite=overwrite) as w:
        for s in scenes:
            w.write(s)
        return w.count
