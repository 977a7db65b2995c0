"""Situations for ``close(X, Y)``: 2–5 objects, the pair's distance spread around 0.15 m.

Most pairs lie between 3 and 33 cm apart, centred on the oracle's 0.15 m boundary, and a few
are stacked on each other.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from scenegen.errors import Retry
from scenegen.oracles import CLOSE_DISTANCE
from scenegen.samplers.common import can_carry, fresh_objects, random_rest, scatter, stack_on
from scenegen.samplers.placement import CLEARANCE, Workspace, free_spot, set_on, xy_gap
from scenegen.scene import Query, Scene, SceneObject, Table
from scenegen.shapes import Tray

__all__ = ["sample_close"]


def sample_close(
    rng: np.random.Generator,
    table: Table | None = None,
    objects: Sequence[SceneObject] | None = None,
) -> Scene:
    """One situation for ``close(X, Y)``.

    Args:
        rng: Random generator.
        table: The table (default 1.2 x 0.8 m).
        objects: Re-arrange exactly these objects (at least two).

    Returns:
        A scene whose ``query`` is ``close(X, Y)``.

    Raises:
        Retry: If this draw failed (the caller draws again).
        ValueError: If fewer than two objects are given.
    """
    table = table or Table()
    ws = Workspace(table)
    if objects is None:
        n = int(rng.integers(2, 6))
        objs = fresh_objects(rng, [str(k) for k in rng.choice(["box", "ball", "cylinder"], size=n)])
    else:
        objs = list(objects)
        if len(objs) < 2:
            raise ValueError("sample_close: needs at least two objects")
    i, j = rng.choice(len(objs), size=2, replace=False)
    x, y = objs[int(i)], objs[int(j)]
    rest = [o for o in objs if o is not x and o is not y]
    qx, qy = random_rest(rng, x), random_rest(rng, y)
    xs = free_spot(rng, ws, [], x, qx)
    if can_carry(xs) and not isinstance(y.shape, Tray) and rng.random() < 0.08:
        placed = [xs, stack_on(y, qy, xs, rng.uniform(-0.005, 0.005, size=2))]
    else:
        r = (
            rng.uniform(0.6, 1.4) * CLOSE_DISTANCE
            if rng.random() < 0.6
            else rng.uniform(0.03, 2.2 * CLOSE_DISTANCE)
        )
        for _ in range(30):
            a = rng.uniform(-np.pi, np.pi)
            xy = xs.position[:2] + r * np.array([np.cos(a), np.sin(a)])
            ys = set_on(y, qy, xy, 0.0)
            if ws.inside(ys) and xy_gap(ys, xs) >= CLEARANCE:
                placed = [xs, ys]
                break
        else:
            raise Retry
    placed = scatter(rng, ws, placed, rest)
    return Scene(tuple(placed), table, Query("close", (x.name, y.name)))
