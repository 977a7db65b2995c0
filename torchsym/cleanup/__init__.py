"""The clean-up world of the paper's experiment 3 (Fig. 4): a table, a hand, symbols and rewards.

The true world and the robot's three motor primitives (``closeHandAround``, ``openHandOver``,
``openHandAt``) are :class:`CleanupWorld` (:mod:`~torchsym.cleanup.world`); a moment of it is a
:class:`Snapshot` (:mod:`~torchsym.cleanup.snapshot`). What the robot perceives, a symbolic
state and a belief over ``inside`` by the oracle or a learned symbol, is
:mod:`~torchsym.cleanup.perception`; the task's goal atoms and the oracle's reward are
:mod:`~torchsym.cleanup.goals`; the optimal behaviour and its closed-form curve are
:mod:`~torchsym.cleanup.optimal`. Releases are settled by :func:`scenegen.settle.settle_scene`.
Experiment 3 itself is :mod:`torchsym.experiments.cleanup`.
"""

from torchsym.cleanup.goals import cumulative_rewards, goal_atoms, objects_in_place
from torchsym.cleanup.optimal import optimal_actions, optimal_curve
from torchsym.cleanup.perception import COLOR_PREDICATES, Grounding, observe, perceive
from torchsym.cleanup.snapshot import Snapshot, WorldLike, as_snapshot
from torchsym.cleanup.world import ACTIONS, CleanupNoise, CleanupWorld

__all__ = [
    "ACTIONS",
    "COLOR_PREDICATES",
    "CleanupNoise",
    "CleanupWorld",
    "Grounding",
    "Snapshot",
    "WorldLike",
    "as_snapshot",
    "cumulative_rewards",
    "goal_atoms",
    "objects_in_place",
    "observe",
    "optimal_actions",
    "optimal_curve",
    "perceive",
]
