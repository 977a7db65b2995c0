"""Time of the global criterion's three methods on the same pool, side by side.

    python benchmarks/global_criterion.py [--N 2000] [--K 1000] [--n 20] [--refit-N 2000]

One classifier fitted on ``n`` labelled ``on`` situations; ``N`` candidates and ``K``
references from the sampler. Prints the time of ``closed_form``, ``adf`` and ``refit`` (refit
on ``--refit-N`` candidates, scaled to ``N`` if fewer), the ratios, and how well ADF and refit
rank the candidates against the closed form (Spearman, and whether the best candidates agree);
then the time of the joint posterior at the ``N`` candidates (built without a factorisation)
and of one sample from it (a Cholesky factor with escalating jitter), in float64 and float32.
Timings live here, not in the tests.
"""

from __future__ import annotations

import argparse
import time

import torch

from scenegen.oracles import holds
from scenegen.samplers import sample_scenes
from torchsym.acquisition import GlobalEntropyReduction
from torchsym.models import GPSymbolClassifier
from torchsym.symbols.features import feature_map, situations


def _spearman(a: torch.Tensor, b: torch.Tensor) -> float:
    ra = a.argsort().argsort().double()
    rb = b.argsort().argsort().double()
    ra, rb = ra - ra.mean(), rb - rb.mean()
    return float((ra * rb).sum() / (ra.norm() * rb.norm()))


def _time(fn, repeat: int = 3) -> tuple[float, torch.Tensor]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--N", type=int, default=2000)
    p.add_argument("--K", type=int, default=1000)
    p.add_argument("--n", type=int, default=20)
    p.add_argument("--refit-N", type=int, default=2000)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    fmap = feature_map("binary")
    pool = situations(sample_scenes("on", a.n + a.N + a.K, seed=a.seed))
    X = fmap(pool)
    y = torch.tensor([holds("on", s.scene, *s.args) for s in pool[: a.n]], dtype=X.dtype)
    clf = GPSymbolClassifier().fit(X[: a.n], y)
    cand, ref = X[a.n : a.n + a.N], X[a.n + a.N :]
    print(
        f"on: n = {a.n} labels ({int(y.sum())} positive), N = {a.N} candidates, K = {a.K} "
        f"references, d = {X.shape[-1]}, threads = {torch.get_num_threads()}"
    )
    t_cf, s_cf = _time(lambda: GlobalEntropyReduction(clf, ref, "closed_form")(cand))
    t_adf, s_adf = _time(lambda: GlobalEntropyReduction(clf, ref, "adf")(cand))
    m = min(a.refit_N, a.N)
    t_rf, s_rf = _time(lambda: GlobalEntropyReduction(clf, ref, "refit")(cand[:m]), repeat=1)
    t_rf_full = t_rf * a.N / m
    print(f"closed form: {t_cf:8.3f} s")
    print(f"adf:         {t_adf:8.3f} s   ({t_adf / t_cf:.1f}x closed form)")
    scaled = "" if m == a.N else f" (measured on {m}, scaled to {a.N})"
    print(f"refit:       {t_rf_full:8.3f} s{scaled}   ({t_rf_full / t_cf:.0f}x closed form)")
    top = int(s_cf[:m].argmax())
    rank_in_refit = int((s_rf > s_rf[top]).sum())
    print(
        f"Spearman(closed form, adf) = {_spearman(s_cf, s_adf):.4f}; "
        f"Spearman(closed form, refit) on {m} = {_spearman(s_cf[:m], s_rf):.4f}; "
        f"closed form's best is refit's #{rank_in_refit + 1} of {m}"
    )
    for dtype in (torch.float64, torch.float32):
        c = GPSymbolClassifier().fit(X[: a.n].to(dtype), y.to(dtype))
        Xc = cand.to(dtype)
        t_post, _ = _time(lambda c=c, Xc=Xc: c.posterior(Xc))
        t_draw, _ = _time(lambda c=c, Xc=Xc: c.posterior(Xc).sample(), repeat=1)
        print(
            f"posterior at N = {a.N} ({str(dtype).removeprefix('torch.')}): {t_post:.3f} s "
            f"to build, {t_draw:.3f} s to build and draw one sample"
        )


if __name__ == "__main__":
    main()
