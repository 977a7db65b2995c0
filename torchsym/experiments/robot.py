"""Experiment 2 (paper, Fig. 3): the robot builds every query and the teacher labels what was built.

Per symbol, strategy and run, one :class:`~torchsym.active.Learner` over a
:class:`~torchsym.active.RobotSource` (run ``r`` seeded ``seed + r``): the robot starts from a
sampled scene where the symbol holds, then builds ``queries`` chosen re-arrangements; the
oracle labels each built scene and the learner learns the sensed features.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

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
from torchsym.experiments.output import CURVE_COLUMNS, append_curves, output_folder, write_json
from torchsym.experiments.plots import plot_fig3
from torchsym.seeds import TEST_SEED_OFFSET
from torchsym.symbols.data import labelled
from torchsym.symbols.registry import symbol_spec

if TYPE_CHECKING:
    from kinematics import Robot

__all__ = ["BUILD_COLUMNS", "ROBOT_SYMBOLS", "run_robot_experiment"]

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
    "seconds",
    "regrasps",
    "left_out",
    "failures",
)
"""The columns of experiment 2's ``builds.csv``: one row per built query."""


def _csv_text(text: str) -> str:
    """A CSV field: quoted, inner quotes doubled, on one line."""
    return '"' + text.replace("\n", " ").replace('"', '""') + '"'


def _append_scenes(
    path: Path, rec: Query, symbol: str, strategy: str, run: int, query: int
) -> None:
    """Append a query's planned and built scenes to a scene file, two lines tagged in ``extra``.

    They can be rendered (``scenegen render``) or handed to ``build`` again.
    """
    tag = {"symbol": symbol, "strategy": strategy, "run": run, "query": query}
    with open(path, "a", encoding="utf-8") as f:
        b = rec.build
        if b is None:
            raise TorchsymError("experiment 2: a query without a build")
        for kind, sit in (("planned", b.planned), ("built", b.built)):
            extra = {**dict(sit.scene.extra), "experiment2": {**tag, "scene": kind}}
            if kind == "built":
                extra["experiment2"]["label"] = bool(rec.label)
            f.write(dumps_scene(dataclasses.replace(sit.scene, extra=extra)) + "\n")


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
    progress: Callable[[str, str, int], None] | None = None,
    keep_faces: bool = False,
    *,
    overwrite: bool = False,
) -> Path:
    """Experiment 2 in simulation: the robot builds every query (a ``RobotSource``).

    Writes ``builds.csv`` (:data:`BUILD_COLUMNS`, a row per query as soon as it is answered),
    ``built.jsonl`` (per query the planned and the built scene, tagged in ``extra``),
    ``curves.csv`` (:data:`CURVE_COLUMNS`, per symbol and strategy once its runs are done),
    ``fig3.png`` (as Fig. 3: mean rate against queries) and ``config.json``.

    Args:
        out: Output folder.
        symbols: Symbols to learn.
        strategies: Strategies to compare.
        runs: Runs per symbol and strategy (each run builds ``queries`` scenes).
        queries: Queries after the initial positive situation.
        test: Simulated test situations per symbol.
        candidates: Candidate re-arrangements per query.
        seed: Base seed (run ``r`` uses ``seed + r``).
        robot: The robot (default ``kinematics.Robot.default()``).
        builder: Replaces :func:`kinematics.build.build` (tests).
        progress: Called with ``(symbol, strategy, query)`` after each query.
        keep_faces: Candidates keep every object's resting face
            (:class:`~torchsym.active.RobotSource`).
        overwrite: Replace an earlier run in ``out`` (refused otherwise).

    Returns:
        The output folder.

    Raises:
        InputDataError: For sizes below 1 or an output path that is a file.
        UnknownSymbolError: For a symbol without an oracle.
        UnknownStrategyError: For an unknown strategy.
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
    out = output_folder(out, "run_robot_experiment", overwrite)
    if robot is None and builder is None:
        from kinematics import Robot

        robot = Robot.default()
    config: dict[str, Any] = {
        "robot": True,
        "symbols": list(symbols),
        "strategies": list(strategies),
        "runs": runs,
        "queries": queries,
        "test": test,
        "candidates": candidates,
        "seed": seed,
        "keep_faces": keep_faces,
        "seconds": {},
        "finished": False,
    }
    write_json(out / "config.json", config)  # unfinished, before any result is cut
    builds, curves = out / "builds.csv", out / "curves.csv"
    builds.write_text(",".join(BUILD_COLUMNS) + "\n", encoding="utf-8")
    scenes = out / "built.jsonl"
    scenes.write_text("", encoding="utf-8")
    curves.write_text(",".join(CURVE_COLUMNS) + "\n", encoding="utf-8")
    t_all = time.perf_counter()
    for sym in symbols:
        spec = symbol_spec(sym)
        X_test, y_test = labelled(sym, test, seed + TEST_SEED_OFFSET)
        teacher = OracleTeacher(sym)
        for strat in strategies:
            t0 = time.perf_counter()
            rates = torch.empty(queries + 1, runs, dtype=X_test.dtype)
            for r in range(runs):
                symbol = spec.symbol()
                source = RobotSource(
                    sym,
                    symbol.features,
                    robot=robot,
                    candidates=candidates,
                    seed=seed + r,
                    builder=builder,
                    keep_faces=keep_faces,
                )
                learner = Learner(symbol, check_strategy(strat), source, seed=seed + r)
                first_positive(learner, teacher)
                rates[0, r] = classification_rate(symbol.classifier, X_test, y_test)
                for q in range(1, queries + 1):
                    rec = learner.step(teacher)
                    b = rec.build
                    if b is None:
                        raise TorchsymError("experiment 2: the robot source returned no build")
                    rates[q, r] = classification_rate(symbol.classifier, X_test, y_test)
                    with open(builds, "a", encoding="utf-8") as f:
                        f.write(
                            f"{sym},{strat},{r},{q},{rates[q, r]:.6f},{int(rec.label)},"
                            f"{b.feature_error:.6f},{b.operations},"
                            f"{b.failed_operations},{b.seconds:.3f},{b.regrasps},"
                            f"{b.left_out},{_csv_text(' | '.join(b.failures))}\n"
                        )
                    _append_scenes(scenes, rec, sym, strat, r, q)
                    if progress is not None:
                        progress(sym, strat, q)
            append_curves(curves, sym, strat, rates)
            config["seconds"][f"{sym}/{strat}"] = round(time.perf_counter() - t0, 2)
            write_json(out / "config.json", config)
    config["seconds"]["total"] = round(time.perf_counter() - t_all, 2)
    config["finished"] = True
    write_json(out / "config.json", config)
    plot_fig3(curves, builds, out / "fig3.png")
    return out
