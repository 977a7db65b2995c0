"""The clean-up table of the paper's experiment 3 (Fig. 4).

Boxes and balls scattered, a red tray (for the boxes) and a blue tray (for the balls).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from scenegen.samplers.common import fresh_objects, scatter
from scenegen.samplers.placement import Workspace, free_spot, rest_quaternion
from scenegen.scene import Scene, SceneObject, Table
from scenegen.shapes import Tray

__all__ = ["sample_cleanup"]


def sample_cleanup(
    rng: np.random.Generator,
    table: Table | None = None,
    objects: Sequence[SceneObject] | None = None,
) -> Scene:
    """One clean-up table: two trays (``t1`` red, ``t2`` blue) and 3–6 boxes and balls.

    Args:
        rng: Random generator.
        table: The table (default 1.2 x 0.8 m).
        objects: Re-arrange exactly these objects (trays stay upright on the table).

    Returns:
        A scene without a query.

    Raises:
        Retry: If this draw failed (the caller draws again).
    """
    table = table or Table()
    ws = Workspace(table)
    if objects is None:
        n = int(rng.integers(3, 7))
        kinds = ["tray", "tray"] + [str(k) for k in rng.choice(["box", "ball"], size=n)]
        colors: list[str | None] = ["red", "blue"] + [None] * n
        objs = fresh_objects(rng, kinds, colors)
    else:
        objs = list(objects)
    trays = [o for o in objs if isinstance(o.shape, Tray)]
    placed: list[SceneObject] = []
    for t in trays:
        placed.append(free_spot(rng, ws, placed, t, rest_quaternion(rng, 2, 1), clearance=0.05))
    others = [o for o in objs if not isinstance(o.shape, Tray)]
    placed = scatter(rng, ws, placed, others, stack_prob=0.15)
    return Scene(tuple(placed), table)
