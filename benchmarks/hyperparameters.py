"""Which kernel hyperparameters a symbol should be learned with: the evidence, side by side.

    python benchmarks/hyperparameters.py [--symbols upright,on,close,inside] [--runs 20]
        [--labels 20] [--bank 1500] [--test 1500]

For each symbol, ``--runs`` random training sets (one positive situation, then ``--labels``
random ones from a bank sampled with seed 0) are fitted by three classifiers, and each is
scored on a test set (seed 1000003):

- ``default``: one isotropic lengthscale ``sqrt(d)``, output scale 16, fixed;
- ``learned``: ARD lengthscales and output scale learned from the same few labels, under the
  Gamma priors of :class:`~torchsym.models.gp_classifier.GPSymbolClassifier`;
- ``calibrated``: the fixed ARD values of the symbol's spec in :data:`torchsym.symbols.SYMBOLS`
  (learned once on 400 oracle-labelled situations of seed 777, none of which is used here).

Prints mean +- std of the classification rate and the mean fit time of each.
"""

from __future__ import annotations

import argparse
import time

import torch

from torchsym.models import GPSymbolClassifier
from torchsym.symbols import symbol_classifier, symbol_data

MAKERS = {
    "default": lambda sym: GPSymbolClassifier(),
    "learned": lambda sym: GPSymbolClassifier(learn_hyperparameters=True),
    "calibrated": symbol_classifier,
}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--symbols", default="upright,on,close,inside")
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--labels", type=int, default=20)
    p.add_argument("--bank", type=int, default=1500)
    p.add_argument("--test", type=int, default=1500)
    a = p.parse_args()
    print(
        f"{a.runs} runs of 1 positive + {a.labels} random labels; threads {torch.get_num_threads()}"
    )
    print(f"{'symbol':8s}" + "".join(f"{m:>24s}" for m in MAKERS))
    for sym in a.symbols.split(","):
        data = symbol_data(sym, a.bank, a.test, seed=0)
        g = torch.Generator().manual_seed(1)
        pos = (data.y_bank == 1).nonzero().squeeze(-1)
        sets = []
        for _ in range(a.runs):
            first = pos[torch.randint(len(pos), (1,), generator=g)]
            rest = torch.randperm(len(data.y_bank), generator=g)[: a.labels]
            sets.append(torch.cat([first, rest]))
        cells = []
        for make in MAKERS.values():
            rates, secs = [], 0.0
            for idx in sets:
                t = time.perf_counter()
                clf = make(sym).fit(data.X_bank[idx], data.y_bank[idx])
                secs += time.perf_counter() - t
                rates.append((clf.predict(data.X_test) == data.y_test.bool()).double().mean())
            r = torch.stack(rates)
            cells.append(f"{r.mean():.3f} ± {r.std():.3f} ({secs / a.runs:.2f} s)")
        print(f"{sym:8s}" + "".join(f"{c:>24s}" for c in cells), flush=True)


if __name__ == "__main__":
    main()
