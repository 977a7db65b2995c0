"""Scene files: JSON lines, one scene per line (see :mod:`scenegen.scene` for the form).

Reading a bad file raises :class:`~scenegen.scene.SceneFormatError` naming the file, the line
and the field. Writing flushes each line as it is produced, so a long run that is interrupted
keeps every scene it finished (:class:`SceneWriter`).
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import IO

from scenegen.scene import Scene, SceneFormatError

__all__ = ["SceneWriter", "dumps_scene", "iter_scenes", "load_scenes", "save_scenes"]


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
    stream: IO[str]
    own = name != "-"
    stream = open(path, encoding="utf-8") if own else sys.stdin  # noqa: SIM115
    try:
        for lineno, line in enumerate(stream, start=1):
            if not line.strip():
                continue
            try:
                d = json.loads(line)
            except json.JSONDecodeError as e:
                raise SceneFormatError(
                    f"invalid JSON ({e.msg} at column {e.colno})", None, name, lineno
                ) from None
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
    """Append scenes to a JSON-lines file, flushing each line as it is written.

    Use as a context manager; ``path="-"`` writes to standard output.
    """

    def __init__(self, path: str | os.PathLike[str], append: bool = False) -> None:
        self.path = str(path)
        self._own = self.path != "-"
        if self._own:
            Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        self._f: IO[str] = (
            open(path, "a" if append else "w", encoding="utf-8")  # noqa: SIM115
            if self._own
            else sys.stdout
        )
        self.count = 0

    def write(self, scene: Scene) -> None:
        """Write one scene as one line and flush it."""
        self.write_line(dumps_scene(scene))

    def write_line(self, line: str) -> None:
        """Write one already serialised scene (see :func:`dumps_scene`) and flush it."""
        self._f.write(line + "\n")
        self._f.flush()
        self.count += 1

    def close(self) -> None:
        """Close the file (standard output is only flushed)."""
        if self._own:
            self._f.close()
        else:
            self._f.flush()

    def __enter__(self) -> SceneWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def save_scenes(path: str | os.PathLike[str], scenes: Iterable[Scene]) -> int:
    """Write scenes to a JSON-lines file, one per line, flushing as it goes.

    Args:
        path: Output file (parents are created), or ``-`` for standard output.
        scenes: The scenes.

    Returns:
        The number of scenes written.
    """
    with SceneWriter(path) as w:
        for s in scenes:
            w.write(s)
        return w.count
