"""Situations for ``upright(X)``: an elongated box or a cylinder standing, lying or leaning.

Standing (tilt 0°, sometimes on top of a box) and lying (90°) are the easy cases; leaning boxes
give every tilt between the smallest at which the box really leans (its centre of mass at least
``tol.lean_margin`` beyond its pivot edge, about 6° to 15° depending on its proportions) and
the largest that friction holds, so the 10° boundary of the oracle is well covered.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from scenegen.errors import Retry
from scenegen.samplers.common import fresh_objects, scatter, stack_on
from scenegen.samplers.placement import (
    Workspace,
    elongated,
    free_spot,
    next_name,
    rest_quaternion,
)
from scenegen.scene import Query, Scene, SceneObject, Table
from scenegen.shapes import Box, Cylinder
from scenegen.tolerance import tol
from scenegen.transforms import (
    quat_from_axis_angle,
    quat_from_matrix,
    quat_multiply,
    quat_to_matrix,
)

__all__ = ["lean_pose", "sample_upright"]


def _long_axis(shape: Box | Cylinder) -> int:
    if isinstance(shape, Cylinder):
        return 2
    return int(np.argmax(shape.extents))


def lean_angles(thickness: float, length: float, friction: float) -> tuple[float, float]:
    """The tilts (radians) at which a box of this cross-section leans steadily on a wall.

    Args:
        thickness: Edge length along the lean direction, metres.
        length: Length of the long edge, metres.
        friction: Largest friction coefficient the pivot may need.

    Returns:
        ``(smallest, largest)`` tilt from the vertical.
    """
    t = np.radians(np.linspace(0.5, 80.0, 800))
    x = 0.5 * length * np.sin(t) - 0.5 * thickness * np.cos(t)
    h = length * np.cos(t)
    ok = (x >= tol.lean_margin + 0.001) & (x / h <= friction)
    if not ok.any():
        return math.nan, math.nan
    return float(t[ok].min()), float(t[ok].max())


def lean_pose(box: Box, tilt: float, edge_axis: int) -> tuple[np.ndarray, np.ndarray, float]:
    """A box leaning towards +x about an edge parallel to world y, its pivot edge on z = 0.

    Args:
        box: The box; its longest edge is the one that tilts.
        tilt: Angle of the longest edge from the vertical (radians).
        edge_axis: The local axis (not the longest) that stays horizontal, along world y.

    Returns:
        ``(position, quaternion, wall_x)``: the pose, and the x of the vertical plane its upper
        edge touches.
    """
    long_ax = int(np.argmax(box.extents))
    # a rotation taking local long_ax -> z and edge_axis -> y
    basis = np.zeros((3, 3))
    thick_ax = 3 - long_ax - edge_axis
    basis[:, long_ax] = [0.0, 0.0, 1.0]
    basis[:, edge_axis] = [0.0, 1.0, 0.0]
    basis[:, thick_ax] = np.cross(basis[:, (thick_ax + 1) % 3], basis[:, (thick_ax + 2) % 3])
    q0 = quat_from_matrix(basis)
    q = quat_multiply(quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), tilt), q0)
    r = quat_to_matrix(q)
    half = box.half_extents()
    corners = (
        np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        * half
        @ r.T
    )
    pos = np.array([0.0, 0.0, -corners[:, 2].min()])
    return pos, q, float(corners[:, 0].max())


def _lean(
    rng: np.random.Generator,
    ws: Workspace,
    x: SceneObject,
    wall: SceneObject | None,
    taken: Sequence[str],
) -> list[SceneObject]:
    """``x`` leaning on ``wall`` (a new big box if None), both placed on the table."""
    box = x.shape
    if not isinstance(box, Box):
        raise TypeError(f"_lean: {x.name} is a {x.kind}, not a box")
    long_ax = int(np.argmax(box.extents))
    edge_axis = [a for a in range(3) if a != long_ax][int(rng.integers(2))]
    thick_ax = 3 - long_ax - edge_axis
    lo, hi = lean_angles(box.extents[thick_ax], box.extents[long_ax], tol.friction - 0.05)
    if not math.isfinite(lo):
        raise Retry
    hi = min(hi, math.radians(40.0))
    if hi <= lo:
        raise Retry
    # half the leans within 6 degrees of the smallest tilt: the oracle's 10 degrees lies there
    tilt = rng.uniform(lo, hi) if rng.random() < 0.5 else rng.uniform(lo, min(hi, lo + 0.1))
    pos, q, wall_x = lean_pose(box, tilt, edge_axis)
    need_h = box.extents[long_ax] * math.cos(tilt) + 0.02
    if wall is None:
        we = (rng.uniform(0.08, 0.14), rng.uniform(0.1, 0.16), rng.uniform(need_h, need_h + 0.06))
        wall = SceneObject(
            next_name("b", taken),
            Box(tuple(round(float(v), 4) for v in we)),
            np.zeros(3),
            color="grey",
        )
    wshape = wall.shape
    if not isinstance(wshape, Box):
        raise TypeError(f"_lean: the wall {wall.name} is a {wall.kind}, not a box")
    # put the wall with its shortest horizontal face... any vertical face tall enough
    axes = [a for a in range(3) if wshape.extents[a] >= need_h]
    if not axes:
        raise Retry
    up = axes[int(rng.integers(len(axes)))]
    horiz = [a for a in range(3) if a != up]
    face_ax = horiz[int(rng.integers(2))]  # local axis along the wall normal (world x)
    side_ax = 3 - up - face_ax
    if wshape.extents[side_ax] < box.extents[edge_axis] + 0.02:
        raise Retry
    basis = np.zeros((3, 3))
    basis[:, up] = [0.0, 0.0, 1.0]
    basis[:, face_ax] = [1.0, 0.0, 0.0]
    basis[:, side_ax] = np.cross(basis[:, (side_ax + 1) % 3], basis[:, (side_ax + 2) % 3])
    wq = quat_from_matrix(basis)
    slack = 0.5 * (wshape.extents[side_ax] - box.extents[edge_axis]) - 0.01
    wall_pos = np.array(
        [
            wall_x + 0.5 * wshape.extents[face_ax],
            rng.uniform(-slack, slack),
            0.5 * wshape.extents[up],
        ]
    )
    # random yaw and translation of the pair
    for _ in range(40):
        psi = rng.uniform(-math.pi, math.pi)
        rz = quat_to_matrix(quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), psi))
        t = np.append(rng.uniform(-ws.half, ws.half), 0.0)
        qz = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), psi)
        a = x.moved(rz @ pos + t, quat_multiply(qz, q))
        b = wall.moved(rz @ wall_pos + t, quat_multiply(qz, wq))
        if ws.inside(a) and ws.inside(b):
            return [a, b]
    raise Retry


def sample_upright(
    rng: np.random.Generator,
    table: Table | None = None,
    objects: Sequence[SceneObject] | None = None,
) -> Scene:
    """One situation for ``upright(X)``.

    Args:
        rng: Random generator.
        table: The table (default 1.2 x 0.8 m).
        objects: Re-arrange exactly these objects instead of making new ones; X is one with a
            main axis (a cylinder or an elongated box).

    Returns:
        A scene whose ``query`` is ``upright(X)``.

    Raises:
        Retry: If this draw failed (the caller draws again).
        ValueError: If ``objects`` has no object with a main axis.
    """
    table = table or Table()
    ws = Workspace(table)
    if objects is None:
        kind = "long_box" if rng.random() < 0.7 else "cylinder"
        n_extra = int(rng.integers(0, 4))
        extra_kinds = [str(k) for k in rng.choice(["box", "ball", "cylinder"], size=n_extra)]
        objs = fresh_objects(rng, [kind, *extra_kinds])
    else:
        objs = list(objects)
    cands = [o for o in objs if elongated(o)]
    if not cands:
        raise ValueError("sample_upright: no object with a main axis among the given objects")
    x = cands[int(rng.integers(len(cands)))]
    rest = [o for o in objs if o is not x]
    shape = x.shape
    if not isinstance(shape, (Box, Cylinder)):  # elongated() admits only these
        raise TypeError(f"sample_upright: {x.name} is a {x.kind}, not a box or cylinder")
    long_ax = _long_axis(shape)
    mode = rng.choice(["stand", "lean", "lie"], p=[0.3, 0.5, 0.2])
    placed: list[SceneObject]
    if mode == "lean" and isinstance(shape, Box):
        walls = [o for o in rest if isinstance(o.shape, Box)]
        wall = None
        if objects is not None:
            if not walls:
                mode = "stand"
            else:
                wall = walls[int(rng.integers(len(walls)))]
                rest = [o for o in rest if o is not wall]
        if mode == "lean":
            placed = _lean(rng, ws, x, wall, [o.name for o in objs])
    elif mode == "lean":
        mode = "stand"
    if mode == "stand":
        q = rest_quaternion(rng, long_ax)
        carriers = [o for o in rest if isinstance(o.shape, Box)]
        if carriers and rng.random() < 0.3:
            sup = carriers[0]
            rest = [o for o in rest if o is not sup]
            sup = free_spot(
                rng, ws, [], sup, rest_quaternion(rng, int(np.argmin(sup.shape.extents)))
            )
            placed = [sup, stack_on(x, q, sup, rng.uniform(-0.005, 0.005, size=2))]
        else:
            placed = [free_spot(rng, ws, [], x, q)]
    elif mode == "lie":
        axes = [a for a in range(3) if a != long_ax]
        q = rest_quaternion(rng, axes[int(rng.integers(2))])
        placed = [free_spot(rng, ws, [], x, q)]
    placed = scatter(rng, ws, placed, rest)
    return Scene(tuple(placed), table, Query("upright", (x.name,)))
