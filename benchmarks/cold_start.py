"""The cold start (issue 15, item 5): a first positive example, or no label at all.

For each symbol, strategy and start, ``--runs`` runs as one batched learner (experiment 1's
setting: bank and test set of 5000 with seed 0, 100 candidates and 100 references per run,
drawn from the bank, run ``r`` seeded ``r``, the registry's classifier):

* ``positive`` (the paper's): the first situation of the run's seeded order of the bank where
  the symbol holds is told for free, then ``--queries`` questions are asked;
* ``none``: the learner asks its first question with no label
  (``Learner(..., start="none")``, scored on the classifier's prior: every local score ties
  at ``log 2``, so it asks the first drawn candidate; the global score is the mutual
  information under the kernel alone), then ``--queries - 1`` more.

Rates are the test rate after each question, so query ``q`` of ``positive`` has ``q + 1``
labels and of ``none`` ``q``. ``positive`` hides a cost: the teacher says no to every
situation shown before the first positive; the script records how many (mean, per symbol).

Writes ``-o DIR/curves.csv`` (``symbol,strategy,start,query,labels,mean,std,runs``),
``DIR/first-positive.json`` and prints the table of rates at queries 1, 2, 5, 10, 20.

Run (niced)::

    nice -n 10 python benchmarks/cold_start.py --runs 200 -o docs/results/cold-start
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from torchsym.active import Learner, SituationBank, classification_rate
from torchsym.symbols import Symbol, symbol_data
from torchsym.symbols.registry import symbol_classifier

STARTS = ("positive", "none")
TABLE_QUERIES = (1, 2, 5, 10, 20)


def cold_runs(data, strategy: str, start: str, runs: int, queries: int, seed: int = 0):
    """``(queries + 1) x runs`` rates (row 0: before the first question) and the no's asked.

    Row 0 is the rate after the free positive (``positive``) or of the prior (``none``,
    which says no everywhere).
    """
    model = symbol_classifier(data.symbol)
    symbol = Symbol(data.symbol, data.fmap.arity, data.fmap, model)
    bank = SituationBank(data.X_bank, runs=runs, candidates=100, references=100)
    learner = Learner(symbol, strategy, bank, seed=seed, start=start)  # type: ignore[arg-type]
    nos = torch.zeros(runs)
    if start == "positive":
        states = [g.get_state() for g in learner.generator]  # type: ignore[union-attr]
        first = bank.first_positive_index(learner.generator, data.y_bank)
        for r, st in enumerate(states):  # how many no's the teacher gave before the yes
            order = torch.randperm(len(bank), generator=torch.Generator().set_state(st))
            shown = bank.available[r, order]
            pos = (order == first[r]).nonzero()[0, 0]
            nos[r] = float(shown[:pos].sum())
        learner.tell(learner.show(bank.offer(first)), data.y_bank[first])
    rates = torch.empty(queries + 1, runs, dtype=data.X_bank.dtype)
    rates[0] = classification_rate(learner.latent, data.X_test, data.y_test)
    for q in range(1, queries + 1):
        p = learner.ask()
        learner.tell(p, data.y_bank[p.index])
        rates[q] = classification_rate(learner.latent, data.X_test, data.y_test)
    return rates, nos


def main() -> None:
    """Run the cells and print the cold-start table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=200)
    p.add_argument("--queries", type=int, default=20)
    p.add_argument("--symbols", default="upright,on,close")
    p.add_argument("--strategies", default="random,local,global")
    p.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    p.add_argument("--cache", type=Path, default=None, help="a folder of global_vs_local.py's data")
    p.add_argument("-o", "--out", type=Path, required=True)
    a = p.parse_args()
    if a.threads:
        torch.set_num_threads(a.threads)
    a.out.mkdir(parents=True, exist_ok=True)
    path = a.out / "curves.csv"
    path.write_text("symbol,strategy,start,query,labels,mean,std,runs\n", encoding="utf-8")
    nos_all: dict[str, float] = {}
    table = []
    for sym in a.symbols.split(","):
        cached = None if a.cache is None else a.cache / f"{sym}.pt"
        if cached is not None and cached.exists():  # the same data, sampled once
            data = torch.load(cached, weights_only=False)["data"]
        else:
            data = symbol_data(sym, 5000, 5000, 0)
        for strat in a.strategies.split(","):
            for start in STARTS:
                t0 = time.perf_counter()
                rates, nos = cold_runs(data, strat, start, a.runs, a.queries)
                if start == "positive":
                    nos_all[sym] = round(float(nos.mean()), 2)
                mean, std = rates.mean(-1), rates.std(-1)
                with open(path, "a", encoding="utf-8") as f:
                    for q in range(rates.shape[0]):
                        labels = q + 1 if start == "positive" else q
                        f.write(
                            f"{sym},{strat},{start},{q},{labels},{float(mean[q]):.5f},"
                            f"{float(std[q]):.5f},{a.runs}\n"
                        )
                cells = [f"{float(mean[q]):.3f}" for q in TABLE_QUERIES if q <= a.queries]
                table.append(f"| {sym} | {strat} | {start} | " + " | ".join(cells) + " |")
                print(table[-1], f"({time.perf_counter() - t0:.0f} s)", flush=True)
    (a.out / "first-positive.json").write_text(
        json.dumps({"mean_no_before_first_positive": nos_all, "runs": a.runs}, indent=2) + "\n",
        encoding="utf-8",
    )
    head = " | ".join(f"q{q}" for q in TABLE_QUERIES if q <= a.queries)
    print(f"\n| symbol | strategy | start | {head} |")
    print("|" + " --- |" * (3 + sum(q <= a.queries for q in TABLE_QUERIES)))
    print("\n".join(table))
    print("\nno's before the first positive (mean):", nos_all)


if __name__ == "__main__":
    main()
