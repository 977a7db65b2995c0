"""The optimal clean-up behaviour: every action succeeding as intended.

:func:`optimal_actions` grabs and puts each misplaced object in turn, tried in a noise-free
copy of the world; its discounted cumulative reward has the closed form of
:func:`optimal_curve` (the ``optimal`` curve of experiment 3, Fig. 5).
"""

from __future__ import annotations

from scenegen.oracles import ORACLES
from scenegen.settle import SettleConfig
from torchsym.cleanup.goals import goal_atoms
from torchsym.cleanup.snapshot import WorldLike, as_snapshot
from torchsym.cleanup.world import CleanupNoise, CleanupWorld
from torchsym.relational.atoms import Atom

__all__ = ["optimal_actions", "optimal_curve"]


def optimal_actions(world: WorldLike, settle: SettleConfig | None = None) -> list[Atom]:
    """The grab/put sequence that tidies the table when every action succeeds as intended.

    Each misplaced ball or box (not inside its tray), the highest first (nothing is taken
    from under another object), in turn: ``closeHandAround(X)``, ``openHandOver(T)``, tried
    in a noise-free copy of the world and kept when X ends inside T. An object that cannot be
    put inside its tray even so (a ball or box too tall for a shallow tray has its centre
    above the rim, which the ``inside`` oracle does not count; no room left) is skipped. A
    held object is put first (into its tray, else on the table).

    Args:
        world: A world, snapshot or scene.
        settle: How the noise-free copy settles releases (default analytic).

    Returns:
        The actions; ``len(...) // 2`` objects get in place (``optimal_curve``'s ``m``).
    """
    snap = as_snapshot(world)
    sim = CleanupWorld(
        snap.scene.replace(objects=tuple(snap.objects)),
        0,
        noise=CleanupNoise.none(),
        settle=settle,
    )
    sim.restore(snap)
    out: list[Atom] = []
    if snap.held is not None:
        goal = [a for a in goal_atoms(sim) if a.args[0] == snap.held.name]
        a = Atom("openHandOver", (goal[0].args[1],)) if goal else Atom("openHandAt", (sim.held,))
        sim.step(a)
        out.append(a)
    inside = ORACLES["inside"]
    misplaced = [a for a in goal_atoms(sim) if not inside(sim.scene, *a.args)]
    misplaced.sort(key=lambda a: (-sim.scene[a.args[0]].bottom_z(), sim.scene.index(a.args[0])))
    for goal in misplaced:
        before, count = sim.snapshot(), sim.in_place()
        pair = [Atom("closeHandAround", (goal.args[0],)), Atom("openHandOver", (goal.args[1],))]
        for a in pair:
            sim.step(a)
        if sim.in_place() > count:
            out += pair
        else:
            sim.restore(before)
    return out


def optimal_curve(misplaced: int, steps: int, discount: float) -> list[float]:
    """The discounted cumulative reward of the optimal behaviour, in closed form.

    Grab, put, grab, put...: action ``2j`` puts the ``j``-th misplaced object in place, so
    ``c_t = sum_{j=1}^{min(floor(t/2), m)} gamma^(2j-1)``.

    Args:
        misplaced: ``m``, the misplaced objects at the start (``len(optimal_actions(w)) // 2``).
        steps: ``T`` actions.
        discount: ``gamma``.

    Returns:
        ``T + 1`` values, ``c_0 = 0``.

    Example:
        >>> optimal_curve(2, 6, 0.5)
        [0.0, 0.0, 0.5, 0.5, 0.625, 0.625, 0.625]
    """
    return [
        float(sum(discount ** (2 * j - 1) for j in range(1, min(t // 2, misplaced) + 1)))
        for t in range(steps + 1)
    ]
