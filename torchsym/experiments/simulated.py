"""The paper's experiment 1: active vs random learning of symbols, many runs at once.

For each symbol and strategy, ``R`` independent runs start from one situation where the symbol
holds (drawn at random per run), then ask ``queries`` questions, each time choosing among
``candidates`` fresh situations from a shared bank; after every answer the classification rate
on a fixed test set is recorded. All ``R`` runs go through one batched classifier
(``batch_shape = (R,)``) and one batched acquisition call per query, so 1000 runs cost about
what a handful of sequential ones would.

The simulated teacher is the symbol's oracle, evaluated once for the bank and the test set.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

from torchsym.acquisition.entropy import GlobalEntropyReduction, LocalEntropy, RandomScore
from torchsym.symbols.calibration import symbol_classifier
from torchsym.symbols.data import SymbolData, symbol_data
from torchsym.active.learner import classification_rate
from torchsym.models.gp_classifier import GPSymbolClassifier

__all__ = [
    "BUILD_COLUMNS",
    "CURVE_COLUMNS",
    "batched_runs",
    "plot_fig2",
    "plot_fig3",
    "run_experiment",
    "run_robot_experiment",
]

logger = logging.getLogger(__name__)

CURVE_COLUMNS = ("symbol", "strategy", "query", "mean", "std", "runs")
"""The columns of ``curves.csv``, exactly."""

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
)
"""The columns of experiment 2's ``builds.csv``: one row per built query."""


def _draw(available: Tensor, k: int, generator: torch.Generator) -> Tensor:
    """``k`` random available indices per run without replacement, ``R x k``."""
    u = torch.rand(available.shape, generator=generator, dtype=torch.float64)
    u = u.masked_fill(~available, -1.0)
    return u.topk(k, dim=-1).indices


def batched_runs(
    data: SymbolData,
    strategy: str,
    runs: int,
    queries: int,
    candidates: int = 100,
    references: int = 100,
    seed: int = 0,
    classifier: Callable[[], GPSymbolClassifier] | None = None,
    progress: Callable[[int], None] | None = None,
) -> Tensor:
    """``runs`` independent active-learning runs of one strategy, batched.

    Args:
        data: The symbol's bank and test set.
        strategy: ``random``, ``local`` or ``global``.
        runs: ``R``.
        queries: Questions per run after the initial positive example.
        candidates: Fresh candidates per query and run.
        references: Reference situations per run for ``global`` (from the bank).
        seed: Seed of the initial examples, the candidate draws and the references.
        classifier: Makes the (batched) classifier; default
            :func:`~torchsym.symbols.calibration.symbol_classifier` of the data's symbol.
        progress: Called with the query number after each query.

    Returns:
        Classification rates on the test set, shape ``(queries + 1) x R`` (row 0: after the
        initial example).

    Raises:
        ValueError: For an unknown strategy or a bank without positive situations.
    """
    if strategy not in ("random", "local", "global"):
        raise ValueError(f"unknown strategy {strategy!r}; expected random, local or global")
    g = torch.Generator().manual_seed(seed)
    Xb, yb = data.X_bank, data.y_bank
    n_bank = len(yb)
    pos = (yb == 1).nonzero().squeeze(-1)
    if len(pos) == 0:
        raise ValueError(f"{data.symbol}: the bank has no situation where the symbol holds")
    if candidates > n_bank - queries - 1:
        raise ValueError(f"candidates ({candidates}) must be below the bank size minus queries")
    r = torch.arange(runs)
    first = pos[torch.randint(len(pos), (runs,), generator=g)]
    chosen = [first]
    available = torch.ones(runs, n_bank, dtype=torch.bool)
    available[r, first] = False
    ref = None
    if strategy == "global":
        ref = Xb[_draw(torch.ones(runs, n_bank, dtype=torch.bool), references, g)]  # R x K x d
    rates = torch.empty(queries + 1, runs, dtype=Xb.dtype)
    model = symbol_classifier(data.symbol) if classifier is None else classifier()
    for q in range(queries + 1):
        idx = torch.stack(chosen, dim=-1)  # R x n
        model.fit(Xb[idx], yb[idx])
        rates[q] = classification_rate(model, data.X_test, data.y_test)
        if q == queries:
            break
        cand = _draw(available, candidates, g)  # R x C
        Xc = Xb[cand]
        if strategy == "random":
            scores = RandomScore(model, generator=g)(Xc)
        elif strategy == "local":
            scores = LocalEntropy(model)(Xc)
        else:
            scores = GlobalEntropyReduction(model, ref)(Xc)
        pick = cand[r, scores.argmax(-1)]
        available[r, pick] = False
        chosen.append(pick)
        if progress is not None:
            progress(q + 1)
    return rates


def run_experiment(
    out: str | Path,
    symbols: Sequence[str] = ("upright", "on", "close"),
    strategies: Sequence[str] = ("random", "local", "global"),
    runs: int = 1000,
    queries: int = 20,
    test: int = 5000,
    bank: int = 5000,
    candidates: int = 100,
    references: int = 100,
    seed: int = 0,
    progress: Callable[[str, str, int], None] | None = None,
) -> Path:
    """Run experiment 1 and write ``curves.csv``, ``fig2.png`` and ``config.json`` to ``out``.

    Each (symbol, strategy) block of rows is appended to ``curves.csv`` and flushed as soon as
    it is done, and ``config.json`` records the configuration and the time of each block, so
    an interrupted run keeps what it finished.

    Returns:
        The output folder.

    Raises:
        ValueError: For sizes that do not fit together (naming the argument) or an output
            path that is a file; checked before any work.
    """
    for name, v in (("runs", runs), ("queries", queries), ("test", test), ("bank", bank)):
        if v < 1:
            raise ValueError(f"run_experiment: {name} must be >= 1, got {v}")
    if not 1 <= candidates < bank - queries:
        raise ValueError(
            f"run_experiment: candidates ({candidates}) must be at least 1 and below bank "
            f"({bank}) minus queries ({queries})"
        )
    if "global" in strategies and not 1 <= references <= bank:
        raise ValueError(
            f"run_experiment: references ({references}) must be between 1 and bank ({bank})"
        )
    out = _output_folder(out, "run_experiment")
    config: dict[str, Any] = {
        "symbols": list(symbols),
        "strategies": list(strategies),
        "runs": runs,
        "queries": queries,
        "test": test,
        "bank": bank,
        "candidates": candidates,
        "references": references,
        "seed": seed,
        "threads": torch.get_num_threads(),
        "seconds": {},
        "finished": False,
    }
    curves = out / "curves.csv"
    with open(curves, "w", encoding="utf-8") as f:
        f.write(",".join(CURVE_COLUMNS) + "\n")
    t_all = time.perf_counter()
    for sym in symbols:
        t0 = time.perf_counter()
        data = symbol_data(sym, bank, test, seed)
        config["seconds"][f"{sym}/data"] = round(time.perf_counter() - t0, 2)
        for strat in strategies:
            t0 = time.perf_counter()
            cb = None if progress is None else (lambda q, s=sym, st=strat: progress(s, st, q))
            rates = batched_runs(
                data, strat, runs, queries, candidates, references, seed, progress=cb
            )
            _append_curves(curves, sym, strat, rates)
            config["seconds"][f"{sym}/{strat}"] = round(time.perf_counter() - t0, 2)
            _write_json(out / "config.json", config)
    config["seconds"]["total"] = round(time.perf_counter() - t_all, 2)
    config["finished"] = True
    _write_json(out / "config.json", config)
    plot_fig2(curves, out / "fig2.png")
    return out


def _output_folder(out: str | Path, caller: str) -> Path:
    """The output folder, made if missing; a path that is a file is refused."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{caller}: output {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    return out


def _append_curves(path: Path, symbol: str, strategy: str, rates: Tensor) -> None:
    """Append the mean and std over runs of ``rates`` (``(queries + 1) x R``) to curves.csv."""
    runs = rates.shape[-1]
    mean = rates.mean(-1)
    std = rates.std(-1) if runs > 1 else torch.zeros_like(mean)
    with open(path, "a", encoding="utf-8") as f:
        for q in range(rates.shape[0]):
            f.write(f"{symbol},{strategy},{q},{mean[q]:.6f},{std[q]:.6f},{runs}\n")


def _write_json(path: Path, obj: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)


def plot_fig2(curves: str | Path, path: str | Path, std_panel: bool = True) -> None:
    """Draw Fig. 2 from ``curves.csv``: mean rate per symbol, and the std of one learner.

    Args:
        curves: The CSV written by :func:`run_experiment` (or :func:`run_robot_experiment`).
        path: The PNG to write.
        std_panel: Add the panel of the std of one learner (Fig. 2; Fig. 3 has none).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = Path(curves).read_text(encoding="utf-8").splitlines()[1:]
    table: dict[tuple[str, str], list[tuple[int, float, float]]] = {}
    for line in rows:
        sym, strat, q, mean, std, _ = line.split(",")
        table.setdefault((sym, strat), []).append((int(q), float(mean), float(std)))
    symbols = list(dict.fromkeys(k[0] for k in table))
    panels = len(symbols) + (1 if std_panel else 0)
    fig = Figure(figsize=(4 * panels, 3.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, panels, squeeze=False)[0]
    styles = {"random": ":", "local": "--", "global": "-"}
    for ax, sym in zip(axes, symbols, strict=False):
        for (s, strat), pts in table.items():
            if s == sym:
                q, m, _ = zip(*pts, strict=True)
                ax.plot(q, m, styles.get(strat, "-"), label=strat)
        ax.set_title(sym)
        ax.set_xlabel("queries")
        ax.set_ylabel("classification rate")
        ax.legend()
        ax.grid(alpha=0.3)
    if not std_panel:
        fig.tight_layout()
        fig.savefig(path)
        return
    ax = axes[-1]
    for (sym, strat), pts in table.items():
        q, _, sd = zip(*pts, strict=True)
        ax.plot(q, sd, styles.get(strat, "-"), label=f"{sym} {strat}")
    ax.set_title("std of one learner")
    ax.set_xlabel("queries")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)


def plot_fig3(
    curves: str | Path,
    builds: str | Path,
    path: str | Path,
    reference: str | Path | None = None,
) -> None:
    """Draw Fig. 3 of experiment 2: per symbol the rate, the feature error and failed builds.

    Row 1: mean classification rate per strategy against queries, with the noise-free curves
    of experiment 1 (``reference``, thin grey) for the gap. Row 2: mean distance between the
    planned and the sensed features. Row 3: share of queries whose build had a failed
    operation.

    Args:
        curves: ``curves.csv`` of :func:`run_robot_experiment`.
        builds: Its ``builds.csv``.
        path: The PNG to write.
        reference: ``curves.csv`` of experiment 1 (:func:`run_experiment`), optional.
    """
    import csv

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    def table(file: str | Path) -> dict[tuple[str, str], list[tuple[int, float]]]:
        out: dict[tuple[str, str], list[tuple[int, float]]] = {}
        with open(file, encoding="utf-8") as f:
            for r in csv.DictReader(f):
                out.setdefault((r["symbol"], r["strategy"]), []).append(
                    (int(r["query"]), float(r["mean"]))
                )
        return out

    rates = table(curves)
    ref = table(reference) if reference is not None else {}
    per_query: dict[tuple[str, str, int], list[tuple[float, bool]]] = {}
    with open(builds, encoding="utf-8") as f:
        for r in csv.DictReader(f):
            key = (r["symbol"], r["strategy"], int(r["query"]))
            per_query.setdefault(key, []).append(
                (float(r["feature_error"]), int(r["failed_operations"]) > 0)
            )
    symbols = list(dict.fromkeys(k[0] for k in rates))
    fig = Figure(figsize=(4.2 * len(symbols), 8.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, len(symbols), squeeze=False)
    styles = {"random": ":", "local": "--", "global": "-"}
    for j, sym in enumerate(symbols):
        top, mid, low = axes[0, j], axes[1, j], axes[2, j]
        for (s, strat), pts in sorted(ref.items()):
            if s == sym:
                q, m = zip(*pts, strict=True)
                top.plot(q, m, styles.get(strat, "-"), color="0.7", lw=1)
        for (s, strat), pts in rates.items():
            if s != sym:
                continue
            q, m = zip(*pts, strict=True)
            line = top.plot(q, m, styles.get(strat, "-"), lw=2, label=f"{strat} (robot)")[0]
            qs = sorted(k[2] for k in per_query if k[0] == sym and k[1] == strat)
            err = [
                sum(e for e, _ in per_query[sym, strat, k]) / len(per_query[sym, strat, k])
                for k in qs
            ]
            bad = [
                sum(b for _, b in per_query[sym, strat, k]) / len(per_query[sym, strat, k])
                for k in qs
            ]
            mid.plot(qs, err, styles.get(strat, "-"), color=line.get_color())
            low.plot(qs, bad, styles.get(strat, "-"), color=line.get_color())
        top.set_title(sym + (" (grey: experiment 1, no robot)" if ref else ""), fontsize=9)
        top.set_ylabel("classification rate")
        top.legend(fontsize=7)
        mid.set_ylabel("planned vs sensed features")
        low.set_ylabel("builds with a failed operation")
        low.set_ylim(-0.05, 1.05)
        low.set_xlabel("queries")
        for ax in (top, mid, low):
            ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)


def _append_scenes(path: Path, rec: Any, symbol: str, strategy: str, run: int, query: int) -> None:
    """Append a query's planned and built scenes to a scene file, two lines tagged in ``extra``.

    They can be rendered (``scenegen render``) or handed to ``build`` again.
    """
    from scenegen.io import dumps_scene

    tag = {"symbol": symbol, "strategy": strategy, "run": run, "query": query}
    with open(path, "a", encoding="utf-8") as f:
        for kind, sit in (("planned", rec.planned), ("built", rec.built)):
            extra = {**dict(sit.scene.extra), "experiment2": {**tag, "scene": kind}}
            if kind == "built":
                extra["experiment2"]["label"] = bool(rec.label)
            f.write(dumps_scene(dataclasses.replace(sit.scene, extra=extra)) + "\n")


def run_robot_experiment(
    out: str | Path,
    symbols: Sequence[str] = ("on", "close"),
    strategies: Sequence[str] = ("random", "local", "global"),
    runs: int = 3,
    queries: int = 20,
    test: int = 5000,
    candidates: int = 30,
    seed: int = 0,
    robot: Any = None,
    builder: Callable[..., Any] | None = None,
    progress: Callable[[str, str, int], None] | None = None,
    keep_faces: bool = False,
) -> Path:
    """Experiment 2 in simulation: the robot builds every query (:class:`RobotLearner`).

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
        builder: Replaces :func:`kinematics.execution.build` (tests).
        progress: Called with ``(symbol, strategy, query)`` after each query.
        keep_faces: Candidates keep every object's resting face (:class:`RobotLearner`).

    Returns:
        The output folder.

    Raises:
        ValueError: For sizes below 1 or an output path that is a file.
    """
    from scenegen.oracles import ORACLES
    from torchsym.symbols.calibration import symbol_classifier as make_classifier
    from torchsym.symbols.data import SYMBOL_FEATURES, TEST_SEED_OFFSET, labelled
    from torchsym.symbols.features import feature_map
    from torchsym.active.learner import classification_rate
    from torchsym.active.robot import RobotLearner
    from torchsym.symbols.symbol import Symbol
    from torchsym.active.teachers import OracleTeacher

    for name, v in (
        ("runs", runs),
        ("queries", queries),
        ("test", test),
        ("candidates", candidates),
    ):
        if v < 1:
            raise ValueError(f"run_robot_experiment: {name} must be >= 1, got {v}")
    unknown = [s for s in symbols if s not in SYMBOL_FEATURES or s not in ORACLES]
    if unknown:
        raise ValueError(f"run_robot_experiment: no oracle for symbols {unknown}")
    out = _output_folder(out, "run_robot_experiment")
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
    builds, curves = out / "builds.csv", out / "curves.csv"
    builds.write_text(",".join(BUILD_COLUMNS) + "\n", encoding="utf-8")
    scenes = out / "built.jsonl"
    scenes.write_text("", encoding="utf-8")
    curves.write_text(",".join(CURVE_COLUMNS) + "\n", encoding="utf-8")
    t_all = time.perf_counter()
    for sym in symbols:
        X_test, y_test = labelled(sym, test, seed + TEST_SEED_OFFSET)
        fmap = feature_map(SYMBOL_FEATURES[sym])
        for strat in strategies:
            t0 = time.perf_counter()
            rates = torch.empty(queries + 1, runs, dtype=X_test.dtype)
            for r in range(runs):
                symbol = Symbol(sym, fmap.arity, fmap, make_classifier(sym))
                learner = RobotLearner(
                    symbol,
                    strat,
                    OracleTeacher(sym),
                    robot=robot,
                    candidates=candidates,
                    seed=seed + r,
                    builder=builder,
                    keep_faces=keep_faces,
                )
                rates[0, r] = classification_rate(symbol.classifier, X_test, y_test)
                for q in range(1, queries + 1):
                    rec = learner.step()
                    rates[q, r] = classification_rate(symbol.classifier, X_test, y_test)
                    with open(builds, "a", encoding="utf-8") as f:
                        f.write(
                            f"{sym},{strat},{r},{q},{rates[q, r]:.6f},{int(rec.label)},"
                            f"{rec.feature_error:.6f},{rec.operations},"
                            f"{rec.failed_operations},{rec.seconds:.3f}\n"
                        )
                    _append_scenes(scenes, rec, sym, strat, r, q)
                    if progress is not None:
                        progress(sym, strat, q)
            _append_curves(curves, sym, strat, rates)
            config["seconds"][f"{sym}/{strat}"] = round(time.perf_counter() - t0, 2)
            _write_json(out / "config.json", config)
    config["seconds"]["total"] = round(time.perf_counter() - t_all, 2)
    config["finished"] = True
    _write_json(out / "config.json", config)
    plot_fig3(curves, builds, out / "fig3.png")
    return out
