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

import json
import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

from torchsym.acquisition import GlobalEntropyReduction, LocalEntropy, RandomScore
from torchsym.calibration import symbol_classifier
from torchsym.data import SymbolData, symbol_data
from torchsym.learning import classification_rate
from torchsym.models import GPSymbolClassifier

__all__ = [
    "CURVE_COLUMNS",
    "batched_runs",
    "plot_fig2",
    "run_experiment",
]

logger = logging.getLogger(__name__)

CURVE_COLUMNS = ("symbol", "strategy", "query", "mean", "std", "runs")
"""The columns of ``curves.csv``, exactly."""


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
            :func:`~torchsym.calibration.symbol_classifier` of the data's symbol.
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
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"run_experiment: output {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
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
            mean, std = rates.mean(-1), rates.std(-1) if runs > 1 else torch.zeros(queries + 1)
            with open(curves, "a", encoding="utf-8") as f:
                for q in range(queries + 1):
                    f.write(f"{sym},{strat},{q},{mean[q]:.6f},{std[q]:.6f},{runs}\n")
                f.flush()
            config["seconds"][f"{sym}/{strat}"] = round(time.perf_counter() - t0, 2)
            _write_json(out / "config.json", config)
    config["seconds"]["total"] = round(time.perf_counter() - t_all, 2)
    config["finished"] = True
    _write_json(out / "config.json", config)
    plot_fig2(curves, out / "fig2.png")
    return out


def _write_json(path: Path, obj: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)


def plot_fig2(curves: str | Path, path: str | Path) -> None:
    """Draw Fig. 2 from ``curves.csv``: mean rate per symbol, and the std of one learner.

    Args:
        curves: The CSV written by :func:`run_experiment`.
        path: The PNG to write.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = Path(curves).read_text(encoding="utf-8").splitlines()[1:]
    table: dict[tuple[str, str], list[tuple[int, float, float]]] = {}
    for line in rows:
        sym, strat, q, mean, std, _ = line.split(",")
        table.setdefault((sym, strat), []).append((int(q), float(mean), float(std)))
    symbols = list(dict.fromkeys(k[0] for k in table))
    fig = Figure(figsize=(4 * (len(symbols) + 1), 3.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(symbols) + 1, squeeze=False)[0]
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
