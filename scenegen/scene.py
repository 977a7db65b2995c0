"""The in-memory scene: objects with a shape and a pose on a table.

Conventions: metres, z up; the table top is the plane ``z = 0`` centred at the origin. An
object's ``position`` is the centre of its bounding box in its own frame and its ``quaternion``
``(w, x, y, z)`` rotates local to world coordinates.

The dictionary form (one line of a scene file, see :mod:`scenegen.io`) is::

    {"objects": [{"name": "b1", "shape": "box", "extents": [0.06, 0.06, 0.06],
                  "position": [x, y, z], "quaternion": [w, x, y, z], "color": "red"}, ...],
     "table": {"extents": [1.2, 0.8]},
     "query": {"symbol": "on", "args": ["s1", "b1"]}}

``query`` is optional. Keys this module does not know are kept (``extra``) and written back.
Every number must be finite; sizes (radii, heights, extents, walls, the table's extents) lie
in ``(0, MAX_SIZE]`` and coordinates in ``[-MAX_COORDINATE, MAX_COORDINATE]``: a file with a
radius of ``1e300`` is refused naming the field, not left to overflow later.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scenegen.errors import SceneFormatError
from scenegen.shapes import SHAPE_KINDS, Ball, Box, Cylinder, Shape, Tray
from scenegen.tolerance import tol

__all__ = [
    "DEFAULT_TABLE_EXTENTS",
    "MAX_COORDINATE",
    "MAX_SIZE",
    "Query",
    "Scene",
    "SceneObject",
    "Table",
]

DEFAULT_TABLE_EXTENTS = (1.2, 0.8)

MAX_SIZE = 10.0
"""Largest size (m) of a scene file: a radius, height, extent or wall, or the table's extent."""

MAX_COORDINATE = 100.0
"""Largest absolute coordinate (m) of an object's position in a scene file."""


@dataclasses.dataclass(frozen=True)
class Table:
    """The table top: a rectangle in the plane ``z = 0`` centred at the origin.

    Attributes:
        extents: Size along x and y in metres.
        extra: Unknown keys of the JSON form, kept verbatim.
    """

    extents: tuple[float, float] = DEFAULT_TABLE_EXTENTS
    extra: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def contains_xy(self, xy: NDArray[np.float64], margin: float = 0.0) -> NDArray[np.bool_]:
        """Whether points lie on the table top at least ``margin`` inside its edge.

        Args:
            xy: Points, shape ``... x 2``.
            margin: Distance from the edge, metres.

        Returns:
            Booleans, shape ``...``.
        """
        half = 0.5 * np.asarray(self.extents)
        return np.all(np.abs(np.asarray(xy)) <= half - margin, axis=-1)


@dataclasses.dataclass(frozen=True)
class Query:
    """The situation a scene was made for: a symbol and its argument names.

    Attributes:
        symbol: Predicate name, e.g. ``"on"``.
        args: Object names, e.g. ``("s1", "b1")``.
        extra: Unknown keys of the JSON form, kept verbatim.
    """

    symbol: str
    args: tuple[str, ...]
    extra: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def atom(self) -> str:
        """The ground atom, e.g. ``"on(s1,b1)"``."""
        return f"{self.symbol}({','.join(self.args)})"


@dataclasses.dataclass(frozen=True)
class SceneObject:
    """One object on the table.

    Attributes:
        name: Unique name within its scene.
        shape: Its shape.
        position: World position of the centre of its local bounding box, shape ``3``.
        quaternion: Unit quaternion ``(w, x, y, z)`` from local to world, shape ``4``.
        color: Optional colour name.
        extra: Unknown keys of the JSON form, kept verbatim.
    """

    name: str
    shape: Shape
    position: NDArray[np.float64]
    quaternion: NDArray[np.float64] = dataclasses.field(
        default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0])
    )
    color: str | None = None
    extra: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", np.asarray(self.position, dtype=np.float64))
        q = np.asarray(self.quaternion, dtype=np.float64)
        n = float(np.linalg.norm(q))
        if abs(n - 1.0) > 1e-12:  # re-normalising a unit quaternion could change its last bit
            q = q / n
        object.__setattr__(self, "quaternion", q)
        # poses are immutable: cache the rotation and the world bounding box half extents
        object.__setattr__(self, "_rot", _quat_matrix(q))
        object.__setattr__(self, "_half", None)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SceneObject):
            return NotImplemented
        return (
            self.name == other.name
            and self.shape == other.shape
            and np.array_equal(self.position, other.position)
            and np.array_equal(self.quaternion, other.quaternion)
            and self.color == other.color
            and dict(self.extra) == dict(other.extra)
        )

    __hash__ = None  # type: ignore[assignment]

    @property
    def kind(self) -> str:
        """The shape kind: ``ball``, ``box``, ``cylinder`` or ``tray``."""
        return self.shape.kind

    @property
    def rotation(self) -> NDArray[np.float64]:
        """Rotation matrix local -> world, shape ``3 x 3`` (a read-only view)."""
        return self._rot  # type: ignore[attr-defined,no-any-return]

    @property
    def mass(self) -> float:
        """Mass at unit density (the volume)."""
        return self.shape.volume()

    @property
    def com(self) -> NDArray[np.float64]:
        """World centre of mass, shape ``3``."""
        return self.position + self.rotation @ self.shape.com_local()

    def to_world(self, p_local: NDArray[np.float64]) -> NDArray[np.float64]:
        """Map local points (shape ``... x 3``) to world coordinates (same shape)."""
        return np.asarray(p_local) @ self.rotation.T + self.position

    def to_local(self, p_world: NDArray[np.float64]) -> NDArray[np.float64]:
        """Map world points (shape ``... x 3``) to local coordinates (same shape)."""
        return (np.asarray(p_world) - self.position) @ self.rotation

    def world_half_extents(self) -> NDArray[np.float64]:
        """Half extents of the world-axis-aligned bounding box, shape ``3``."""
        cached = self._half  # type: ignore[attr-defined]
        if cached is not None:
            return cached  # type: ignore[no-any-return]
        if isinstance(self.shape, Ball):
            h = np.full(3, self.shape.radius)
        elif isinstance(self.shape, Cylinder):
            a = self.rotation[:, 2]
            radial = self.shape.radius * np.sqrt(np.clip(1.0 - a * a, 0.0, 1.0))
            h = radial + 0.5 * self.shape.height * np.abs(a)
        else:
            h = np.abs(self.rotation) @ self.shape.half_extents()
        h.setflags(write=False)
        object.__setattr__(self, "_half", h)
        return h

    def aabb(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World-axis-aligned bounding box ``(lower, upper)``, each shape ``3``."""
        h = self.world_half_extents()
        return self.position - h, self.position + h

    def bottom_z(self) -> float:
        """Height of the object's lowest point."""
        return float(self.position[2] - self.world_half_extents()[2])

    def top_z(self) -> float:
        """Height of the object's highest point."""
        return float(self.position[2] + self.world_half_extents()[2])

    def main_axis(self) -> NDArray[np.float64] | None:
        """World direction of the main axis, shape ``3``, or ``None`` where undefined.

        The main axis is the axis of a cylinder and the longest edge of a box. It is undefined
        (``None``) for balls, trays and boxes whose longest edge is not unique (cubes, square
        plates; edges within 1% count as equal).
        """
        r = self.rotation
        if isinstance(self.shape, Cylinder):
            return r[:, 2].copy()
        if isinstance(self.shape, Box):
            e = np.asarray(self.shape.extents, dtype=np.float64)
            order = np.argsort(-e, kind="stable")
            if e[order[1]] >= 0.99 * e[order[0]]:
                return None
            return r[:, order[0]].copy()
        return None

    def tilt(self) -> float | None:
        """Angle (radians, in ``[0, pi/2]``) between the main axis and the vertical, or None."""
        a = self.main_axis()
        if a is None:
            return None
        return float(math.acos(min(1.0, abs(float(a[2])))))

    def moved(
        self,
        position: NDArray[np.float64] | None = None,
        quaternion: NDArray[np.float64] | None = None,
    ) -> SceneObject:
        """A copy with another pose."""
        return dataclasses.replace(
            self,
            position=self.position if position is None else position,
            quaternion=self.quaternion if quaternion is None else quaternion,
        )

    # ---------------------------------------------------------------- dict form
    def to_dict(self) -> dict[str, Any]:
        """The JSON form of the object (floats written as they are)."""
        d: dict[str, Any] = {"name": self.name, "shape": self.kind}
        d.update(self.shape.params())
        d["position"] = [float(v) for v in self.position]
        d["quaternion"] = [float(v) for v in self.quaternion]
        if self.color is not None:
            d["color"] = self.color
        for k, v in self.extra.items():
            d.setdefault(k, v)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "object") -> SceneObject:
        """Parse and validate the JSON form of one object.

        Args:
            d: The dictionary.
            where: Field path used in error messages, e.g. ``objects[2]``.

        Returns:
            The object.

        Raises:
            SceneFormatError: Naming the offending field.
        """
        if not isinstance(d, Mapping):
            raise SceneFormatError(f"expected an object (dict), got {type(d).__name__}", where)
        name = _require(d, "name", where)
        if not isinstance(name, str) or not name:
            raise SceneFormatError("must be a non-empty string", f"{where}.name")
        kind = _require(d, "shape", where)
        if kind not in SHAPE_KINDS:
            raise SceneFormatError(
                f"unknown shape {kind!r}; expected one of {sorted(SHAPE_KINDS)}", f"{where}.shape"
            )
        known = {"name", "shape", "position", "quaternion", "color"}
        if kind == "ball":
            shape: Shape = Ball(_positive(d, "radius", where))
            known |= {"radius"}
        elif kind == "box":
            shape = Box(tuple(_vector(d, "extents", 3, where, positive=True)))  # type: ignore[arg-type]
            known |= {"extents"}
        elif kind == "cylinder":
            shape = Cylinder(_positive(d, "radius", where), _positive(d, "height", where))
            known |= {"radius", "height"}
        else:
            ext = tuple(_vector(d, "extents", 3, where, positive=True))
            wall = _positive(d, "wall", where)
            if 2 * wall >= min(ext[0], ext[1]) or wall >= ext[2]:
                raise SceneFormatError(
                    f"wall {wall} too thick for extents {list(ext)}", f"{where}.wall"
                )
            shape = Tray(ext, wall)  # type: ignore[arg-type]
            known |= {"extents", "wall"}
        position = _vector(d, "position", 3, where)
        if max(abs(x) for x in position) > MAX_COORDINATE:
            raise SceneFormatError(
                f"must be within {MAX_COORDINATE:g} m of the table's centre, got {position}",
                f"{where}.position",
            )
        if "quaternion" in d:
            q = _vector(d, "quaternion", 4, where)
            n = float(np.linalg.norm(q))
            if abs(n - 1.0) > tol.unit_quaternion:
                raise SceneFormatError(
                    f"not a unit quaternion (norm {n:.6g})", f"{where}.quaternion"
                )
        else:
            q = [1.0, 0.0, 0.0, 0.0]
        color = d.get("color")
        if color is not None and not isinstance(color, str):
            raise SceneFormatError("must be a string", f"{where}.color")
        extra = {k: v for k, v in d.items() if k not in known}
        return cls(name, shape, np.asarray(position), np.asarray(q), color, extra)


@dataclasses.dataclass(frozen=True)
class Scene:
    """Objects on a table, optionally with the query the scene was made for.

    Attributes:
        objects: The objects, names unique.
        table: The table.
        query: The situation this scene was made for, if any.
        extra: Unknown top-level keys of the JSON form, kept verbatim.
    """

    objects: tuple[SceneObject, ...]
    table: Table = dataclasses.field(default_factory=Table)
    query: Query | None = None
    extra: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        objs = tuple(self.objects)
        object.__setattr__(self, "objects", objs)
        seen: set[str] = set()
        for i, o in enumerate(objs):
            if o.name in seen:
                raise SceneFormatError(f"duplicate object name {o.name!r}", f"objects[{i}].name")
            seen.add(o.name)
        if self.query is not None:
            for j, a in enumerate(self.query.args):
                if a not in seen:
                    raise SceneFormatError(
                        f"names no object of the scene ({a!r})", f"query.args[{j}]"
                    )

    def __len__(self) -> int:
        return len(self.objects)

    def __iter__(self) -> Iterator[SceneObject]:
        return iter(self.objects)

    def __getitem__(self, name: str) -> SceneObject:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(f"no object named {name!r} in the scene (names: {self.names})")

    def __contains__(self, name: object) -> bool:
        return any(o.name == name for o in self.objects)

    @property
    def names(self) -> list[str]:
        """Object names in order."""
        return [o.name for o in self.objects]

    def index(self, name: str) -> int:
        """Position of the named object in :attr:`objects`."""
        for i, o in enumerate(self.objects):
            if o.name == name:
                return i
        raise KeyError(f"no object named {name!r} in the scene (names: {self.names})")

    def replace(self, **changes: Any) -> Scene:
        """A copy with some fields replaced (``objects``, ``table``, ``query``, ``extra``)."""
        return dataclasses.replace(self, **changes)

    def with_object(self, obj: SceneObject) -> Scene:
        """A copy in which the object of the same name is replaced by ``obj``."""
        i = self.index(obj.name)
        objs = list(self.objects)
        objs[i] = obj
        return dataclasses.replace(self, objects=tuple(objs))

    # ---------------------------------------------------------------- dict form
    def to_dict(self) -> dict[str, Any]:
        """The JSON form of the scene (see the module docstring)."""
        d: dict[str, Any] = {"objects": [o.to_dict() for o in self.objects]}
        table: dict[str, Any] = {"extents": [float(v) for v in self.table.extents]}
        for k, v in self.table.extra.items():
            table.setdefault(k, v)
        d["table"] = table
        if self.query is not None:
            q: dict[str, Any] = {"symbol": self.query.symbol, "args": list(self.query.args)}
            for k, v in self.query.extra.items():
                q.setdefault(k, v)
            d["query"] = q
        for k, v in self.extra.items():
            d.setdefault(k, v)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Scene:
        """Parse and validate the JSON form of a scene.

        Raises:
            SceneFormatError: Naming the offending field, e.g. ``objects[1].extents``.
        """
        if not isinstance(d, Mapping):
            raise SceneFormatError(f"a scene must be a JSON object, got {type(d).__name__}")
        raw = _require(d, "objects", None)
        if not isinstance(raw, Sequence) or isinstance(raw, str):
            raise SceneFormatError("must be a list of objects", "objects")
        objects = tuple(SceneObject.from_dict(o, f"objects[{i}]") for i, o in enumerate(raw))
        table = Table()
        if "table" in d:
            t = d["table"]
            if not isinstance(t, Mapping):
                raise SceneFormatError("must be an object with 'extents'", "table")
            ext = (
                tuple(_vector(t, "extents", 2, "table", positive=True))
                if "extents" in t
                else (DEFAULT_TABLE_EXTENTS)
            )
            table = Table(ext, {k: v for k, v in t.items() if k != "extents"})  # type: ignore[arg-type]
        query = None
        if d.get("query") is not None:
            qd = d["query"]
            if not isinstance(qd, Mapping):
                raise SceneFormatError("must be an object with 'symbol' and 'args'", "query")
            sym = _require(qd, "symbol", "query")
            if not isinstance(sym, str) or not sym:
                raise SceneFormatError("must be a non-empty string", "query.symbol")
            args = _require(qd, "args", "query")
            if (
                not isinstance(args, Sequence)
                or isinstance(args, str)
                or not all(isinstance(a, str) for a in args)
            ):
                raise SceneFormatError("must be a list of object names", "query.args")
            query = Query(
                sym, tuple(args), {k: v for k, v in qd.items() if k not in ("symbol", "args")}
            )
        extra = {k: v for k, v in d.items() if k not in ("objects", "table", "query")}
        return cls(objects, table, query, extra)


def _quat_matrix(q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrix of one unit quaternion (scalar fast path of ``quat_to_matrix``)."""
    w, x, y, z = (float(v) for v in q)
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    r.setflags(write=False)
    return r


# -------------------------------------------------------------------- validation helpers
def _require(d: Mapping[str, Any], key: str, where: str | None) -> Any:
    if key not in d:
        raise SceneFormatError(f"missing required key '{key}'", _field(where, key))
    return d[key]


def _field(where: str | None, key: str) -> str:
    return f"{where}.{key}" if where else key


def _number(v: Any, field: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SceneFormatError(f"must be a number, got {v!r}", field)
    try:
        x = float(v)
    except OverflowError:
        raise SceneFormatError(f"number too large: {v!r}", field) from None
    if not math.isfinite(x):
        raise SceneFormatError(f"must be finite, got {v!r}", field)
    return x


def _positive(d: Mapping[str, Any], key: str, where: str | None) -> float:
    x = _number(_require(d, key, where), _field(where, key))
    if x <= 0:
        raise SceneFormatError(f"must be positive, got {x!r}", _field(where, key))
    if x > MAX_SIZE:
        raise SceneFormatError(f"must be at most {MAX_SIZE:g} m, got {x!r}", _field(where, key))
    return x


def _vector(
    d: Mapping[str, Any], key: str, n: int, where: str | None, positive: bool = False
) -> list[float]:
    v = _require(d, key, where)
    f = _field(where, key)
    if not isinstance(v, Sequence) or isinstance(v, str) or len(v) != n:
        raise SceneFormatError(f"must be a list of {n} numbers, got {v!r}", f)
    out = [_number(x, f"{f}[{i}]") for i, x in enumerate(v)]
    if positive and min(out) <= 0:
        raise SceneFormatError(f"must be positive, got {v!r}", f)
    if positive and max(out) > MAX_SIZE:
        raise SceneFormatError(f"must be at most {MAX_SIZE:g} m, got {v!r}", f)
    return out
