"""The exceptions of :mod:`scenegen`: one root, built-in types as mixins.

Every error the package raises on purpose for its own reasons derives from
:class:`ScenegenError`, so a caller can catch the family (``except ScenegenError``) or the kind
(``except ValueError``, ``except KeyError``); the command line prints any of them as one line.
Modelled on ``botorch/exceptions/errors.py``.
"""

from __future__ import annotations

__all__ = [
    "OracleError",
    "OutputExistsError",
    "Retry",
    "SamplerError",
    "SceneFormatError",
    "ScenegenError",
    "SettleError",
    "UnknownOracleError",
]


class ScenegenError(Exception):
    """The root of scenegen's exceptions."""


class SceneFormatError(ScenegenError, ValueError):
    """A scene (or a scene file) is malformed.

    Attributes:
        message: What is wrong, without the location.
        field: Path of the offending field, e.g. ``objects[2].radius`` (``None`` if global).
        path: File the scene came from, if any.
        line: 1-based line number in that file, if any.
    """

    def __init__(
        self,
        message: str,
        field: str | None = None,
        path: str | None = None,
        line: int | None = None,
    ) -> None:
        self.message = message
        self.field = field
        self.path = path
        self.line = line
        super().__init__(self._text())

    def _text(self) -> str:
        where = []
        if self.path is not None:
            where.append(str(self.path))
        if self.line is not None:
            where.append(f"line {self.line}")
        if self.field is not None:
            where.append(f"field '{self.field}'")
        return f"{', '.join(where)}: {self.message}" if where else self.message

    def located(self, path: str, line: int) -> SceneFormatError:
        """The same error, with the file and line filled in."""
        return SceneFormatError(self.message, self.field, path, line)


class OutputExistsError(ScenegenError, FileExistsError):
    """An output file that exists already, which is replaced only when asked to."""


class OracleError(ScenegenError, ValueError):
    """A symbol is undefined for the given objects (e.g. ``upright`` of a ball)."""


class UnknownOracleError(OracleError, KeyError):
    """A symbol that has no oracle (:data:`scenegen.oracles.ORACLES`).

    Also an :class:`OracleError` (the query cannot be answered) and a :class:`KeyError` (a
    failed look-up by name).
    """

    def __str__(self) -> str:  # KeyError quotes its message; keep it one plain line
        return str(self.args[0]) if self.args else ""


class SamplerError(ScenegenError, RuntimeError):
    """A sampler found no steady scene within its budget of draws."""


class SettleError(ScenegenError, RuntimeError):
    """The settle rules could not make a scene steady (e.g. no free spot left on the table)."""


class Retry(ScenegenError):  # noqa: N818 - control flow inside the samplers, not a failure
    """Raised inside a sampler to start the scene over (the caller retries).

    Also what :func:`scenegen.samplers.placement.free_spot` raises when it finds no free spot.
    """
