"""Situations for ``inside(X, T)``: a tray and 1–4 objects in it, by its wall, or beside it.

X is built in one of these ways: on the tray floor (``floor``), on the floor against an inner
wall (``wall``), on top of another object that stands in the tray, its centre above or below
the rim (``stacked``), on the table touching the tray's outer wall or near it (``outside``),
or anywhere on the table (``apart``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from scenegen.errors import Retry
from scenegen.samplers.common import can_carry, fresh_objects, random_rest, scatter, stack_on
from scenegen.samplers.placement import Workspace, free_spot, rest_quaternion, set_on
from scenegen.scene import Query, Scene, SceneObject, Table
from scenegen.shapes import Box, Tray

__all__ = ["in_tray", "sample_inside"]

MODES = ("floor", "wall", "stacked", "outside", "apart")
PROBS = (0.3, 0.2, 0.15, 0.25, 0.1)


def in_tray(
    rng: np.random.Generator,
    tray: SceneObject,
    obj: SceneObject,
    q: np.ndarray,
    placed: Sequence[SceneObject],
    against_wall: bool = False,
    tries: int = 40,
) -> SceneObject:
    """``obj`` resting on the floor of an upright ``tray`` at a free spot (or against a wall).

    Raises:
        Retry: If it does not fit.
    """
    shape = tray.shape
    if not isinstance(shape, Tray):
        raise TypeError(f"in_tray: {tray.name} is a {tray.kind}, not a tray")
    inner = shape.inner_half_extents()
    floor_z = tray.bottom_z() + shape.wall
    rot = tray.rotation
    probe = set_on(obj, q, tray.position[:2], floor_z)
    h = probe.world_half_extents()
    # half sizes of obj along the tray's local x and y (conservative: the world box's)
    ext = np.abs(rot[:2, :2].T) @ h[:2]
    room = inner[:2] - ext - 0.001
    if np.any(room <= 0):
        raise Retry
    for _ in range(tries):
        local = rng.uniform(-room, room)
        if against_wall:
            k = int(rng.integers(2))
            local[k] = room[k] * (1 if rng.random() < 0.5 else -1)
        xy = tray.position[:2] + rot[:2, :2] @ local
        cand = probe.moved(np.array([xy[0], xy[1], probe.position[2]]))
        if all(_apart(cand, p) for p in placed):
            return cand
    raise Retry


def _apart(a: SceneObject, b: SceneObject) -> bool:
    la, ua = a.aabb()
    lb, ub = b.aabb()
    return bool(np.any(lb - ua > 0.002) or np.any(la - ub > 0.002))


def sample_inside(
    rng: np.random.Generator,
    table: Table | None = None,
    objects: Sequence[SceneObject] | None = None,
) -> Scene:
    """One situation for ``inside(X, T)``.

    Args:
        rng: Random generator.
        table: The table (default 1.2 x 0.8 m).
        objects: Re-arrange exactly these objects (a tray and at least one other).

    Returns:
        A scene whose ``query`` is ``inside(X, T)``.

    Raises:
        Retry: If this draw failed (the caller draws again).
        ValueError: If ``objects`` has no tray or nothing else.
    """
    table = table or Table()
    ws = Workspace(table)
    if objects is None:
        n = int(rng.integers(1, 5))
        kinds = ["tray"] + [str(k) for k in rng.choice(["box", "ball", "cylinder"], size=n)]
        objs = fresh_objects(rng, kinds)
    else:
        objs = list(objects)
    trays = [o for o in objs if isinstance(o.shape, Tray)]
    if not trays:
        raise ValueError("sample_inside: no tray among the objects")
    tray = trays[int(rng.integers(len(trays)))]
    xs = [o for o in objs if not isinstance(o.shape, Tray)]
    if not xs:
        raise ValueError("sample_inside: nothing to put in the tray")
    x = xs[int(rng.integers(len(xs)))]
    rest = [o for o in objs if o is not x and o is not tray]
    mode = str(rng.choice(MODES, p=PROBS))
    boxes = [o for o in rest if isinstance(o.shape, Box)]
    if mode == "stacked" and not boxes:
        mode = "floor"
    t = free_spot(rng, ws, [], tray, rest_quaternion(rng, 2, 1))
    placed = [t]
    qx = random_rest(rng, x)
    if mode in ("floor", "wall"):
        placed.append(in_tray(rng, t, x, qx, placed[1:], against_wall=mode == "wall"))
    elif mode == "stacked":
        z = boxes[0]
        rest = [o for o in rest if o is not z]
        zs = in_tray(rng, t, z, rest_quaternion(rng, int(rng.integers(3))), [])
        if not can_carry(zs):
            raise Retry
        placed += [zs, stack_on(x, qx, zs, rng.uniform(-0.005, 0.005, size=2))]
    elif mode == "outside":
        placed.append(_by_wall(rng, ws, t, x, qx))
    else:
        placed.append(free_spot(rng, ws, placed, x, qx))
    inner = [o for o in rest if rng.random() < 0.4]
    for o in inner:
        placed.append(in_tray(rng, t, o, random_rest(rng, o), placed[1:]))
    placed = scatter(rng, ws, placed, [o for o in rest if o not in inner], stack_prob=0.15)
    return Scene(tuple(placed), table, Query("inside", (x.name, tray.name)))


def _by_wall(
    rng: np.random.Generator, ws: Workspace, tray: SceneObject, x: SceneObject, q: np.ndarray
) -> SceneObject:
    """X on the table just outside one of the tray's walls (touching, or up to 3 cm off)."""
    shape = tray.shape
    if not isinstance(shape, Tray):
        raise TypeError(f"_by_wall: {tray.name} is a {tray.kind}, not a tray")
    probe = set_on(x, q, tray.position[:2], 0.0)
    h = probe.world_half_extents()
    rot = tray.rotation
    ext = np.abs(rot[:2, :2].T) @ h[:2]
    half = 0.5 * np.asarray(shape.extents[:2])
    gap = 0.0005 if rng.random() < 0.5 else rng.uniform(0.002, 0.03)
    k = int(rng.integers(2))
    local = rng.uniform(-half, half)
    local[k] = (half[k] + ext[k] + gap) * (1 if rng.random() < 0.5 else -1)
    xy = tray.position[:2] + rot[:2, :2] @ local
    cand = probe.moved(np.array([xy[0], xy[1], probe.position[2]]))
    if not ws.inside(cand):
        raise Retry
    return cand
