"""The paper's experiments as independent units, run by an executor of one's choice.

The seam is :class:`~torchsym.experiments.executors.Executor`: an experiment is a list of
:class:`~torchsym.experiments.units.Unit` s (a block of runs, one robot run, one clean-up run),
each a pure function of its parameters and seed that returns its rows
(:class:`~torchsym.experiments.units.UnitFunction`); an executor runs them here
(:class:`~torchsym.experiments.executors.LocalExecutor`, ``workers`` processes) or on Ray
(:class:`~torchsym.experiments.executors.RayExecutor`, the ``torchsym[ray]`` extra), and
:mod:`~torchsym.experiments.sweep` journals each finished unit in ``DIR/units.jsonl``, resumes a
killed run and writes the outputs in the units' order: the same bytes for every executor.

- :mod:`~torchsym.experiments.simulated` (experiment 1, Fig. 2): active vs random learning from a
  bank of simulated situations; ``R`` runs as one batched :class:`~torchsym.active.Learner`;
  a teacher who errs (:func:`noisy_answers`, ``benchmarks/noisy_teacher.py``).
- :mod:`~torchsym.experiments.robot` (experiment 2, Fig. 3): the robot builds every query
  (:class:`~torchsym.active.RobotSource`); the teacher labels what was built.
- :mod:`~torchsym.experiments.cleanup` (experiment 3, Fig. 5): the clean-up task planned with
  PRADA over symbols grounded actively, randomly or by the oracle.
- :mod:`~torchsym.experiments.output` (the output folder, ``curves.csv``, ``config.json``) and
  :mod:`~torchsym.experiments.plots` (the figures).
- :mod:`~torchsym.experiments.units` (units, the journal), :mod:`~torchsym.experiments.executors`
  (local, Ray) and :mod:`~torchsym.experiments.sweep` (running units into a folder).
"""

from torchsym.experiments.cleanup import run_cleanup_experiment
from torchsym.experiments.executors import (
    EXECUTORS,
    Executor,
    ExecutorName,
    LocalExecutor,
    RayExecutor,
    make_executor,
)
from torchsym.experiments.output import CURVE_COLUMNS
from torchsym.experiments.plots import plot_fig2, plot_fig3, plot_fig5, plot_learn_curve
from torchsym.experiments.robot import BUILD_COLUMNS, run_robot_experiment
from torchsym.experiments.simulated import batched_runs, noisy_answers, run_experiment
from torchsym.experiments.sweep import Assembler, SweepProgress, prepare_folder, run_units
from torchsym.experiments.units import Unit, UnitFunction, UnitOutcome, UnitsFailedError

__all__ = [
    "BUILD_COLUMNS",
    "CURVE_COLUMNS",
    "EXECUTORS",
    "Assembler",
    "Executor",
    "ExecutorName",
    "LocalExecutor",
    "RayExecutor",
    "SweepProgress",
    "Unit",
    "UnitFunction",
    "UnitOutcome",
    "UnitsFailedError",
    "batched_runs",
    "make_executor",
    "noisy_answers",
    "plot_fig2",
    "plot_fig3",
    "plot_fig5",
    "plot_learn_curve",
    "prepare_folder",
    "run_cleanup_experiment",
    "run_experiment",
    "run_robot_experiment",
    "run_units",
]
