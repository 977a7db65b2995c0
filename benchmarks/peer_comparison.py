"""torchsym against scikit-activeml + scikit-learn on the same pools, side by side.

    pip install scikit-activeml          # the peers (extra "bench"); not needed otherwise
    python benchmarks/peer_comparison.py [--symbols upright,on,close] [--runs 10]
        [--queries 20] [--bank 2000] [--test 2000] [--candidates 100] [--references 100]
        [--peer-kernel same|learned] [-o peer.csv]

Four learners per symbol, each a single learner run ``--runs`` times (no batching, so the time
per query compares like with like):

- ``ts-local``: torchsym, the symbol's calibrated GP classifier, :class:`LocalEntropy`;
- ``ts-global``: the same with :class:`GlobalEntropyReduction` (closed form);
- ``ts-global-adam``: ``ts-global`` with the classifier fitted by Adam steps
  (``fit_method="adam"``, the fit before issue 14) instead of Newton steps, the same curve to
  within noise;
- ``ts-global-x``: ``ts-global`` with all runs in one batched classifier (``batch_shape =
  (runs,)``), the way experiment 1 runs; its time is per learner and query (total time over
  runs x queries), its choices are those of ``ts-global`` up to round-off;
- ``skal-us``: scikit-activeml ``UncertaintySampling(method="entropy")`` with scikit-learn's
  ``GaussianProcessClassifier`` (Laplace, logistic link);
- ``skal-eer``: scikit-activeml ``MonteCarloEER(method="log_loss")`` (expected error
  reduction by refitting per candidate and label, the peer of the global criterion), with the
  reference situations as its evaluation set.

Every run of every learner starts from the same positive situation and sees the same
candidate draws while their choices agree (per run and query the candidates come from one
generator seeded by ``(run, query)``, among the situations that learner has not asked about).
``--peer-kernel same`` gives scikit-learn the kernel torchsym uses, fixed (``s2 * RBF`` with
the calibrated ARD lengthscales); ``learned`` lets it fit ``ConstantKernel * RBF`` by its
default marginal-likelihood optimiser.

Each torchsym learner refits one classifier per query, warm-started from the previous fit, as
:class:`~torchsym.active.Learner` does. Prints the machine's cores, torch threads and load, the
mean test classification rate after selected queries and the mean time per query (selection
and refit) for each learner, and the ratio of each to ``ts-global`` and to ``skal-us``.
"""

from __future__ import annotations

import argparse
import csv
import os
import time
import warnings

import numpy as np
import torch

from torchsym.acquisition import GlobalEntropyReduction, LocalEntropy
from torchsym.symbols import SYMBOLS, symbol_classifier
from torchsym.symbols.data import symbol_data

LEARNERS = ("ts-local", "ts-global", "ts-global-adam", "ts-global-x", "skal-us", "skal-eer")


def _peer_classifier(symbol: str, kernel: str, seed: int):
    from skactiveml.classifier import SklearnClassifier
    from sklearn.gaussian_process import GaussianProcessClassifier
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel

    class WeightedGPC(GaussianProcessClassifier):
        """scikit-learn's GPC taking the ``sample_weight`` MonteCarloEER passes (all equal)."""

        def fit(self, X, y, sample_weight=None):
            if sample_weight is not None and np.ptp(np.asarray(sample_weight)) > 0:
                raise ValueError("GaussianProcessClassifier cannot weight samples")
            return super().fit(X, y)

    GaussianProcessClassifier = WeightedGPC

    if kernel == "same":
        hp = SYMBOLS[symbol].hyperparameters
        k = ConstantKernel(hp.outputscale, "fixed") * RBF(np.array(hp.lengthscale), "fixed")
        gpc = GaussianProcessClassifier(k, optimizer=None, random_state=seed)
    else:
        gpc = GaussianProcessClassifier(ConstantKernel() * RBF(), random_state=seed)
    return SklearnClassifier(gpc, classes=[0, 1], random_state=seed)


def _candidates(available: np.ndarray, k: int, run: int, query: int) -> np.ndarray:
    rng = np.random.default_rng([run, query])
    idx = np.flatnonzero(available)
    return rng.choice(idx, size=min(k, len(idx)), replace=False)


def run_learner(name: str, data, a, run: int, first: int, ref_idx: np.ndarray) -> tuple:
    """One run: test rates after each query (``queries + 1``) and seconds per query."""
    Xb, yb = data.X_bank, data.y_bank
    Xn, yn = Xb.numpy(), yb.numpy().astype(int)
    Xt, yt = data.X_test, data.y_test
    Xtn, ytn = Xt.numpy(), yt.numpy().astype(int)
    chosen = [first]
    available = np.ones(len(yb), dtype=bool)
    available[first] = False
    rates, seconds = [], []
    if name.startswith("ts-"):
        method = "adam" if name.endswith("-adam") else "auto"
        clf = symbol_classifier(data.symbol, fit_method=method).fit(Xb[chosen], yb[chosen])
        rates.append(float(((clf.predict(Xt)) == yt.bool()).double().mean()))
        for q in range(a.queries):
            cand = _candidates(available, a.candidates, run, q)
            t = time.perf_counter()
            if name == "ts-local":
                score = LocalEntropy(clf)(Xb[cand])
            else:
                score = GlobalEntropyReduction(clf, Xb[ref_idx])(Xb[cand])
            pick = int(cand[int(score.argmax())])
            chosen.append(pick)
            clf.fit(Xb[chosen], yb[chosen])  # warm-started, as the Learner refits
            seconds.append(time.perf_counter() - t)
            available[pick] = False
            rates.append(float((clf.predict(Xt) == yt.bool()).double().mean()))
        return rates, seconds
    from skactiveml.pool import MonteCarloEER, UncertaintySampling

    clf = _peer_classifier(data.symbol, a.peer_kernel, run)
    if name == "skal-us":
        qs = UncertaintySampling(method="entropy", random_state=run)
    else:
        qs = MonteCarloEER(method="log_loss", random_state=run)
    y = np.full(len(yn), np.nan)
    y[first] = yn[first]
    # a one-class training set: scikit-learn's GPC refuses it, so the first query of the peers
    # is a random candidate (torchsym's GP is fine with one label; it is scored as usual)
    rates.append(float("nan"))
    for q in range(a.queries):
        cand = _candidates(available, a.candidates, run, q)
        t = time.perf_counter()
        labelled = ~np.isnan(y)
        if len(np.unique(y[labelled])) < 2:
            pick = int(cand[0])
        else:
            kw = {"X_eval": Xn[ref_idx]} if name == "skal-eer" else {}
            pick = int(qs.query(Xn, y, clf, candidates=cand, **kw)[0])
        y[pick] = yn[pick]
        labelled = ~np.isnan(y)
        fitted = len(np.unique(y[labelled])) == 2
        if fitted:
            clf.fit(Xn[labelled], y[labelled])
        seconds.append(time.perf_counter() - t)
        available[pick] = False
        rates.append(float((clf.predict(Xtn) == ytn).mean()) if fitted else float("nan"))
    return rates, seconds


def run_batched(data, a, firsts: np.ndarray, refs: list[np.ndarray]) -> tuple:
    """All runs of ``ts-global`` at once: rates ``runs x (queries + 1)``, s per learner-query."""
    Xb, yb, Xt, yt = data.X_bank, data.y_bank, data.X_test, data.y_test
    R = len(firsts)
    chosen = [torch.as_tensor(firsts)]
    available = np.ones((R, len(yb)), dtype=bool)
    available[np.arange(R), firsts] = False
    ref = Xb[torch.as_tensor(np.stack(refs))]  # R x K x d
    clf = symbol_classifier(data.symbol).fit(Xb[chosen[0]][:, None], yb[chosen[0]][:, None])
    rates = [(clf.predict(Xt) == yt.bool()).double().mean(-1)]
    t = time.perf_counter()
    for q in range(a.queries):
        cand = torch.as_tensor(
            np.stack([_candidates(available[r], a.candidates, r, q) for r in range(R)])
        )
        score = GlobalEntropyReduction(clf, ref)(Xb[cand])  # R x C
        pick = cand[torch.arange(R), score.argmax(-1)]
        chosen.append(pick)
        available[np.arange(R), pick.numpy()] = False
        idx = torch.stack(chosen, -1)
        clf.fit(Xb[idx], yb[idx])
        rates.append((clf.predict(Xt) == yt.bool()).double().mean(-1))
    seconds = (time.perf_counter() - t) / (R * a.queries)
    return torch.stack(rates, -1).numpy(), seconds


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--symbols", default="upright,on,close")
    p.add_argument("--runs", type=int, default=10)
    p.add_argument("--queries", type=int, default=20)
    p.add_argument("--bank", type=int, default=2000)
    p.add_argument("--test", type=int, default=2000)
    p.add_argument("--candidates", type=int, default=100)
    p.add_argument("--references", type=int, default=100)
    p.add_argument("--peer-kernel", choices=["same", "learned"], default="same")
    p.add_argument("--learners", default=",".join(LEARNERS))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-o", "--output", default=None, help="CSV of the per-query means")
    a = p.parse_args()
    try:
        import skactiveml  # noqa: F401
    except ImportError:
        raise SystemExit(
            "peer_comparison: needs scikit-activeml (pip install scikit-activeml)"
        ) from None
    warnings.filterwarnings("ignore")  # scikit-learn's convergence chatter
    learners = [s for s in a.learners.split(",") if s]
    rows = []
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"cores = {os.cpu_count()}, threads = {torch.get_num_threads()}, "
        f"load = {load:.2f}, peer kernel: {a.peer_kernel}"
    )
    for sym in a.symbols.split(","):
        data = symbol_data(sym, a.bank, a.test, a.seed)
        g = np.random.default_rng(a.seed)
        pos = np.flatnonzero(data.y_bank.numpy() == 1)
        firsts = g.choice(pos, size=a.runs)
        refs = [g.choice(a.bank, size=a.references, replace=False) for _ in range(a.runs)]
        res = {}
        for name in learners:
            if name == "ts-global-x":
                res[name] = run_batched(data, a, firsts, refs)
                continue
            R, S = [], []
            for r in range(a.runs):
                rates, secs = run_learner(name, data, a, r, int(firsts[r]), refs[r])
                R.append(rates)
                S += secs
            res[name] = (np.array(R), float(np.mean(S)))
        print(f"\n{sym}: mean test rate over {a.runs} runs ({a.test} test situations)")
        print("query " + "".join(f"{n:>13s}" for n in learners))
        for q in sorted({1, 2, 3, 5, 10, 15, a.queries} & set(range(1, a.queries + 1))):
            print(f"{q:5d} " + "".join(f"{np.nanmean(res[n][0][:, q]):13.3f}" for n in learners))
        base = res.get("ts-global", res[learners[0]])[1]
        print("s/query " + "".join(f"{res[n][1]:13.4f}" for n in learners)[2:])
        print("ratio  " + "".join(f"{res[n][1] / base:13.2f}" for n in learners)[1:])
        if "skal-us" in res:
            us = res["skal-us"][1]
            print("/skal-us" + "".join(f"{res[n][1] / us:13.2f}" for n in learners)[2:])
        for n in learners:
            for q in range(a.queries + 1):
                col = res[n][0][:, q]
                rows.append((sym, n, q, np.nanmean(col), np.nanstd(col), res[n][1]))
    if a.output:
        with open(a.output, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(["symbol", "learner", "query", "mean", "std", "seconds_per_query"])
            w.writerows(rows)


if __name__ == "__main__":
    main()
