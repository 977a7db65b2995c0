"""Why the global criterion falls behind the local one (issue 15, item 1): the study.

Every cell is :func:`~torchsym.experiments.simulated.batched_runs` (experiment 1: ``--runs``
runs as one batched learner, run ``r`` seeded ``r``, bank and test set of 5000 with seed 0,
20 queries after the first positive) with one thing changed. A variant is written
``strategy[/key=value...]``:

* ``draw``: where the global criterion's ``K`` references come from. ``bank``: a seeded
  permutation of the bank, the references staying in it (so a reference can be a
  candidate; :class:`~torchsym.active.SituationBank`'s default); ``held_out``: the same
  draw, taken out of the bank (never a candidate; the study's default); ``pool``: a separate
  sample of the test distribution (2000 situations, sampler seed ``REFERENCE_SEED_OFFSET``),
  the bank left whole.
* ``K``: the number of references (default 100).
* ``C``: the candidate pool per query (default 100).
* ``hyp``: ``fixed`` (the registry's calibrated kernel, default) or ``learned`` (the same
  values as the start of a fit that learns them at every answer, under their Gamma priors,
  with Adam).
* ``s2``: the kernel's output scale (the prior variance of the latent ``f``; default
  ``registry``, about 15), the registry's lengthscales kept.
* ``ls``: a factor on all the registry's lengthscales (default 1).
* ``hp``: ``hp=NAME`` reads other fixed hyperparameters (e.g. a recalibration) from
  ``DIR/hyperparameters-NAME.json``, ``{symbol: {"lengthscale": [...], "outputscale": s2}}``,
  instead of the registry's.
* ``metric``: ``rate`` (default: the test classification rate) or ``logloss`` (the mean
  test log-loss ``-log P(y | x, D)`` in nats, what the global criterion's integrated entropy
  estimates).

e.g. ``global/draw=bank/K=300``, ``local/C=300``, ``global/hyp=learned``. The bank draw of a
cell is injected by giving ``batched_runs`` a :class:`~torchsym.active.SituationBank` with
those settings (``unittest.mock.patch``); nothing else changes, so the same seed gives the
same first example and, for the strategies that share a bank, the same first candidates.

A study-only strategy, ``error``, asks where the expected *classification error* over the
references falls most: the same exact 2 x 2 table of ``(y_c, y_r)`` as the global criterion
(bivariate normal), with the 0-1 loss of the prediction at ``r`` in place of its entropy,
``mean_r [min(p_r, 1 - p_r) - sum_i min(P(y_c = i, y_r = 1), P(y_c = i, y_r = 0))]``. It and
``metric=logloss`` run through a copy of ``batched_runs``' loop (:func:`loop_runs`;
``batched_runs`` takes the registered strategies and records rates only).

Each finished cell appends its rows (``variant,symbol,query,mean,std,runs,seconds``) to
``-o DIR/curves.csv`` (a rerun skips the cells already there); ``--plot`` draws
``DIR/k-study.png`` (the references: draw x K) and ``DIR/sensitivity.png`` (candidates,
kernel, criterion) from it.

Run (niced; each command took 10-25 minutes on the shared two-core machine)::

    nice -n 10 python benchmarks/global_vs_local.py --runs 200 --variants GRID -o DIR
    nice -n 10 python benchmarks/global_vs_local.py --runs 100 --variants SENSITIVITY -o DIR
    python benchmarks/global_vs_local.py --plot -o DIR

with ``GRID`` the comma-separated :data:`GRID` and ``SENSITIVITY`` :data:`SENSITIVITY`
(``--variants grid`` and ``--variants sensitivity`` name them).
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
import math
import time
from pathlib import Path
from unittest import mock

import torch

import torchsym.experiments.simulated as simulated
from torchsym.acquisition import AcquisitionFunction
from torchsym.acquisition.bvn import bvn_delta
from torchsym.active import Learner, SituationBank, classification_rate
from torchsym.experiments.simulated import batched_runs
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.seeds import REFERENCE_SEED_OFFSET
from torchsym.symbols.data import SymbolData, labelled, symbol_data
from torchsym.symbols.registry import symbol_classifier, symbol_spec
from torchsym.symbols.symbol import Symbol

GRID = (
    "random",
    "local",
    *(f"global/draw={d}/K={k}" for k in (100, 300, 1000) for d in ("bank", "held_out", "pool")),
)
"""The K-study: the references' draw and number."""

SENSITIVITY = (
    "local/metric=logloss",
    "global/metric=logloss",
    "error",
    "local/C=30",
    "global/C=30",
    "local/C=300",
    "global/C=300",
    "local/s2=150",
    "global/s2=150",
    "local/ls=0.5",
    "global/ls=0.5",
    "local/hyp=learned",
    "global/hyp=learned",
)
"""The rest: candidate pool, kernel, learned hyperparameters, the 0-1 criterion, log-loss."""

DEFAULTS = {
    "draw": "held_out",
    "K": "100",
    "C": "100",
    "hyp": "fixed",
    "s2": "registry",
    "ls": "1",
    "hp": "registry",
    "metric": "rate",
}
COLUMNS = ("variant", "symbol", "query", "mean", "std", "runs", "seconds")


def parse_variant(text: str) -> dict[str, str]:
    """``"global/draw=bank/K=300"`` as ``{"strategy": "global", "draw": "bank", ...}``."""
    strategy, *rest = text.split("/")
    out = {"strategy": strategy, **DEFAULTS}
    for item in rest:
        key, _, value = item.partition("=")
        if key not in DEFAULTS:
            raise SystemExit(f"unknown key {key!r} in variant {text!r}; keys: {sorted(DEFAULTS)}")
        out[key] = value
    return out


def load_data(symbol: str, cache: Path | None) -> tuple[SymbolData, torch.Tensor]:
    """The symbol's bank and test set (seed 0, 5000 each) and 2000 separate references."""
    path = None if cache is None else cache / f"{symbol}.pt"
    if path is not None and path.exists():
        d = torch.load(path, weights_only=False)
        return d["data"], d["X_ref"]
    data = symbol_data(symbol, 5000, 5000, 0)
    X_ref, _ = labelled(symbol, 2000, REFERENCE_SEED_OFFSET)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        torch.save({"data": data, "X_ref": X_ref}, path)
    return data, X_ref


def make_classifier(symbol: str, v: dict[str, str], folder: Path) -> GPSymbolClassifier:
    """The variant's kernel: fixed, or the start of learning it."""
    learn = v["hyp"] == "learned"
    hp = symbol_spec(symbol).hyperparameters
    if v["hp"] != "registry":
        path = folder / f"hyperparameters-{v['hp']}.json"
        d = json.loads(path.read_text(encoding="utf-8"))[symbol]
        ls, s2 = d["lengthscale"], float(d["outputscale"])
    elif hp is None:
        return GPSymbolClassifier(learn_hyperparameters=learn)
    else:
        ls, s2 = list(hp.lengthscale), hp.outputscale
    return GPSymbolClassifier(
        lengthscale=torch.tensor(ls, dtype=torch.float64) * float(v["ls"]),
        outputscale=s2 if v["s2"] == "registry" else float(v["s2"]),
        learn_hyperparameters=learn,
    )


class ErrorReduction(AcquisitionFunction):
    """Expected reduction of the mean 0-1 error over the references (study only)."""

    def __init__(self, model: object, reference_X: torch.Tensor) -> None:
        super().__init__(model)
        self.reference_X = reference_X

    def forward(self, X: torch.Tensor) -> torch.Tensor:
        """``batch x N`` scores for ``batch x N x d`` candidates."""
        m = self.model
        mr, vr = m.marginals(self.reference_X)  # batch x K
        mc, vc = m.marginals(X)  # batch x N
        cov = m.cross_covariance(X, self.reference_X)  # batch x N x K
        sc, sr = (1 + vc).sqrt().unsqueeze(-1), (1 + vr).sqrt().unsqueeze(-2)
        hc, hr = mc.unsqueeze(-1) / sc, mr.unsqueeze(-2) / sr
        rho = (cov / (sc * sr)).clamp(-1, 1)
        pc, pr = torch.special.ndtr(hc), torch.special.ndtr(hr)
        p11 = pc * pr + bvn_delta(hc.expand_as(rho), hr.expand_as(rho), rho)
        p10, p01 = pc - p11, pr - p11
        p00 = 1 - pc - pr + p11
        before = torch.minimum(pr, 1 - pr)
        after = torch.minimum(p11, p10) + torch.minimum(p01, p00)
        return (before - after).clamp(min=0).mean(-1)


def log_loss(model: GPSymbolClassifier, X: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Mean test log-loss ``-log P(y | x, D)`` in nats, ``batch``."""
    p = model.predict_proba(X).clamp(1e-12, 1 - 1e-12)
    return -(y * p.log() + (1 - y) * (1 - p).log()).mean(-1)


def loop_runs(
    data: SymbolData,
    strategy: str,
    runs: int,
    queries: int,
    candidates: int,
    bank_factory: functools.partial,
    references: int,
    classifier: functools.partial | None,
    metric: str,
) -> torch.Tensor:
    """``batched_runs`` (its lines), for :class:`ErrorReduction` or the log-loss."""
    model = symbol_classifier(data.symbol) if classifier is None else classifier()
    symbol = Symbol(data.symbol, data.fmap.arity, data.fmap, model)
    bank = bank_factory(data.X_bank, runs=runs, candidates=candidates, references=references)
    refs: list[torch.Tensor] = []
    strat = strategy if strategy != "error" else lambda mod: ErrorReduction(mod, refs[0])
    learner = Learner(symbol, strat, bank, seed=0)  # type: ignore[arg-type]
    refs.append(learner.X_ref)
    score = classification_rate if metric == "rate" else log_loss
    first = bank.first_positive_index(learner.generator, data.y_bank)
    learner.tell(learner.show(bank.offer(first)), data.y_bank[first])
    rates = torch.empty(queries + 1, runs, dtype=data.X_bank.dtype)
    rates[0] = score(model, data.X_test, data.y_test)
    for q in range(1, queries + 1):
        p = learner.ask()
        learner.tell(p, data.y_bank[p.index])
        rates[q] = score(model, data.X_test, data.y_test)
    return rates


def run_cell(
    variant: str, data: SymbolData, X_ref: torch.Tensor, runs: int, queries: int, folder: Path
) -> torch.Tensor:
    """One cell: ``(queries + 1) x runs`` test rates."""
    v = parse_variant(variant)
    pool = X_ref if v["draw"] == "pool" else None
    draw = "bank" if v["draw"] == "bank" else "held_out"
    bank = functools.partial(SituationBank, reference_draw=draw, reference_pool=pool)
    classifier = None
    if any(v[k] != DEFAULTS[k] for k in ("hyp", "s2", "ls", "hp")):
        classifier = functools.partial(make_classifier, data.symbol, v, folder)
    if v["strategy"] == "error" or v["metric"] != "rate":
        return loop_runs(
            data, v["strategy"], runs, queries, int(v["C"]), bank, int(v["K"]), classifier,
            v["metric"],
        )  # fmt: skip
    with mock.patch.object(simulated, "SituationBank", bank):
        return batched_runs(
            data,
            v["strategy"],  # type: ignore[arg-type]
            runs,
            queries,
            candidates=int(v["C"]),
            references=int(v["K"]),
            seed=0,
            classifier=classifier,
        )


def done_cells(path: Path) -> set[tuple[str, str]]:
    """The (variant, symbol) cells already in ``curves.csv``."""
    if not path.exists():
        return set()
    with open(path, encoding="utf-8") as f:
        return {(r["variant"], r["symbol"]) for r in csv.DictReader(f)}


def read_curves(path: Path) -> dict[tuple[str, str], list[tuple[int, float, float, int]]]:
    """``(variant, symbol) -> [(query, mean, std, runs), ...]``."""
    out: dict[tuple[str, str], list[tuple[int, float, float, int]]] = {}
    with open(path, encoding="utf-8") as f:
        for r in csv.DictReader(f):
            out.setdefault((r["variant"], r["symbol"]), []).append(
                (int(r["query"]), float(r["mean"]), float(r["std"]), int(r["runs"]))
            )
    return out


SENSITIVITY_COLOURS = {
    "C=30": "tab:red",
    "C=300": "tab:purple",
    "s2=150": "tab:pink",
    "ls=0.5": "tab:olive",
    "hyp=learned": "tab:cyan",
    "error": "tab:orange",
    "global": "tab:blue",
}


def plot(out: Path, symbols: list[str]) -> None:
    """``k-study.png``, ``sensitivity.png`` and ``log-loss.png`` from ``out/curves.csv``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = read_curves(out / "curves.csv")
    base = ["random", "local", "global/draw=held_out/K=100"]
    figures = {
        "k-study.png": list(GRID),
        "sensitivity.png": base + [v for v in SENSITIVITY if "metric=" not in v],
        "log-loss.png": [v for v in SENSITIVITY if "metric=logloss" in v],
    }
    colours = {"100": "tab:green", "300": "tab:orange", "1000": "tab:red"}
    for name, chosen in figures.items():
        fig, axes = plt.subplots(1, len(symbols), figsize=(5.4 * len(symbols), 4.6), squeeze=False)
        for ax, sym in zip(axes[0], symbols, strict=True):
            for v in chosen:
                rows = [r for r in curves.get((v, sym), []) if r[0] >= 1]
                if not rows:
                    continue
                p = parse_variant(v)
                kw: dict[str, object] = {"lw": 1.3}
                if name == "k-study.png" and p["strategy"] == "global":
                    kw["color"] = colours.get(p["K"], "k")
                    kw["ls"] = {"bank": ":", "held_out": "-", "pool": "--"}[p["draw"]]
                elif p["strategy"] in ("random", "local") and "=" not in v:
                    kw.update(color="k" if v == "local" else "0.6", lw=2.0)
                else:  # the sensitivity cells: colour by what changed, local dashed
                    changed = [k for k in ("C", "s2", "ls", "hyp") if p[k] != DEFAULTS[k]]
                    key = f"{changed[0]}={p[changed[0]]}" if changed else p["strategy"]
                    kw["color"] = SENSITIVITY_COLOURS.get(key, "tab:blue")
                    kw["ls"] = "--" if p["strategy"] == "local" else "-"
                ax.plot([r[0] for r in rows], [r[1] for r in rows], label=v, **kw)  # type: ignore[arg-type]
            ax.set_title(sym)
            ax.set_xlabel("query")
            ax.set_xticks(range(0, 21, 5))
            if name != "log-loss.png":
                ax.set_ylim(0.9 if sym == "upright" else 0.85, 1.0)
            ax.grid(alpha=0.3)
        ylabel = "mean test log-loss (nats)" if name == "log-loss.png" else "mean test rate"
        axes[0][0].set_ylabel(ylabel)
        handles: dict[str, object] = {}
        for ax in axes[0]:
            for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
                handles.setdefault(lab, h)
        fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=6, fontsize=7)
        fig.tight_layout(rect=(0, 0.1, 1, 1))
        fig.savefig(out / name, dpi=100)
        plt.close(fig)


def table(out: Path, variants: list[str], symbols: list[str]) -> str:
    """A markdown table of the mean at queries 1, 2, 5, 10, 20 per symbol and variant."""
    curves = read_curves(out / "curves.csv")
    lines = ["| symbol | variant | runs | q1 | q2 | q5 | q10 | q20 |", "|" + " --- |" * 8]
    for sym in symbols:
        for v in variants:
            rows = {r[0]: r for r in curves.get((v, sym), [])}
            if not rows:
                continue
            cells = " | ".join(f"{rows[q][1]:.4f}" if q in rows else "" for q in (1, 2, 5, 10, 20))
            lines.append(f"| {sym} | `{v}` | {next(iter(rows.values()))[3]} | {cells} |")
    return "\n".join(lines)


def main() -> None:
    """Run the study's cells (or only plot them)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=200)
    p.add_argument("--queries", type=int, default=20)
    p.add_argument("--symbols", default="upright,on,close")
    p.add_argument("--variants", default="grid", help="comma-separated, or grid / sensitivity")
    p.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    p.add_argument("--cache", type=Path, default=None, help="folder caching the sampled data")
    p.add_argument("--plot", action="store_true", help="only draw the figures from curves.csv")
    p.add_argument("--table", action="store_true", help="only print the table of curves.csv")
    p.add_argument("-o", "--out", type=Path, required=True)
    a = p.parse_args()
    if a.threads:
        torch.set_num_threads(a.threads)
    symbols = a.symbols.split(",")
    named = {"grid": GRID, "sensitivity": SENSITIVITY}
    variants = [v for part in a.variants.split(",") for v in named.get(part, (part,))]
    for v in variants:
        parse_variant(v)
    a.out.mkdir(parents=True, exist_ok=True)
    if a.plot or a.table:
        if a.plot:
            plot(a.out, symbols)
        if a.table:
            print(table(a.out, variants, symbols))
        return
    path = a.out / "curves.csv"
    done = done_cells(path)
    if not path.exists():
        path.write_text(",".join(COLUMNS) + "\n", encoding="utf-8")
    for sym in symbols:
        todo = [v for v in variants if (v, sym) not in done]
        if not todo:
            continue
        data, X_ref = load_data(sym, a.cache)
        for v in todo:
            t0 = time.perf_counter()
            rates = run_cell(v, data, X_ref, a.runs, a.queries, a.out)
            secs = time.perf_counter() - t0
            mean, std = rates.mean(-1), rates.std(-1)
            with open(path, "a", encoding="utf-8") as f:
                for q in range(rates.shape[0]):
                    f.write(
                        f"{v},{sym},{q},{float(mean[q]):.5f},{float(std[q]):.5f},{a.runs},"
                        f"{secs:.1f}\n"
                    )
            last = float(mean[-1])
            se = float(std[-1]) / math.sqrt(a.runs)
            print(f"{sym:8s} {v:36s} q{a.queries}: {last:.4f} (se {se:.4f})  {secs:6.1f} s")


if __name__ == "__main__":
    main()
