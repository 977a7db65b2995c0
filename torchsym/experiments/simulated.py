"""Experiment 1 (paper, Fig. 2): active vs random learning of symbols, many runs at once.

For each symbol and strategy, ``R`` independent runs start from one situation where the symbol
holds (the first of a seeded random order of the bank), then ask ``queries`` questions, each
time choosing among ``candidates`` fresh situations from a shared bank; after every answer the
classification rate on a fixed test set is recorded. The runs are one
:class:`~torchsym.active.Learner` over a :class:`~torchsym.active.SituationBank` of ``R`` runs:
one batched classifier (``batch_shape = (R,)``) and one batched acquisition call per query, so
1000 runs cost about what a handful of sequential ones would. Run ``r`` is seeded ``seed + r``
and makes the choices a single learner with that seed makes.

The simulated teacher is the symbol's oracle, evaluated once for the bank and the test set.
A teacher who errs (:func:`noisy_answers`) is a table of answers per run and bank situation,
each flipped with probability ``p``: :func:`batched_runs` takes it as ``answers``, so that a
noise-aware and a noise-unaware model meet the very same teacher (a run never asks about a
situation twice, so each of its answers is flipped independently).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

from torchsym.acquisition import STRATEGIES, Strategy, check_strategy
from torchsym.active import Learner, SituationBank, classification_rate
from torchsym.errors import InputDataError
from torchsym.experiments.executors import Executor, LocalExecutor
from torchsym.experiments.output import CURVE_COLUMNS, CurveGroups
from torchsym.experiments.plots import plot_fig2
from torchsym.experiments.sweep import SweepProgress, prepare_folder, run_units
from torchsym.experiments.units import Unit
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.symbols.data import SymbolData, symbol_data
from torchsym.symbols.registry import symbol_classifier
from torchsym.symbols.symbol import Symbol

__all__ = [
    "batched_runs",
    "experiment1_unit",
    "experiment1_units",
    "noisy_answers",
    "run_experiment",
]


def noisy_answers(labels: Tensor, runs: int, p: float, seed: int) -> Tensor:
    """The answers of a teacher who flips each one with probability ``p``, per run.

    Args:
        labels: The oracle's labels of the bank, ``N`` (0.0 or 1.0).
        runs: ``R``.
        p: The flip probability, in ``[0, 1]``.
        seed: Seeds the flips (one generator for all runs).

    Returns:
        ``R x N``: run ``r``'s answer about bank situation ``i``, ``labels`` flipped where
        ``U(0, 1) < p``, in ``labels``' dtype.

    Raises:
        InputDataError: For ``p`` outside ``[0, 1]`` or ``runs < 1``.
    """
    if not 0.0 <= p <= 1.0 or runs < 1:
        raise InputDataError(f"noisy_answers: p must be in [0, 1] and runs >= 1, got {p}, {runs}")
    g = torch.Generator().manual_seed(seed)
    flips = torch.rand(runs, labels.shape[-1], generator=g) < p
    return torch.where(flips.to(labels.device), 1 - labels, labels)


def batched_runs(
    data: SymbolData,
    strategy: Strategy,
    runs: int,
    queries: int,
    candidates: int = 100,
    references: int = 100,
    seed: int = 0,
    classifier: Callable[[], GPSymbolClassifier] | None = None,
    progress: Callable[[int], None] | None = None,
    *,
    answers: Tensor | None = None,
) -> Tensor:
    """``runs`` independent active-learning runs of one strategy: one batched learner.

    Args:
        data: The symbol's bank and test set.
        strategy: ``random``, ``local`` or ``global``.
        runs: ``R``.
        queries: Questions per run after the initial positive example.
        candidates: Fresh candidates per query and run.
        references: Reference situations per run (from the bank; used by ``global``).
        seed: Run ``r`` is seeded ``seed + r`` (its first example, references, candidates).
        classifier: Makes the (batched) classifier; default: the registry's for the symbol.
        progress: Called with the query number after each query.
        answers: The teacher's answers, ``R x N_bank`` (run ``r`` about bank situation
            ``i``; e.g. :func:`noisy_answers`); default the oracle's, ``data.y_bank``. The
            initial example is the oracle's positive either way.

    Returns:
        Classification rates on the test set, shape ``(queries + 1) x R`` (row 0: after the
        initial example).

    Raises:
        UnknownStrategyError: For an unknown strategy.
        InputDataError: For a bank without positive situations, too few situations, or
            ``answers`` of the wrong shape.
    """
    strategy = check_strategy(strategy)
    n_bank = len(data.y_bank)
    if answers is not None and answers.shape != (runs, n_bank):
        raise InputDataError(
            f"answers has shape {tuple(answers.shape)}, expected (runs, bank) = {(runs, n_bank)}"
        )
    rows = torch.arange(runs)
    if not bool((data.y_bank == 1).any()):
        raise InputDataError(f"{data.symbol}: the bank has no situation where the symbol holds")
    if candidates > n_bank - queries - 1:
        raise InputDataError(f"candidates ({candidates}) must be below the bank size minus queries")
    model = symbol_classifier(data.symbol) if classifier is None else classifier()
    symbol = Symbol(data.symbol, data.fmap.arity, data.fmap, model)
    bank = SituationBank(data.X_bank, runs=runs, candidates=candidates, references=references)
    learner = Learner(symbol, strategy, bank, seed=seed)
    first = bank.first_positive_index(learner.generator, data.y_bank)
    learner.tell(learner.show(bank.offer(first)), data.y_bank[first])
    rates = torch.empty(queries + 1, runs, dtype=data.X_bank.dtype)
    rates[0] = classification_rate(model, data.X_test, data.y_test)
    for q in range(1, queries + 1):
        p = learner.ask()
        learner.tell(p, data.y_bank[p.index] if answers is None else answers[rows, p.index])
        rates[q] = classification_rate(model, data.X_test, data.y_test)
        if progress is not None:
            progress(q)
    return rates


def experiment1_units(
    symbols: Sequence[str],
    strategies: Sequence[Strategy],
    runs: int,
    block: int,
    params: Mapping[str, Any],
    cpus: int = 1,
) -> list[Unit]:
    """Experiment 1's units: per symbol and strategy, the runs in blocks of ``block``.

    Args:
        symbols: The symbols.
        strategies: The strategies.
        runs: ``R`` runs per symbol and strategy.
        block: Runs per unit (the last block may be smaller): one batched learner each.
        params: The parameters every unit shares (``queries``, ``test``, ``bank``,
            ``candidates``, ``references``, ``seed``).
        cpus: Each unit's torch threads.

    Returns:
        The units in the order of ``curves.csv``; block ``b`` of runs ``first`` to ``last``
        is keyed ``SYMBOL/STRATEGY/runsFIRST-LAST``.
    """
    units = []
    for sym in symbols:
        for strat in strategies:
            for first in range(0, runs, block):
                n = min(block, runs - first)
                key = f"{sym}/{strat}/runs{first}-{first + n - 1}"
                p = {**params, "symbol": sym, "strategy": strat, "first_run": first, "runs": n}
                units.append(Unit(key=key, params=p, cpus=cpus))
    return units


@functools.lru_cache(maxsize=2)
def _data(symbol: str, bank: int, test: int, seed: int) -> SymbolData:
    """A symbol's bank and test set, sampled once per process for all its units."""
    return symbol_data(symbol, bank, test, seed)


def experiment1_unit(params: Mapping[str, Any]) -> dict[str, Any]:
    """One unit of experiment 1: a block of runs of one symbol and strategy.

    Run ``first_run + j`` of the block is seeded ``seed + first_run + j``, as in
    :func:`batched_runs`.

    Args:
        params: ``symbol``, ``strategy``, ``first_run``, ``runs`` and the shared
            parameters of :func:`experiment1_units`.

    Returns:
        ``{"rates": R_block x (queries + 1) nested lists, "dtype": "float64"}``.
    """
    data = _data(params["symbol"], params["bank"], params["test"], params["seed"])
    rates = batched_runs(
        data,
        params["strategy"],
        params["runs"],
        params["queries"],
        params["candidates"],
        params["references"],
        params["seed"] + params["first_run"],
    )
    return {"rates": rates.T.tolist(), "dtype": str(rates.dtype).removeprefix("torch.")}


class _Curves:
    """Experiment 1's outputs: ``curves.csv`` per symbol and strategy once its blocks are in."""

    def __init__(self, out: Path, units: Sequence[Unit]) -> None:
        self.out = out
        self.groups = CurveGroups(out / "curves.csv", units)

    def start(self) -> None:
        with open(self.out / "curves.csv", "w", encoding="utf-8") as f:
            f.write(",".join(CURVE_COLUMNS) + "\n")

    def add(self, unit: Unit, payload: Mapping[str, Any]) -> None:
        self.groups.add(unit, payload)

    def finish(self) -> None:
        plot_fig2(self.out / "curves.csv", self.out / "fig2.png")


def run_experiment(
    out: str | Path,
    symbols: Sequence[str] = ("upright", "on", "close"),
    strategies: Sequence[Strategy] = STRATEGIES,
    runs: int = 1000,
    queries: int = 20,
    test: int = 5000,
    bank: int = 5000,
    candidates: int = 100,
    references: int = 100,
    seed: int = 0,
    progress: Callable[[SweepProgress], None] | None = None,
    *,
    block: int | None = None,
    executor: Executor | None = None,
    resume: bool = False,
    overwrite: bool = False,
) -> Path:
    """Run experiment 1 and write ``curves.csv``, ``fig2.png`` and ``config.json`` to ``out``.

    Run ``r`` of every symbol and strategy is seeded ``seed + r`` (its first example, references
    and candidate draws): runs with the same seed start from the same example and references
    whatever the strategy, and see the same first candidates (the random strategy's scores then
    draw from the same generator).
    The runs of a symbol and strategy are units of ``block`` runs (:func:`experiment1_units`,
    :mod:`~torchsym.experiments.sweep`), run by ``executor`` and journaled in ``units.jsonl``
    as each finishes; a symbol and strategy's rows go to ``curves.csv`` once its blocks are in,
    in the units' order, so the file is the same for any executor and after any number of
    resumes. The numbers depend on ``block`` (one batched learner per block), not on the
    executor. An output folder that holds an earlier run is replaced only with ``overwrite``
    and continued only with ``resume``; until a run ends, its ``config.json`` says
    ``"finished": false``.

    Args:
        out: The output folder.
        symbols: Symbols with an oracle.
        strategies: Of :data:`~torchsym.acquisition.STRATEGIES`.
        runs: Runs per symbol and strategy.
        queries: Questions per run after the initial positive example.
        test: Test situations per symbol.
        bank: Bank situations per symbol.
        candidates: Fresh candidates per query.
        references: References of ``global`` per run.
        seed: The base seed.
        progress: Told where the units stand after every change.
        block: Runs per unit (default all ``runs``: one unit per symbol and strategy).
        executor: Runs the units (default: one after the other in this process).
        resume: Continue the run in ``out``: only the units its journal lacks are run.
        overwrite: Replace the run in ``out``.

    Returns:
        The output folder.

    Raises:
        InputDataError: For sizes that do not fit together (naming the argument), an output
            path that is a file, or a folder that is not this experiment's to resume;
            checked before any work.
        UnitsFailedError: When some units failed after their retries (the others are kept).
    """
    sizes = (("runs", runs), ("queries", queries), ("test", test), ("bank", bank))
    for name, v in (*sizes, ("block", runs if block is None else block)):
        if v < 1:
            raise InputDataError(f"run_experiment: {name} must be >= 1, got {v}")
    if not 1 <= candidates < bank - queries:
        raise InputDataError(
            f"run_experiment: candidates ({candidates}) must be at least 1 and below bank "
            f"({bank}) minus queries ({queries})"
        )
    if "global" in strategies and not 1 <= references <= bank:
        raise InputDataError(
            f"run_experiment: references ({references}) must be between 1 and bank ({bank})"
        )
    for strat in strategies:
        check_strategy(strat)
    executor = LocalExecutor() if executor is None else executor
    block = runs if block is None else min(block, runs)
    shared = {
        "queries": queries,
        "test": test,
        "bank": bank,
        "candidates": candidates,
        "references": references,
        "seed": seed,
    }
    config: dict[str, Any] = {
        "symbols": list(symbols),
        "strategies": list(strategies),
        "runs": runs,
        "block": block,
        **shared,
        "threads": torch.get_num_threads(),
        "executor": executor.name,
    }
    units = experiment1_units(symbols, strategies, runs, block, shared, torch.get_num_threads())
    out = prepare_folder(out, "run_experiment", config, resume=resume, overwrite=overwrite)
    run_units(out, config, units, experiment1_unit, _Curves(out, units), executor, progress)
    return out
