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

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

from torchsym.acquisition import STRATEGIES, Strategy, check_strategy
from torchsym.active import Learner, SituationBank, classification_rate
from torchsym.errors import InputDataError
from torchsym.experiments.output import CURVE_COLUMNS, append_curves, output_folder, write_json
from torchsym.experiments.plots import plot_fig2
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.symbols.data import SymbolData, symbol_data
from torchsym.symbols.registry import symbol_classifier
from torchsym.symbols.symbol import Symbol

__all__ = ["batched_runs", "noisy_answers", "run_experiment"]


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
    progress: Callable[[str, str, int], None] | None = None,
    workers: int = 1,
    *,
    overwrite: bool = False,
) -> Path:
    """Run experiment 1 and write ``curves.csv``, ``fig2.png`` and ``config.json`` to ``out``.

    Run ``r`` of every symbol and strategy is seeded ``seed + r`` (its first example, references
    and candidate draws): runs with the same seed start from the same example and references
    whatever the strategy, and see the same first candidates (the random strategy's scores then
    draw from the same generator).
    Each (symbol, strategy) block of rows is appended to ``curves.csv`` and flushed as soon as
    it is done, and ``config.json`` records the configuration and the time of each block, so
    an interrupted run keeps what it finished. ``workers`` processes sample each symbol's
    scenes (:func:`~torchsym.symbols.sampling.sample_stages`: the same data for any number).
    An output folder that holds an earlier run is replaced only with ``overwrite``; until a
    run ends, its ``config.json`` says ``"finished": false``.

    Returns:
        The output folder.

    Raises:
        InputDataError: For sizes that do not fit together (naming the argument) or an output
            path that is a file; checked before any work.
    """
    sizes = (("runs", runs), ("queries", queries), ("test", test), ("bank", bank))
    for name, v in (*sizes, ("workers", workers)):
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
    out = output_folder(out, "run_experiment", overwrite)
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
        "workers": workers,
        "seconds": {},
        "finished": False,
    }
    write_json(out / "config.json", config)  # unfinished, before any result is cut
    curves = out / "curves.csv"
    with open(curves, "w", encoding="utf-8") as f:
        f.write(",".join(CURVE_COLUMNS) + "\n")
    t_all = time.perf_counter()
    for sym in symbols:
        t0 = time.perf_counter()
        data = symbol_data(sym, bank, test, seed, workers)
        config["seconds"][f"{sym}/data"] = round(time.perf_counter() - t0, 2)
        for strat in strategies:
            t0 = time.perf_counter()
            cb = None if progress is None else (lambda q, s=sym, st=strat: progress(s, st, q))
            rates = batched_runs(
                data, strat, runs, queries, candidates, references, seed, progress=cb
            )
            append_curves(curves, sym, strat, rates)
            config["seconds"][f"{sym}/{strat}"] = round(time.perf_counter() - t0, 2)
            write_json(out / "config.json", config)
    config["seconds"]["total"] = round(time.perf_counter() - t_all, 2)
    config["finished"] = True
    write_json(out / "config.json", config)
    plot_fig2(curves, out / "fig2.png")
    return out
