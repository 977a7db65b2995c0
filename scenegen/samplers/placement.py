"""Building blocks of the samplers: random objects, resting poses and free spots.

Every function takes a ``numpy.random.Generator`` and uses nothing else that is random, so a
sampler seeded the same way produces the same scene on any machine.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from scenegen.errors import Retry
from scenegen.scene import Scene, SceneObject, Table
from scenegen.shapes import Ball, Box, Cylinder, Shape, Tray
from scenegen.transforms import quat_from_axis_angle, quat_to_matrix

__all__ = [
    "COLORS",
    "Workspace",
    "elongated",
    "free_spot",
    "make_shape",
    "name_objects",
    "new_object",
    "next_name",
    "rest_quaternion",
    "round_scene",
    "set_on",
    "top_center",
    "xy_gap",
    "yaw",
]

COLORS = ("red", "green", "blue", "yellow", "orange", "purple", "white", "grey")
EDGE = 0.05
"""Distance from the table edge that sampled objects keep (metres)."""
CLEARANCE = 0.01
"""Gap between the bounding boxes of objects placed side by side at random (metres)."""


class Workspace:
    """Where objects may be put: the table minus a margin, and what is already there."""

    def __init__(self, table: Table, margin: float = EDGE) -> None:
        self.table = table
        self.half = 0.5 * np.asarray(table.extents, dtype=np.float64) - margin

    def inside(self, obj: SceneObject) -> bool:
        """Whether the object's bounding box lies over the usable part of the table."""
        lo, hi = obj.aabb()
        return bool(np.all(lo[:2] >= -self.half) and np.all(hi[:2] <= self.half))


def make_shape(rng: np.random.Generator, kind: str) -> Shape:
    """A random shape of the given kind, with sizes a hand can grasp.

    Args:
        rng: Random generator.
        kind: ``ball``, ``box`` (compact), ``long_box`` (elongated), ``cylinder`` or ``tray``.

    Returns:
        The shape.
    """
    u = rng.uniform
    if kind == "ball":
        return Ball(round(u(0.025, 0.045), 4))
    if kind == "box":
        e = np.round(u(0.04, 0.09, size=3), 4)
        return Box((float(e[0]), float(e[1]), float(e[2])))
    if kind == "long_box":
        a, b = np.round(u(0.018, 0.04, size=2), 4)
        return Box((float(a), float(b), round(u(0.14, 0.26), 4)))
    if kind == "cylinder":
        return Cylinder(round(u(0.02, 0.04), 4), round(u(0.06, 0.2), 4))
    if kind == "tray":
        return Tray(
            (round(u(0.24, 0.34), 4), round(u(0.18, 0.26), 4), round(u(0.04, 0.07), 4)),
            round(u(0.008, 0.012), 4),
        )
    raise ValueError(f"make_shape: unknown kind {kind!r}")


def elongated(obj: SceneObject | Shape) -> bool:
    """Whether a shape has a main axis (a cylinder, or a box with a unique longest edge)."""
    s = obj.shape if isinstance(obj, SceneObject) else obj
    if isinstance(s, Cylinder):
        return True
    if isinstance(s, Box):
        e = sorted(s.extents)
        return e[1] < 0.99 * e[2]
    return False


def yaw(angle: float) -> np.ndarray:
    """Quaternion of a rotation by ``angle`` about the world z axis, shape ``4``."""
    return quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), angle)


_FACE_UP = {  # local axis (and sign) that points up -> quaternion taking it to +z
    (2, 1): np.array([1.0, 0.0, 0.0, 0.0]),
    (2, -1): quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.pi),
    (0, 1): quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), -math.pi / 2),
    (0, -1): quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), math.pi / 2),
    (1, 1): quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.pi / 2),
    (1, -1): quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), -math.pi / 2),
}


def rest_quaternion(rng: np.random.Generator, axis_up: int, sign: int | None = None) -> np.ndarray:
    """A random resting orientation with local axis ``axis_up`` vertical and random yaw.

    Args:
        rng: Random generator.
        axis_up: The local axis (0, 1, 2) that points up (or down).
        sign: +1 (up) or -1 (down); random if ``None``.

    Returns:
        Quaternion, shape ``4``.
    """
    if sign is None:
        sign = 1 if rng.random() < 0.5 else -1
    half = 0.5 * float(rng.uniform(-math.pi, math.pi))
    cw, sz = math.cos(half), math.sin(half)
    w, x, y, z = (float(v) for v in _FACE_UP[(axis_up, sign)])
    # (cw, 0, 0, sz) * (w, x, y, z), written out: this runs for every object placed
    return np.array([cw * w - sz * z, cw * x - sz * y, cw * y + sz * x, cw * z + sz * w])


def set_on(obj: SceneObject, quaternion: np.ndarray, xy: Sequence[float], z: float) -> SceneObject:
    """The object in the given orientation with its lowest point at height ``z`` above ``xy``.

    ``xy`` is where the centre of its bounding box goes.
    """
    moved = obj.moved(np.array([xy[0], xy[1], 0.0]), quaternion)
    h = moved.world_half_extents()[2]
    return moved.moved(np.array([xy[0], xy[1], z + h]))


def top_center(support: SceneObject) -> tuple[np.ndarray, float, np.ndarray]:
    """The centre (xy), height and half sizes (in the support's own axes) of its top face.

    Only for boxes lying flat and standing cylinders (the half sizes of a cylinder are its
    radius twice).
    """
    if isinstance(support.shape, Cylinder):
        r = support.shape.radius
        return support.position[:2].copy(), support.top_z(), np.array([r, r])
    rot = quat_to_matrix(support.quaternion)
    k = int(np.argmax(np.abs(rot[2, :])))
    idx = [i for i in range(3) if i != k]
    half = support.shape.half_extents()[idx]
    return support.position[:2].copy(), support.top_z(), half


def free_spot(
    rng: np.random.Generator,
    ws: Workspace,
    placed: Sequence[SceneObject],
    obj: SceneObject,
    quaternion: np.ndarray,
    tries: int = 60,
    clearance: float = CLEARANCE,
) -> SceneObject:
    """The object resting on the table at a random spot clear of what is placed.

    Draws up to ``tries`` uniform spots of the workspace, one at a time (the random stream of
    a sampler depends on how many it needs). The deterministic free spot nearest a point, for
    an object that falls, is :func:`scenegen.settle.nearest_free_spot`.

    Raises:
        Retry: If no free spot was found.
    """
    probe = set_on(obj, quaternion, (0.0, 0.0), 0.0)
    h = probe.world_half_extents()[:2]
    room = ws.half - h
    if np.any(room <= 0):
        raise Retry
    boxes = [p.aabb() for p in placed]
    lo_p = np.array([b[0][:2] for b in boxes]).reshape(-1, 2)
    hi_p = np.array([b[1][:2] for b in boxes]).reshape(-1, 2)
    for _ in range(tries):
        xy = rng.uniform(-room, room)
        if len(boxes):
            gap = np.max(np.maximum(lo_p - (xy + h), (xy - h) - hi_p), axis=1)
            if np.any(gap < clearance):
                continue
        return probe.moved(np.array([xy[0], xy[1], probe.position[2]]))
    raise Retry


def xy_gap(a: SceneObject, b: SceneObject) -> float:
    """Gap between the xy footprints of two bounding boxes (negative: they overlap)."""
    la, ua = a.aabb()
    lb, ub = b.aabb()
    return float(np.max(np.maximum(lb[:2] - ua[:2], la[:2] - ub[:2])))


def name_objects(kinds: Sequence[str]) -> list[str]:
    """Names by kind: ``b1, b2`` (boxes), ``s1`` (balls), ``c1`` (cylinders), ``t1`` (trays)."""
    prefix = {"box": "b", "long_box": "b", "ball": "s", "cylinder": "c", "tray": "t"}
    count: dict[str, int] = {}
    out = []
    for k in kinds:
        p = prefix[k]
        count[p] = count.get(p, 0) + 1
        out.append(f"{p}{count[p]}")
    return out


def next_name(prefix: str, taken: Sequence[str]) -> str:
    """The first name ``prefix1``, ``prefix2``, ... not in ``taken``."""
    k = 1
    while f"{prefix}{k}" in taken:
        k += 1
    return f"{prefix}{k}"


def new_object(
    rng: np.random.Generator, kind: str, name: str, color: str | None = None
) -> SceneObject:
    """A random object of a kind, at the origin (to be placed)."""
    c = color if color is not None else str(COLORS[int(rng.integers(len(COLORS)))])
    return SceneObject(name, make_shape(rng, kind), np.zeros(3), color=c)


def round_scene(scene: Scene, digits: int = 6) -> Scene:
    """The scene with positions rounded to ``digits`` decimals (1 µm) and quaternions to 9."""
    objs = tuple(
        o.moved(np.round(o.position, digits) + 0.0, _round_quat(o.quaternion)) for o in scene
    )
    return scene.replace(objects=objs)


def _round_quat(q: np.ndarray) -> np.ndarray:
    q = q if q[0] >= 0 else -q
    return np.round(q / np.linalg.norm(q), 9) + 0.0
