"""A teacher who errs: the global criterion with flipped answers, noise-aware against not.

    python benchmarks/noisy_teacher.py [--runs 100] [--queries 20] [--rates 0,0.05,0.1,0.2]
        [--symbols upright,on,close] [--models unaware,aware,learn] [--threads 1]
        [-o docs/results/noisy-teacher]

For each symbol and flip rate ``p``, ``--runs`` runs of the global criterion with the settings
of experiment 1 (a bank of 5000 situations, 5000 test situations, 100 fresh candidates and 100
references per run, run ``r`` seeded ``seed + r``; one batched learner per model), each run
starting from the oracle's first positive and then asking ``--queries`` questions of a teacher
who flips each answer with probability ``p``. The answers are one table per symbol
(:func:`~torchsym.experiments.simulated.noisy_answers`, seeded ``seed + NOISE_SEED_OFFSET``),
shared by the models, so they meet the very same teacher; the flips at a lower rate are a
subset of those at a higher one (the same uniform draws). The models:

* ``unaware``: ``label_noise=0``, every answer taken as exact (today's classifier);
* ``aware``: ``label_noise=p``, told the teacher's rate (at ``p = 0`` it is ``unaware``, not
  run twice);
* ``learn``: ``label_noise="learn"``, the rate estimated with every fit.

Writes ``table.csv`` (the final test rate per symbol, rate and model: mean, std, standard
error, runs, and the mean learned rate), ``curves.csv`` (the rate after every query),
``table.txt`` (the issue's table, in Markdown), ``curves.png`` (the rate against queries per
symbol: the noise-free teacher, and each model at the nonzero rate nearest 10%) and
``config.json`` (the settings and the time of each block) to the output folder, rows as they
are done. Timings live here, not in the tests.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import time
from pathlib import Path

import torch

from torchsym.experiments.simulated import batched_runs, noisy_answers
from torchsym.models import GPSymbolClassifier
from torchsym.models.noise import LabelNoise
from torchsym.symbols.data import symbol_data
from torchsym.symbols.registry import symbol_classifier

NOISE_SEED_OFFSET = 9_000_011
"""The flips are drawn with ``seed + NOISE_SEED_OFFSET``: a stream apart from the runs'."""

MODELS = ("unaware", "aware", "learn")


def _noise(model: str, p: float) -> LabelNoise:
    return {"unaware": 0.0, "aware": p, "learn": "learn"}[model]


def _make(made: list[GPSymbolClassifier], sym: str, noise: LabelNoise) -> GPSymbolClassifier:
    made.append(symbol_classifier(sym, label_noise=noise))
    return made[-1]


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def _names(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def _table_md(rows: list[dict[str, object]], models: list[str], runs: int, queries: int) -> str:
    """The issue's table: per symbol and rate, the final rate of each model on the same answers."""
    head = ["symbol", "flipped answers", *models]
    if "aware" in models and "unaware" in models:
        head.append("aware - unaware")
    if "aware" in models:
        head.append("aware - its noise-free rate")
    out = [
        f"Final test rate after {queries} queries of the global criterion, mean (standard error) "
        f"over {runs} runs; each row's models answered by the same teacher.",
        "",
        "| " + " | ".join(head) + " |",
        "| " + " | ".join(["---"] * 2 + ["---:"] * (len(head) - 2)) + " |",
    ]
    by = {(r["symbol"], r["rate"], r["model"]): r for r in rows}
    for sym in dict.fromkeys(r["symbol"] for r in rows):
        rates = sorted({float(r["rate"]) for r in rows if r["symbol"] == sym})  # type: ignore[arg-type]
        for p in rates:
            cells = [str(sym), f"{p:.0%}"]
            for m in models:
                r = by.get((sym, p, m))
                cells.append("" if r is None else f"{r['mean']:.3f} ({r['sem']:.3f})")
            aware, unaware = by.get((sym, p, "aware")), by.get((sym, p, "unaware"))
            clean = by.get((sym, 0.0, "aware"))
            if "aware - unaware" in head:
                d = None if aware is None or unaware is None else aware["mean"] - unaware["mean"]  # type: ignore[operator]
                cells.append("" if d is None else f"{d:+.3f}")
            if "aware" in models:
                d = None if aware is None or clean is None else aware["mean"] - clean["mean"]  # type: ignore[operator]
                cells.append("" if d is None else f"{d:+.3f}")
            out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def _plot(curves: Path, path: Path) -> None:
    """Rate against queries per symbol: the exact teacher, and each model near 10% flips."""
    import csv

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    with open(curves, encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    symbols = list(dict.fromkeys(r["symbol"] for r in rows))
    noisy = sorted({float(r["flip_rate"]) for r in rows} - {0.0}, key=lambda p: abs(p - 0.1))
    fig = Figure(figsize=(4 * len(symbols), 3.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(symbols), squeeze=False)[0]
    styles = {"unaware": ("tab:red", "--"), "aware": ("tab:green", "-"), "learn": ("tab:blue", ":")}
    for ax, sym in zip(axes, symbols, strict=True):
        lines = [(0.0, "unaware", "exact teacher", ("black", "-"))]
        if noisy:
            p = noisy[0]
            lines += [(p, m, f"{m}, {p:.0%} flipped", styles[m]) for m in MODELS]
        for p, model, label, (colour, style) in lines:
            pts = [
                (int(r["query"]), float(r["mean"]))
                for r in rows
                if r["symbol"] == sym and float(r["flip_rate"]) == p and r["model"] == model
            ]
            if pts:
                ax.plot(*zip(*pts, strict=True), style, color=colour, label=label)
        ax.set_title(f"{sym}, global criterion")
        ax.set_xlabel("queries")
        ax.set_ylabel("test classification rate")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--symbols", default="upright,on,close")
    p.add_argument("--rates", default="0,0.05,0.1,0.2", help="flip rates of the teacher")
    p.add_argument("--models", default=",".join(MODELS), help="unaware, aware, learn")
    p.add_argument("--runs", type=int, default=100)
    p.add_argument("--queries", type=int, default=20)
    p.add_argument("--bank", type=int, default=5000)
    p.add_argument("--test", type=int, default=5000)
    p.add_argument("--candidates", type=int, default=100)
    p.add_argument("--references", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("-o", "--output", default="docs/results/noisy-teacher")
    a = p.parse_args()
    symbols, rates, models = _names(a.symbols), _floats(a.rates), _names(a.models)
    bad = [m for m in models if m not in MODELS]
    if bad or not all(0.0 <= r < 0.5 for r in rates) or a.runs < 1 or a.queries < 1:
        p.error(f"--models from {MODELS}, --rates in [0, 0.5), --runs and --queries >= 1 ({bad})")
    torch.set_num_threads(a.threads)
    out = Path(a.output)
    out.mkdir(parents=True, exist_ok=True)
    config: dict[str, object] = {
        **{k: v for k, v in vars(a).items() if k != "output"},
        "noise_seed": a.seed + NOISE_SEED_OFFSET,
        "seconds": {},
        "finished": False,
    }
    seconds: dict[str, float] = config["seconds"]  # type: ignore[assignment]
    rows: list[dict[str, object]] = []
    curves = out / "curves.csv"
    curves.write_text("symbol,flip_rate,model,query,mean,std,runs\n", encoding="utf-8")
    table = out / "table.csv"
    table.write_text("symbol,flip_rate,model,mean,std,sem,runs,learned_noise\n", encoding="utf-8")
    t_all = time.perf_counter()
    for sym in symbols:
        t0 = time.perf_counter()
        data = symbol_data(sym, a.bank, a.test, a.seed)
        seconds[f"{sym}/data"] = round(time.perf_counter() - t0, 2)
        for rate in rates:
            answers = noisy_answers(data.y_bank, a.runs, rate, a.seed + NOISE_SEED_OFFSET)
            wrong = float((answers != data.y_bank).double().mean())
            for model in models:
                if model == "aware" and rate == 0 and "unaware" in models:
                    continue  # the same classifier as unaware
                t0 = time.perf_counter()
                made: list[GPSymbolClassifier] = []  # the batched classifier, to read its rates
                factory = functools.partial(_make, made, sym, _noise(model, rate))
                r = batched_runs(
                    data, "global", a.runs, a.queries, a.candidates, a.references, a.seed,
                    classifier=factory, answers=answers,
                )  # fmt: skip
                dt = time.perf_counter() - t0
                seconds[f"{sym}/{rate}/{model}"] = round(dt, 2)
                learned = math.nan
                if model == "learn":
                    learned = float(torch.as_tensor(made[-1].label_noise).mean())
                final = r[-1]
                std = float(final.std()) if a.runs > 1 else 0.0
                names = [model] + (["aware"] if model == "unaware" and rate == 0 else [])
                for name in names:
                    row = {
                        "symbol": sym,
                        "rate": rate,
                        "model": name,
                        "mean": float(final.mean()),
                        "std": std,
                        "sem": std / math.sqrt(a.runs),
                        "runs": a.runs,
                        "learned": learned,
                    }
                    rows.append(row)
                    with open(table, "a", encoding="utf-8") as f:
                        f.write(
                            f"{sym},{rate},{name},{row['mean']:.6f},{std:.6f},"
                            f"{row['sem']:.6f},{a.runs},{learned:.6f}\n"
                        )
                    with open(curves, "a", encoding="utf-8") as f:
                        for q in range(r.shape[0]):
                            s = float(r[q].std()) if a.runs > 1 else 0.0
                            f.write(f"{sym},{rate},{name},{q},{float(r[q].mean()):.6f},{s:.6f},")
                            f.write(f"{a.runs}\n")
                extra = "" if math.isnan(learned) else f", mean learned rate {learned:.3f}"
                print(
                    f"{sym} p={rate:.2f} ({wrong:.3f} of the answers flipped) {model}: final "
                    f"{float(final.mean()):.4f} +- {std / math.sqrt(a.runs):.4f}{extra} "
                    f"({dt:.1f} s)",
                    flush=True,
                )
                (out / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    seconds["total"] = round(time.perf_counter() - t_all, 2)
    config["finished"] = True
    (out / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    md = _table_md(rows, models, a.runs, a.queries)
    (out / "table.txt").write_text(md, encoding="utf-8")
    _plot(curves, out / "curves.png")
    print(md)


if __name__ == "__main__":
    main()
