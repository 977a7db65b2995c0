"""One learner's refit, Newton against Adam, and the cost per query against the number of labels.

    python benchmarks/refit.py [--symbol on] [--threads 1] [--repeats 5]
        [--labels 10,50,200,1000,5000] [--candidates 2000] [--references 1000]

**Refit** at n = 20 labels of the symbol's sampler (one learner, the calibrated kernel): the
fit from scratch and the warm refit after one more label (what :class:`~torchsym.active.Learner`
does per query), by Newton steps (the default, :mod:`torchsym.models.newton`) and by Adam
(``fit_method="adam"``: 150 steps from scratch, 80 warm), the best of ``--repeats``, and the
ratio, measured side by side.

**Scaling**: for each n of ``--labels``, the seconds of one query: the fit from scratch plus
the closed-form global criterion over ``--candidates`` candidates and ``--references``
references. Beyond :data:`~torchsym.models.gp_classifier.MAX_INDUCING` labels the inducing
points are a greedy-variance subset; at the largest n up to 2000 the exact fit (every label an
inducing point) is timed beside it, with the largest difference of the two fits' predictive
probabilities and test rates on 2000 test situations.

It prints the machine's cores and load and the torch threads beside the figures.
"""

from __future__ import annotations

import argparse
import os
import time

import torch
from timing import best_of  # benchmarks/timing.py, beside this script

from torchsym.acquisition import GlobalEntropyReduction
from torchsym.models.gp_classifier import MAX_INDUCING
from torchsym.symbols import symbol_classifier
from torchsym.symbols.data import labelled


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--symbol", default="on")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--labels", default="10,50,200,1000,5000")
    p.add_argument("--candidates", type=int, default=2000)
    p.add_argument("--references", type=int, default=1000)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    labels = [int(n) for n in a.labels.split(",")]
    pool = max(labels) + a.candidates + a.references
    X, y = labelled(a.symbol, pool, 0)
    Xt, yt = labelled(a.symbol, 2000, 1)
    print(
        f"cores = {os.cpu_count()}, load = {os.getloadavg()[0]:.2f}, "
        f"threads = {torch.get_num_threads()}, symbol {a.symbol}"
    )

    print("\nrefit at n = 20 labels (one learner), seconds (best of repeats)")
    n = 20
    rows = {}
    for method in ("newton", "adam"):
        cold = best_of(
            lambda m=method: symbol_classifier(a.symbol, fit_method=m).fit(X[:n], y[:n]),
            a.repeats,
        )
        clf = symbol_classifier(a.symbol, fit_method=method)

        def warm(c=clf) -> None:
            c.fit(X[: n - 1], y[: n - 1])
            t = time.perf_counter()
            c.fit(X[:n], y[:n])
            warm.last = time.perf_counter() - t  # type: ignore[attr-defined]

        times = []
        for _ in range(a.repeats + 1):
            warm()
            times.append(warm.last)  # type: ignore[attr-defined]
        rows[method] = (cold, min(times[1:]))
        print(
            f"  {method:<7} from scratch {cold * 1e3:8.2f} ms   "
            f"warm refit {rows[method][1] * 1e3:8.2f} ms"
        )
    print(
        f"  adam / newton: {rows['adam'][0] / rows['newton'][0]:.1f}x from scratch, "
        f"{rows['adam'][1] / rows['newton'][1]:.1f}x warm"
    )

    print(
        f"\nseconds per query: fit from scratch + global criterion, N = {a.candidates} "
        f"candidates, K = {a.references} references (inducing points: all labels up to "
        f"{MAX_INDUCING}, then {MAX_INDUCING} by greedy variance)"
    )
    cand = X[-a.candidates - a.references : -a.references]
    ref = X[-a.references :]
    print(f"  {'n':>6} {'fit (s)':>9} {'criterion (s)':>14} {'query (s)':>10} {'test rate':>10}")
    for n in labels:
        holder: dict[str, object] = {}

        def fit(n=n, holder=holder) -> None:
            holder["clf"] = symbol_classifier(a.symbol).fit(X[:n], y[:n])

        t_fit = best_of(fit, max(1, a.repeats // 2))
        clf = holder["clf"]
        t_crit = best_of(lambda c=clf: GlobalEntropyReduction(c, ref)(cand), max(1, a.repeats // 2))
        rate = float((clf.predict(Xt) == yt.bool()).double().mean())
        print(f"  {n:6d} {t_fit:9.3f} {t_crit:14.3f} {t_fit + t_crit:10.3f} {rate:10.3f}")
    big = max((n for n in labels if MAX_INDUCING < n <= 2000), default=None)
    if big is not None:
        sub = symbol_classifier(a.symbol).fit(X[:big], y[:big])
        t_sub = best_of(lambda: symbol_classifier(a.symbol).fit(X[:big], y[:big]), 1)
        exact = symbol_classifier(a.symbol, max_inducing=big).fit(X[:big], y[:big])
        t_exact = best_of(
            lambda: symbol_classifier(a.symbol, max_inducing=big).fit(X[:big], y[:big]), 1
        )
        dp = float((sub.predict_proba(Xt) - exact.predict_proba(Xt)).abs().max())
        r_sub = float((sub.predict(Xt) == yt.bool()).double().mean())
        r_exact = float((exact.predict(Xt) == yt.bool()).double().mean())
        print(
            f"\n  n = {big}: exact fit {t_exact:.3f} s, {MAX_INDUCING} inducing points "
            f"{t_sub:.3f} s ({t_exact / t_sub:.1f}x); test rate {r_exact:.4f} exact, "
            f"{r_sub:.4f} subset; largest |p_exact - p_subset| = {dp:.4f}"
        )


if __name__ == "__main__":
    main()
