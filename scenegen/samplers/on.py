"""Situations for ``on(X, Y)``: 2–5 objects, some stacked, some side by side.

The query pair is built in one of these ways (Y is a box or a standing cylinder):

- ``centred``: X on Y near the middle of its top (positive);
- ``edge``: X on Y with its centre close to the edge of Y's top, often overhanging it, but
  steady (positive; the hard positives);
- ``beside``: X on the table touching Y or a few centimetres away (negative; the hard
  negatives: touching, but not on);
- ``under``: Y on X (negative);
- ``through``: X on Z on Y (negative: above Y but not touching it);
- ``apart``: X and Y anywhere on the table (negative).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from scenegen.errors import Retry
from scenegen.samplers.common import fresh_objects, random_rest, scatter, stack_on
from scenegen.samplers.placement import (
    Workspace,
    free_spot,
    rest_quaternion,
    set_on,
    top_center,
)
from scenegen.scene import Query, Scene, SceneObject, Table
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.tolerance import tol

__all__ = ["sample_on"]

MODES = ("centred", "edge", "beside", "under", "through", "apart")
PROBS = (0.25, 0.25, 0.2, 0.1, 0.1, 0.1)


def _carrier_rest(rng: np.random.Generator, obj: SceneObject) -> np.ndarray:
    if isinstance(obj.shape, Cylinder):
        return rest_quaternion(rng, 2)
    return rest_quaternion(rng, int(rng.integers(3)))


def _edge_offset(rng: np.random.Generator, support: SceneObject) -> np.ndarray:
    """An offset (world xy) putting a centre between 3 mm + margin and 2.5 cm inside the edge."""
    _, _, half = top_center(support)
    u = rng.uniform(tol.support_margin + 0.002, 0.025)
    if isinstance(support.shape, Cylinder):
        r = max(half[0] - u, 0.0)
        a = rng.uniform(-np.pi, np.pi)
        return r * np.array([np.cos(a), np.sin(a)])
    rot = support.rotation
    k = int(np.argmax(np.abs(rot[2, :])))
    idx = [i for i in range(3) if i != k]
    j = int(rng.integers(2))
    local = np.zeros(2)
    local[j] = (half[j] - u) * (1 if rng.random() < 0.5 else -1)
    local[1 - j] = rng.uniform(-0.5, 0.5) * half[1 - j]
    axes = rot[:2, idx]  # world xy of the two horizontal local axes
    return axes @ local


def sample_on(
    rng: np.random.Generator,
    table: Table | None = None,
    objects: Sequence[SceneObject] | None = None,
) -> Scene:
    """One situation for ``on(X, Y)``.

    Args:
        rng: Random generator.
        table: The table (default 1.2 x 0.8 m).
        objects: Re-arrange exactly these objects (at least two, one of them a box or a
            cylinder to be Y).

    Returns:
        A scene whose ``query`` is ``on(X, Y)``.

    Raises:
        Retry: If this draw failed (the caller draws again).
        ValueError: If ``objects`` cannot make such a situation.
    """
    table = table or Table()
    ws = Workspace(table)
    if objects is None:
        n = int(rng.integers(2, 6))
        kinds = ["box" if rng.random() < 0.7 else "cylinder"]
        kinds += [str(k) for k in rng.choice(["box", "ball", "cylinder"], size=n - 1)]
        objs = fresh_objects(rng, kinds)
    else:
        objs = list(objects)
        if len(objs) < 2:
            raise ValueError("sample_on: needs at least two objects")
    ys = [o for o in objs if isinstance(o.shape, (Box, Cylinder))]
    if not ys:
        raise ValueError("sample_on: no box or cylinder among the objects to carry X")
    y = ys[int(rng.integers(len(ys)))]
    xs = [o for o in objs if o is not y and not isinstance(o.shape, Tray)]
    if not xs:
        raise ValueError("sample_on: no object to put on Y")
    x = xs[int(rng.integers(len(xs)))]
    rest = [o for o in objs if o is not x and o is not y]
    mode = str(rng.choice(MODES, p=PROBS))
    if mode == "through" and not any(isinstance(o.shape, Box) for o in rest):
        mode = "centred"
    if mode == "under" and not can_carry_shape(x):
        mode = "apart"
    qx = random_rest(rng, x)
    if mode in ("centred", "edge", "through"):
        ys_ = free_spot(rng, ws, [], y, _carrier_rest(rng, y))
        placed = [ys_]
        support = ys_
        if mode == "through":
            z = next(o for o in rest if isinstance(o.shape, Box))
            rest = [o for o in rest if o is not z]
            z_ = stack_on(
                z,
                rest_quaternion(rng, int(np.argmin(z.shape.extents))),
                ys_,
                rng.uniform(-0.004, 0.004, size=2),
            )
            placed.append(z_)
            support = z_
        off = (
            _edge_offset(rng, support)
            if mode == "edge"
            else rng.uniform(-0.3, 0.3, size=2) * float(np.min(top_center(support)[2]))
        )
        if isinstance(x.shape, Ball):  # a ball's contact point must stay on the top face
            off = off * 0.7
        placed.append(stack_on(x, qx, support, off))
    elif mode == "under":
        xs_ = free_spot(rng, ws, [], x, _carrier_rest(rng, x))
        placed = [xs_, stack_on(y, random_rest(rng, y), xs_, rng.uniform(-0.01, 0.01, size=2))]
    elif mode == "beside":
        ys_ = free_spot(rng, ws, [], y, _carrier_rest(rng, y))
        placed = [ys_, _beside(rng, ws, x, qx, ys_)]
    else:
        ys_ = free_spot(rng, ws, [], y, random_rest(rng, y))
        placed = [ys_, free_spot(rng, ws, [ys_], x, qx)]
    if not all(ws.inside(o) for o in placed):
        raise Retry
    placed = scatter(rng, ws, placed, rest)
    return Scene(tuple(placed), table, Query("on", (x.name, y.name)))


def can_carry_shape(obj: SceneObject) -> bool:
    """Whether the object's shape can carry another (a box or a cylinder)."""
    return isinstance(obj.shape, (Box, Cylinder))


def _beside(
    rng: np.random.Generator, ws: Workspace, x: SceneObject, q: np.ndarray, y: SceneObject
) -> SceneObject:
    """X on the table next to Y, touching it (half the time) or up to 4 cm away."""
    gap = 0.0005 if rng.random() < 0.5 else rng.uniform(0.002, 0.04)
    a = rng.uniform(-np.pi, np.pi)
    d = np.array([np.cos(a), np.sin(a)])
    probe = set_on(x, q, y.position[:2], 0.0)
    from scenegen.collision import signed_distance

    # walk out along d until the surfaces are `gap` apart (bisection on the distance)
    lo, hi = 0.0, 0.5
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        cand = probe.moved(np.array([*(y.position[:2] + mid * d), probe.position[2]]))
        if signed_distance(cand, y) < gap:
            lo = mid
        else:
            hi = mid
    cand = probe.moved(np.array([*(y.position[:2] + hi * d), probe.position[2]]))
    if not ws.inside(cand):
        raise Retry
    return cand
