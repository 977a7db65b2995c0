"""Experiment 2 (paper, Fig. 3): the robot builds every query and the teacher labels what was built.

Per symbol, strategy and run, one :class:`~torchsym.active.Learner` over a
:class:`~torchsym.active.RobotSource` (run ``r`` seeded ``seed + r``): the robot starts from a
sampled scene where the symbol holds, then builds ``queries`` chosen re-arrangements; the
oracle labels each built scene and the learner learns the sensed features.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from torch import Tensor

from scenegen.io import dumps_scene
from torchsym.acquisition import STRATEGIES, Strategy, check_strategy
from torchsym.active import (
    Learner,
    OracleTeacher,
    Query,
    RobotSource,
    classification_rate,
    first_positive,
)
from torchsym.active.robot import ROBOT_CANDIDATES
from torchsym.errors import InputDataError, TorchsymError, UnknownSymbolError
from torchsym.experiments.executors import Executor, LocalExecutor
from torchsym.experiments.output import CURVE_COLUMNS, CurveGroups
from torchsym.experiments.plots import plot_fig3
from torchsym.experiments.sweep import SweepProgress, prepare_folder, run_units
from torchsym.experiments.units import Unit, UnitFunction
from torchsym.seeds import TEST_SEED_OFFSET
from torchsym.symbols.data import labelled
from torchsym.symbols.registry import symbol_spec

if TYPE_CHECKING:
    from kinematics import Robot

__all__ = [
    "BUILD_COLUMNS",
    "ROBOT_SYMBOLS",
    "TIMING_COLUMNS",
    "experiment2_unit",
    "run_robot_experiment",
]

ROBOT_SYMBOLS = ("upright", "on", "close")
"""The symbols of experiment 2 by default (``torchsym experiment --robot``)."""

BUILD_COLUMNS = (
    "symbol",
    "strategy",
    "run",
    "query",
    "rate",
    "label",
    "feature_error",
    "operations",
    "failed_operations",
    "regrasps",
    "left_out",
    "failures",
)
"""The columns of experiment 2's ``builds.csv``: one row per built query (the same for any
executor and machine: the builds' seconds are in ``timings.csv``)."""

TIMING_COLUMNS = ("symbol", "strategy", "run", "query", "seconds")
"""The columns of experiment 2's ``timings.csv``: each build's seconds of planning and
building."""


def _csv_text(text: str) -> str:
    """A CSV field: quoted, inner quotes doubled, on one line."""
    return '"' + text.replace("\n", " ").replace('"', '""') + '"'


def _scene_lines(rec: Query, symbol: str, strategy: str, run: int, query: int) -> list[str]:
    """A query's planned and built scenes as two scene-file lines, tagged in ``extra``.

    They can be rendered (``scenegen render``) or handed to ``build`` again.
    """
    tag = {"symbol": symbol, "strategy": strategy, "run": run, "query": query}
    b = rec.build
    if b is None:
        raise TorchsymError("experiment 2: a query without a build")
    lines = []
    for kind, sit in (("planned", b.planned), ("built", b.built)):
        extra = {**dict(sit.scene.extra), "experiment2": {**tag, "scene": kind}}
        if kind == "built":
            extra["experiment2"]["label"] = bool(rec.label)
        lines.append(dumps_scene(dataclasses.replace(sit.scene, extra=extra)) + "\n")
    return lines


@functools.lru_cache(maxsize=1)
def _default_robot() -> Robot:
    """The default robot, made once per process."""
    from kinematics import Robot

    return Robot.default()


@functools.lru_cache(maxsize=2)
def _test_set(symbol: str, test: int, seed: int) -> tuple[Tensor, Tensor]:
    """A symbol's simulated test set, sampled once per process for all its units."""
    return labelled(symbol, test, seed + TEST_SEED_OFFSET)


def experiment2_unit(
    params: Mapping[str, Any],
    robot: Robot | None = None,
    builder: Callable[..., Any] | None = None,
) -> dict[str, Any]:
    """One unit of experiment 2: one run of one symbol and strategy, the robot building.

    Args:
        params: ``symbol``, ``strategy``, ``run``, ``queries``, ``test``, ``candidates``,
            ``seed``, ``keep_faces`` (run ``r`` is seeded ``seed + r``).
        robot: The robot (default ``kinematics.Robot.default()``, made once per process).
        builder: Replaces :func:`kinematics.build.build` (tests).

    Returns:
        ``rates`` (``queries + 1``), ``dtype``, ``builds`` (its ``builds.csv`` lines),
        ``scenes`` (its ``built.jsonl`` lines) and ``seconds`` (each build's).

    Raises:
        TorchsymError: If the robot source returns a query without a build.
    """
    sym, strat, r = params["symbol"], params["strategy"], params["run"]
    queries, seed = params["queries"], params["seed"]
    X_test, y_test = _test_set(sym, params["test"], seed)
    symbol = symbol_spec(sym).symbol()
    source = RobotSource(
        sym,
        symbol.features,
        robot=_default_robot() if robot is None and builder is None else robot,
        candidates=params["candidates"],
        seed=seed + r,
        builder=builder,
        keep_faces=params["keep_faces"],
    )
    learner = Learner(symbol, check_strategy(strat), source, seed=seed + r)
    teacher = OracleTeacher(sym)
    first_positive(learner, teacher)
    rates = torch.empty(queries + 1, dtype=X_test.dtype)
    rates[0] = classification_rate(symbol.classifier, X_test, y_test)
    rows, scenes, seconds = [], [], []
    for q in range(1, queries + 1):
        rec = learner.step(teacher)
        b = rec.build
        if b is None:
            raise TorchsymError("experiment 2: the robot source returned no build")
        rates[q] = classification_rate(symbol.classifier, X_test, y_test)
        rows.append(
            f"{sym},{strat},{r},{q},{rates[q]:.6f},{int(rec.label)},"
            f"{b.feature_error:.6f},{b.operations},"
            f"{b.failed_operations},{b.regrasps},"
            f"{b.left_out},{_csv_text(' | '.join(b.failures))}\n"
        )
        scenes += _scene_lines(rec, sym, strat, r, q)
        seconds.append(f"{sym},{strat},{r},{q},{b.seconds:.3f}\n")
    return {
        "rates": rates.tolist(),
        "dtype": str(rates.dtype).removeprefix("torch."),
        "builds": rows,
        "scenes": scenes,
        "timings": seconds,
    }


class _Builds:
    """Experiment 2's outputs, written in the units' order."""

    def __init__(self, out: Path, units: Sequence[Unit]) -> None:
        self.out = out
        self.groups = CurveGroups(out / "curves.csv", units)

    def start(self) -> None:
        o = self.out
        (o / "builds.csv").write_text(",".join(BUILD_COLUMNS) + "\n", encoding="utf-8")
        (o / "built.jsonl").write_text("", encoding="utf-8")
        (o / "curves.csv").write_text(",".join(CURVE_COLUMNS) + "\n", encoding="utf-8")
        (o / "timings.csv").write_text(",".join(TIMING_COLUMNS) + "\n", encoding="utf-8")

    def add(self, unit: Unit, payload: Mapping[str, Any]) -> None:
        for name, key in (
            ("builds.csv", "builds"),
            ("built.jsonl", "scenes"),
            ("timings.csv", "timings"),
        ):
            with open(self.out / name, "a", encoding="utf-8") as f:
                f.writelines(payload[key])
        self.groups.add(unit, payload)

    def finish(self) -> None:
        o = self.out
        plot_fig3(o / "curves.csv", o / "builds.csv", o / "fig3.png")


def run_robot_experiment(
    out: str | Path,
    symbols: Sequence[str] = ROBOT_SYMBOLS,
    strategies: Sequence[Strategy] = STRATEGIES,
    runs: int = 3,
    queries: int = 20,
    test: int = 5000,
    candidates: int = ROBOT_CANDIDATES,
    seed: int = 0,
    robot: Robot | None = None,
    builder: Callable[..., Any] | None = None,
    progress: Callable[[SweepProgress], None] | None = None,
    keep_faces: bool = False,
    *,
    executor: Executor | None = None,
    resume: bool = False,
    overwrite: bool = False,
) -> Path:
    """Experiment 2 in simulation: the robot builds every query (a ``RobotSource``).

    Each run of a symbol and strategy is a unit (:func:`experiment2_unit`), run by
    ``executor`` and journaled in ``units.jsonl`` as it finishes; the outputs are written in
    the units' order (the same bytes for any executor and after any number of resumes):
    ``builds.csv`` (:data:`BUILD_COLUMNS`, a row per query), ``built.jsonl`` (per query the
    planned and the built scene, tagged in ``extra``), ``timings.csv``
    (:data:`TIMING_COLUMNS`: each build's seconds, which no two runs share), ``curves.csv``
    (:data:`CURVE_COLUMNS`, per symbol and strategy once its runs are in), ``fig3.png`` (as
    Fig. 3: mean rate against queries) and ``config.json``.

    Args:
        out: Output folder.
        symbols: Symbols to learn.
        strategies: Strategies to compare.
        runs: Runs per symbol and strategy (each run builds ``queries`` scenes).
        queries: Queries after the initial positive situation.
        test: Simulated test situations per symbol.
        candidates: Candidate re-arrangements per query.
        seed: Base seed (run ``r`` uses ``seed + r``).
        robot: The robot (default ``kinematics.Robot.default()``); only with an in-process
            executor.
        builder: Replaces :func:`kinematics.build.build` (tests); only with an in-process
            executor.
        progress: Told where the units stand after every change.
        keep_faces: Candidates keep every object's resting face
            (:class:`~torchsym.active.RobotSource`).
        executor: Runs the units (default: one after the other in this process).
        resume: Continue the run in ``out``: only the units its journal lacks are run.
        overwrite: Replace an earlier run in ``out`` (refused otherwise).

    Returns:
        The output folder.

    Raises:
        InputDataError: For sizes below 1, an output path that is a file, a folder that is
            not this experiment's to resume, or ``robot``/``builder`` with an executor that
            runs units elsewhere.
        UnknownSymbolError: For a symbol without an oracle.
        UnknownStrategyError: For an unknown strategy.
        UnitsFailedError: When some runs failed after their retries (the others are kept).
    """
    for name, v in (
        ("runs", runs),
        ("queries", queries),
        ("test", test),
        ("candidates", candidates),
    ):
        if v < 1:
            raise InputDataError(f"run_robot_experiment: {name} must be >= 1, got {v}")
    for s in symbols:
        if not symbol_spec(s).has_oracle:
            raise UnknownSymbolError(f"run_robot_experiment: symbol {s!r} has no oracle")
    for s in strategies:
        check_strategy(s)
    executor = LocalExecutor() if executor is None else executor
    if (robot is not None or builder is not None) and not executor.in_process:
        raise InputDataError(
            "run_robot_experiment: a robot or builder object needs an in-process executor "
            "(LocalExecutor(workers=1)); other executors make the default robot in each worker"
        )
    shared = {
        "queries": queries,
        "test": test,
        "candidates": candidates,
        "seed": seed,
        "keep_faces": keep_faces,
    }
    config: dict[str, Any] = {
        "robot": True,
        "symbols": list(symbols),
        "strategies": list(strategies),
        "runs": runs,
        **shared,
        "executor": executor.name,
    }
    units = [
        Unit(
            key=f"{sym}/{strat}/run{r}",
            params={**shared, "symbol": sym, "strategy": strat, "run": r},
        )
        for sym in symbols
        for strat in strategies
        for r in range(runs)
    ]
    out = prepare_folder(out, "run_robot_experiment", config, resume=resume, overwrite=overwrite)
    fn: UnitFunction = experiment2_unit
    if robot is not None or builder is not None:
        fn = functools.partial(experiment2_unit, robot=robot, builder=builder)
    run_units(out, config, units, fn, _Builds(out, units), executor, progress)
    return out
