"""The simulated teacher: one geometric definition per symbol.

- ``upright(X)``: the angle between X's main axis (a cylinder's axis, a box's longest edge)
  and the vertical is at most 10°. Undefined for balls, trays and boxes without a unique
  longest edge (cubes, square plates): :class:`OracleError`, not a guess.
- ``close(X, Y)``: the distance between the two centres is at most 0.15 m.
- ``on(X, Y)``: X rests on Y: they touch (surface distance at most ``tol.on_touch``, 5 mm),
  X's centre lies above Y's top surface (the highest point of Y), and X would not be supported
  by the table alone (:func:`scenegen.stability.supported_by_table_alone`).
- ``inside(X, Y)``: Y is a tray and X's centre lies within the tray's inner volume: inside the
  walls, above the floor, below the rim. False when Y is not a tray.

``holds(symbol, scene, *names)`` dispatches by name; :data:`ORACLES` lists the symbols and
their arities (an unknown symbol raises :class:`~scenegen.errors.UnknownOracleError`). Every
oracle takes a :class:`~scenegen.scene.Scene` and object names.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from scenegen.collision import signed_distance
from scenegen.errors import OracleError, UnknownOracleError
from scenegen.scene import Scene
from scenegen.shapes import Tray
from scenegen.stability import supported_by_table_alone
from scenegen.tolerance import tol

__all__ = [
    "CLOSE_DISTANCE",
    "ORACLES",
    "UPRIGHT_ANGLE",
    "Oracle",
    "OracleRegistry",
    "close",
    "has_main_axis",
    "holds",
    "inside",
    "on",
    "upright",
]

UPRIGHT_ANGLE = math.radians(10.0)
"""Largest tilt of the main axis from the vertical for ``upright`` (radians)."""
CLOSE_DISTANCE = 0.15
"""Largest centre distance for ``close`` (metres)."""


def _distinct(symbol: str, x: str, y: str) -> None:
    if x == y:
        raise OracleError(f"{symbol}({x},{y}): the two arguments must be different objects")


def upright(scene: Scene, x: str) -> bool:
    """``upright(X)``: X's main axis is at most 10° from the vertical.

    Raises:
        OracleError: For balls, trays, cubes and boxes without a unique longest edge.
    """
    obj = scene[x]
    t = obj.tilt()
    if t is None:
        raise OracleError(
            f"upright({x}) is undefined: a {obj.kind} "
            + ("without a unique longest edge " if obj.kind == "box" else "")
            + "has no main axis"
        )
    return t <= UPRIGHT_ANGLE + 1e-12


def close(scene: Scene, x: str, y: str) -> bool:
    """``close(X, Y)``: the centres of X and Y are at most 0.15 m apart."""
    _distinct("close", x, y)
    return float(np.linalg.norm(scene[x].position - scene[y].position)) <= CLOSE_DISTANCE


def on(scene: Scene, x: str, y: str) -> bool:
    """``on(X, Y)``: X rests on Y.

    X and Y touch (surface distance at most 5 mm), X's centre is above Y's highest point, and
    X would not be supported by the table alone.
    """
    _distinct("on", x, y)
    ox, oy = scene[x], scene[y]
    if ox.position[2] <= oy.top_z():
        return False
    if signed_distance(ox, oy) > tol.on_touch:
        return False
    return not supported_by_table_alone(scene, x)


def inside(scene: Scene, x: str, y: str) -> bool:
    """``inside(X, Y)``: Y is a tray and X's centre lies in its inner volume."""
    _distinct("inside", x, y)
    tray = scene[y]
    if not isinstance(tray.shape, Tray):
        return False
    c = tray.to_local(scene[x].position)
    ex, ey, ez = (float(v) for v in tray.shape.extents)
    w = tray.shape.wall
    return bool(
        abs(c[0]) < 0.5 * ex - w and abs(c[1]) < 0.5 * ey - w and -0.5 * ez + w < c[2] < 0.5 * ez
    )


@dataclasses.dataclass(frozen=True)
class Oracle:
    """A symbol's definition.

    Attributes:
        name: The predicate, e.g. ``"on"``.
        arity: Number of arguments (1 or 2).
        fn: ``fn(scene, *names) -> bool``.
        domain: ``domain(scene, *names) -> bool``: whether the symbol is defined for these
            objects (``None``: for every object, or every pair of distinct objects).
    """

    name: str
    arity: int
    fn: Callable[..., bool]
    domain: Callable[..., bool] | None = None

    def __call__(self, scene: Scene, *names: str) -> bool:
        """Evaluate the symbol on the named objects of a scene."""
        if len(names) != self.arity:
            raise OracleError(
                f"{self.name} takes {self.arity} argument(s), got {len(names)}: {list(names)}"
            )
        return self.fn(scene, *names)

    def defined(self, scene: Scene, *names: str) -> bool:
        """Whether the symbol is defined for these objects (no :class:`OracleError`)."""
        if self.arity == 2 and names[0] == names[1]:
            return False
        return True if self.domain is None else bool(self.domain(scene, *names))


def has_main_axis(scene: Scene, x: str) -> bool:
    """Whether X has a main axis (a cylinder, a box with a longest edge): ``upright``'s domain."""
    return scene[x].tilt() is not None


class OracleRegistry(dict[str, Oracle]):
    """The oracles by symbol name: a ``dict`` whose failed look-up says what is known.

    ``registry[name]`` of an unknown symbol raises :class:`~scenegen.errors.UnknownOracleError`
    (a ``KeyError``); ``in``, ``get`` and iteration are those of a ``dict``.
    """

    def __missing__(self, symbol: str) -> Oracle:
        raise UnknownOracleError(f"no oracle for symbol {symbol!r}; known: {sorted(self)}")


ORACLES: OracleRegistry = OracleRegistry(
    {
        "upright": Oracle("upright", 1, upright, has_main_axis),
        "close": Oracle("close", 2, close),
        "on": Oracle("on", 2, on),
        "inside": Oracle("inside", 2, inside),
    }
)
"""The oracles by symbol name."""


def holds(symbol: str, scene: Scene, *names: str) -> bool:
    """Whether a ground atom holds in a scene, by its oracle.

    Args:
        symbol: ``"upright"``, ``"close"``, ``"on"`` or ``"inside"``.
        scene: The scene.
        *names: The argument object names.

    Returns:
        The oracle's answer.

    Raises:
        UnknownOracleError: For an unknown symbol (an :class:`~scenegen.errors.OracleError`
            and a ``KeyError``).
        OracleError: For a wrong number of arguments or an undefined case.
        KeyError: For a name that is not in the scene.
    """
    return ORACLES[symbol](scene, *names)
