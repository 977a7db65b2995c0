"""The stopping rule's calibration (issue 15, item 4): is the learner's own estimate right?

For each symbol, ``--runs`` independent runs of the global criterion (one batched learner, as
experiment 1), up to ``--queries`` answers each. After every answer it records, per run: the
learner's estimate of its own test rate (:meth:`~torchsym.active.Learner.estimated_rate`,
from the posterior alone), the true test rate, and the expected gain of the best next
question (the score of the next :meth:`~torchsym.active.Learner.ask`).

A run stopped by ``--stop-when-gain-below G`` is the prefix of its trajectory up to the first
answer after which the best next gain is below ``G``: the same seeds ask the same questions
(:meth:`Learner.run` is tested to stop there), so every ``G`` is read off one set of runs.
It prints, per symbol and ``G``: the mean questions asked, the mean final test rate, and the
share of runs whose estimate at the stop is within 0.02 of the test rate (the issue's target:
at least 90%).

Run::

    python benchmarks/stopping.py --runs 100 --queries 40 -o docs/results/stopping
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import time
from pathlib import Path

import torch

from torchsym.active import Learner, SituationBank, classification_rate
from torchsym.symbols import Symbol, symbol_data
from torchsym.symbols.registry import symbol_classifier

THRESHOLDS = (0.01, 0.003, 0.001)
TOLERANCE = 0.02


def trajectories(symbol: str, runs: int, queries: int, seed: int) -> dict[str, torch.Tensor]:
    """``estimate``, ``test`` and ``gain`` after each answer, each ``(queries + 1) x runs``.

    Row ``q``: after the initial example and ``q`` answers; ``gain[q]`` is the best score of
    the question that would come next (the last row's is the one not asked).
    """
    data = symbol_data(symbol, 2000, 5000, seed=seed)
    model = symbol_classifier(symbol)
    sym = Symbol(symbol, data.fmap.arity, data.fmap, model)
    bank = SituationBank(data.X_bank, runs=runs, candidates=100, references=100)
    learner = Learner(sym, "global", bank, seed=seed)
    first = bank.first_positive_index(learner.generator, data.y_bank)
    learner.tell(learner.show(bank.offer(first)), data.y_bank[first])
    out = {
        k: torch.empty(queries + 1, runs, dtype=torch.float64) for k in ("estimate", "test", "gain")
    }
    for q in range(queries + 1):
        out["estimate"][q] = learner.estimated_rate()
        out["test"][q] = classification_rate(model, data.X_test, data.y_test)
        p = learner.ask()
        out["gain"][q] = p.score
        if q == queries:
            learner.skip(p)
            break
        learner.tell(p, data.y_bank[p.index])
    return out


def stopped(t: dict[str, torch.Tensor], threshold: float) -> torch.Tensor:
    """Per run, the answers given when the rule stops (the row of the stop), ``runs``."""
    below = t["gain"] < threshold  # (queries + 1) x runs
    last = t["gain"].shape[0] - 1
    first = torch.where(
        below.any(0), below.float().argmax(0), torch.full_like(below[0], last, dtype=torch.long)
    )
    return first


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--symbols", default="upright,on,close")
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--queries", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("-o", "--output", default=None, help="folder for table.csv and config.json")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    print(
        f"stopping: {args.runs} runs x up to {args.queries} answers, global criterion, "
        f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}",
        flush=True,
    )
    rows = []
    t0 = time.perf_counter()
    for symbol in args.symbols.split(","):
        t = trajectories(symbol, args.runs, args.queries, args.seed)
        cols = torch.arange(args.runs)
        for g in THRESHOLDS:
            at = stopped(t, g)
            est, test = t["estimate"][at, cols], t["test"][at, cols]
            within = float(((est - test).abs() <= TOLERANCE).double().mean())
            hit_cap = float((t["gain"][at, cols] >= g).double().mean())
            rows.append(
                {
                    "symbol": symbol,
                    "G": g,
                    "mean_questions": round(float(at.double().mean()), 2),
                    "final_test_rate": round(float(test.mean()), 4),
                    "mean_estimate": round(float(est.mean()), 4),
                    "within_0.02": round(within, 3),
                    "reached_the_cap": round(hit_cap, 3),
                }
            )
            print(
                f"{symbol:8s} G={g:<6g} questions {rows[-1]['mean_questions']:5.1f}  "
                f"test rate {rows[-1]['final_test_rate']:.3f}  estimate "
                f"{rows[-1]['mean_estimate']:.3f}  |est - test| <= {TOLERANCE}: "
                f"{100 * within:5.1f}% of runs (target >= 90%)  at the cap {100 * hit_cap:.0f}%",
                flush=True,
            )
    seconds = time.perf_counter() - t0
    print(f"{seconds:.0f} s", flush=True)
    if args.output:
        out = Path(args.output)
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "table.csv", "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        (out / "config.json").write_text(
            json.dumps({**vars(args), "seconds": round(seconds, 1)}, indent=2) + "\n"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
