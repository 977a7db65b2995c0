"""The clean-up task's goal and its reward, always by the oracle.

:func:`goal_atoms` are the atoms the task wants true: ``inside(ball, blue tray)`` and
``inside(box, red tray)`` for every ball and box. :func:`objects_in_place` counts those that
hold; the reward of action ``k`` is that count after it minus the count before (grabbing never
pays, putting does), and the discounted cumulative reward after action ``t`` is
``sum_{k<=t} discount^(k-1) r_k`` (:func:`cumulative_rewards`). The optimal behaviour and its
curve are in :mod:`torchsym.cleanup.optimal`.

Every function takes a world, a snapshot or a scene (:data:`~.snapshot.WorldLike`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from scenegen.oracles import ORACLES
from scenegen.scene import SceneObject
from scenegen.shapes import Tray
from torchsym.cleanup.snapshot import WorldLike, as_snapshot
from torchsym.relational.atoms import Atom

__all__ = ["cumulative_rewards", "goal_atoms", "objects_in_place"]


def _tray_named(objects: Iterable[SceneObject], color: str) -> str | None:
    for o in objects:
        if isinstance(o.shape, Tray) and o.color == color:
            return o.name
    return None


def goal_atoms(world: WorldLike) -> list[Atom]:
    """The atoms the clean-up task wants true (the planner's reward counts them).

    ``inside(ball, blue tray)`` and ``inside(box, red tray)`` for every ball and box.

    Args:
        world: A world, snapshot or scene.

    Returns:
        The goal atoms, in object order.
    """
    objs = as_snapshot(world).objects
    red, blue = _tray_named(objs, "red"), _tray_named(objs, "blue")
    out = []
    for o in objs:
        if o.kind == "ball" and blue is not None:
            out.append(Atom("inside", (o.name, blue)))
        elif o.kind == "box" and red is not None:
            out.append(Atom("inside", (o.name, red)))
    return out


def objects_in_place(world: WorldLike) -> int:
    """The real reward's count: balls inside the blue tray plus boxes inside the red one.

    Always by the oracle; a held object is not in any tray.

    Args:
        world: A world, snapshot or scene.
    """
    snap = as_snapshot(world)
    scene = snap.scene
    inside = ORACLES["inside"]
    return sum(1 for a in goal_atoms(snap) if a.args[0] in scene and inside(scene, *a.args))


def cumulative_rewards(counts: Sequence[int], discount: float) -> list[float]:
    """Discounted cumulative rewards from the in-place counts before and after each action.

    Args:
        counts: :func:`objects_in_place` before the first action and after each of ``T``
            actions (``T + 1`` values).
        discount: ``gamma``.

    Returns:
        ``T + 1`` values: ``c_0 = 0`` and ``c_t = sum_{k<=t} gamma^(k-1) (n_k - n_{k-1})``.

    Example:
        >>> cumulative_rewards([1, 1, 2, 2, 1], 0.5)
        [0.0, 0.0, 0.5, 0.5, 0.375]
    """
    out = [0.0]
    for k in range(1, len(counts)):
        out.append(out[-1] + discount ** (k - 1) * (counts[k] - counts[k - 1]))
    return out
