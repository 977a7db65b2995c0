"""The paper's experiments, one module each, sharing one output helper and one plotting module.

- :mod:`~torchsym.experiments.simulated` (experiment 1, Fig. 2): active vs random learning from a
  bank of simulated situations; ``R`` runs as one batched :class:`~torchsym.active.Learner`;
  a teacher who errs (:func:`noisy_answers`, ``benchmarks/noisy_teacher.py``).
- :mod:`~torchsym.experiments.robot` (experiment 2, Fig. 3): the robot builds every query
  (:class:`~torchsym.active.RobotSource`); the teacher labels what was built.
- :mod:`~torchsym.experiments.cleanup` (experiment 3, Fig. 5): the clean-up task planned with
  PRADA over symbols grounded actively, randomly or by the oracle.
- :mod:`~torchsym.experiments.output` (the output folder, ``curves.csv``, ``config.json``) and
  :mod:`~torchsym.experiments.plots` (the figures).
"""

from torchsym.experiments.cleanup import run_cleanup_experiment
from torchsym.experiments.output import CURVE_COLUMNS
from torchsym.experiments.plots import plot_fig2, plot_fig3, plot_fig5, plot_learn_curve
from torchsym.experiments.robot import BUILD_COLUMNS, run_robot_experiment
from torchsym.experiments.simulated import batched_runs, noisy_answers, run_experiment

__all__ = [
    "BUILD_COLUMNS",
    "CURVE_COLUMNS",
    "batched_runs",
    "noisy_answers",
    "plot_fig2",
    "plot_fig3",
    "plot_fig5",
    "plot_learn_curve",
    "run_cleanup_experiment",
    "run_experiment",
    "run_robot_experiment",
]
