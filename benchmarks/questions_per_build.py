"""Several questions per built scene (issue 15, item 2): builds and answers against the rate.

Per symbol (``on``, ``close``) and run: the learner starts from one positive situation of the
symbol's bank (its seeded order, as experiment 1) and then makes ``--builds`` builds. At each
build ``--candidates`` fresh scenes of 4-6 objects (the symbol's sampler re-arranging 4-6 new
objects, :func:`scenegen.samplers.sample_scene` with ``objects=``) are the scenes the robot
could build; each is valued by the best question set it offers, the best is built, and the
oracle answers the set's questions (every ordered pair of distinct objects is a question).
``Q = 1`` (one question per build: the global criterion over the candidates' groundings), ``3``
and ``all``; for ``Q > 1`` the set is chosen by joint gain (greedy,
:mod:`torchsym.acquisition.joint`) or as the ``Q`` individually best questions (their sum
values the scene). The candidate scenes of build ``b`` of run ``r`` are the same for every
setting (a paired comparison). References: ``--references`` situations of the symbol's bank;
test rate: the symbol's test set (the situations of experiment 1).

Outputs in ``-o``: ``curves.csv`` (one row per run, setting and build), ``table.md`` and
``questions-per-build.png`` (rate against builds and against answers).

Run::

    nice -n 10 python benchmarks/questions_per_build.py --runs 100 --builds 20 \\
        -o docs/results/questions-per-build
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

from scenegen.samplers import sample_scene, scene_rng
from scenegen.samplers.common import fresh_objects
from torchsym.active import Learner, SituationBank, classification_rate
from torchsym.active.questions import QuestionsPerBuild, SceneQuestions, scene_questions
from torchsym.symbols import symbol_data, symbol_spec

SETTINGS = (
    ("1", "joint"),
    ("3", "joint"),
    ("3", "individual"),
    ("all", "joint"),
    ("all", "individual"),
)
"""(Q, choice); with Q = 1 both choices ask the same question."""


def build_scenes(symbol: str, n: int, seed: int) -> list[tuple[SceneQuestions, list[bool]]]:
    """``n`` scenes of 4-6 fresh objects for the symbol's sampler, with their questions' labels."""
    spec = symbol_spec(symbol)
    sym = spec.symbol()
    out = []
    for i in range(n):
        rng = scene_rng(seed, f"{symbol}-questions", i)
        k = int(rng.integers(4, 7))
        kinds = ["box"] + [str(x) for x in rng.choice(["box", "ball", "cylinder"], size=k - 1)]
        scene = sample_scene(symbol, rng, objects=fresh_objects(rng, kinds))
        q = scene_questions(sym, scene)
        out.append((q, [spec.label(scene, a) for a in q.args]))
    return out


def one_run(a, symbol, data, scenes, run, q_text, choice):
    """One run of one setting: the rate and the answers after each build."""
    builds = a.builds if q_text != "all" else min(a.builds, a.all_builds)
    seed = a.seed + run
    spec = symbol_spec(symbol)
    sym = spec.symbol(max_inducing=a.max_inducing) if a.max_inducing else spec.symbol()
    bank = SituationBank(data.X_bank, candidates=None, references=a.references)
    learner = Learner(sym, "global", bank, seed=seed)
    first = bank.first_positive_index(learner.generator, data.y_bank)
    learner.tell(learner.show(bank.offer(first)), data.y_bank[first])
    qpb = QuestionsPerBuild(
        learner,
        None if q_text == "all" else int(q_text),
        choice,  # type: ignore[arg-type]
        exact=a.exact,
        max_branches=a.max_branches,
    )
    perm = torch.randperm(len(scenes), generator=torch.Generator().manual_seed(seed)).tolist()
    rows = [(0, 1, float(classification_rate(learner.model, data.X_test, data.y_test)), 0.0)]
    for b in range(builds):
        idx = perm[b * a.candidates : (b + 1) * a.candidates]
        cands = [scenes[i][0] for i in idx]
        c = qpb.ask(cands)
        labels = torch.tensor([scenes[idx[c.scene]][1][j] for j in c.questions])
        qpb.tell(cands, c, labels)
        rate = float(classification_rate(learner.model, data.X_test, data.y_test))
        rows.append((b + 1, learner.labels, rate, c.total))
    return rows


def summarise(rows, out: Path, symbols, builds) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def mean_at(sym, q, ch, b):
        v = [
            r["rate"]
            for r in rows
            if r["symbol"] == sym and r["Q"] == q and r["choice"] == ch and r["build"] == b
        ]
        return (
            (float(np.mean(v)), float(np.std(v) / max(1, np.sqrt(len(v)))), len(v)) if v else None
        )

    def answers_at(sym, q, ch, b):
        v = [
            r["answers"]
            for r in rows
            if r["symbol"] == sym and r["Q"] == q and r["choice"] == ch and r["build"] == b
        ]
        return float(np.mean(v)) if v else float("nan")

    def last(sym, q, ch):
        v = [r["build"] for r in rows if r["symbol"] == sym and r["Q"] == q and r["choice"] == ch]
        return max(v) if v else 0

    def paired(sym, q, b):
        def at(ch):
            return {
                r["run"]: r["rate"]
                for r in rows
                if r["symbol"] == sym and r["Q"] == q and r["choice"] == ch and r["build"] == b
            }

        j, i = at("joint"), at("individual")
        d = [j[k] - i[k] for k in j if k in i]
        return (
            (float(np.mean(d)), float(np.std(d) / max(1, np.sqrt(len(d)))), len(d))
            if d
            else (float("nan"), float("nan"), 0)
        )

    lines = [
        "| symbol | Q | choice | runs | rate, 5 builds | rate, 10 builds | rate, 20 builds "
        "| answers, 10 builds |",
        "|---|---|---|---|---|---|---|---|",
    ]
    checks = []
    for sym in symbols:
        for q, ch in SETTINGS:
            cells = []
            n = 0
            for b in (5, 10, 20):
                m = mean_at(sym, q, ch, b) if b <= builds else None
                cells.append("-" if m is None else f"{m[0]:.3f} ± {m[1]:.3f}")
                n = m[2] if m else n
            lines.append(
                f"| {sym} | {q} | {ch} | {n} | {' | '.join(cells)} "
                f"| {answers_at(sym, q, ch, 10):.1f} |"
            )
        all10, one20 = mean_at(sym, "all", "joint", 10), mean_at(sym, "1", "joint", min(20, builds))
        if all10 and one20:
            b20 = min(20, builds)
            verdict = "yes" if all10[0] >= one20[0] else "NO"
            checks.append(
                f"- {sym}: Q = all after 10 builds {all10[0]:.3f} ± {all10[1]:.3f} vs Q = 1 "
                f"after {b20} builds {one20[0]:.3f} ± {one20[1]:.3f}: at least as high? {verdict}"
            )
        for q in ("3", "all"):
            top = min(last(sym, q, "joint"), last(sym, q, "individual"))
            j = [mean_at(sym, q, "joint", b) for b in range(1, top + 1)]
            i = [mean_at(sym, q, "individual", b) for b in range(1, top + 1)]
            if top and all(j) and all(i):
                mj, mi = np.mean([x[0] for x in j]), np.mean([x[0] for x in i])
                jb, ib = j[min(9, top - 1)][0], i[min(9, top - 1)][0]
                pairs = paired(sym, q, min(10, top))
                checks.append(
                    f"- {sym}, Q = {q}: joint vs individually best, mean rate over builds 1-{top} "
                    f"{mj:.4f} vs {mi:.4f}; at build {min(10, top)} {jb:.3f} vs {ib:.3f} "
                    f"(paired difference {pairs[0]:+.4f} ± {pairs[1]:.4f}, {pairs[2]} runs)"
                )
    fig, axes = plt.subplots(len(symbols), 2, figsize=(10, 3.6 * len(symbols)), squeeze=False)
    for r, sym in enumerate(symbols):
        for q, ch in SETTINGS:
            xs = list(range(0, last(sym, q, ch) + 1))
            ms = [mean_at(sym, q, ch, b) for b in xs]
            if len(xs) < 2 or not all(ms):
                continue
            ys = [m[0] for m in ms]
            ans = [answers_at(sym, q, ch, b) for b in xs]
            style = "-" if ch == "joint" else "--"
            label = f"Q = {q}" + ("" if q == "1" else f", {ch}")
            axes[r][0].plot(xs, ys, style, label=label)
            axes[r][1].plot(ans, ys, style, label=label)
        axes[r][0].set(xlabel="builds", ylabel="test rate", title=f"{sym}: rate against builds")
        axes[r][1].set(
            xlabel="answers", ylabel="test rate", title=f"{sym}: rate against answers", xscale="log"
        )
        axes[r][0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "questions-per-build.png", dpi=110)
    return "\n".join(lines) + "\n\n" + "\n".join(checks) + "\n"


def accuracy(cases: int, seed: int) -> str:
    """Errors of the joint terms' approximations on random known Gaussians (mock posteriors).

    ``m = 1`` by ADF branches against the exact quadrature; ``m = 2`` (ADF branches) against
    brute-force orthant sums (nested quadrature, ``tests/torchsym/acquisition``); the beam of
    16 and 64 branches against the full enumeration (512) of nine chosen labels.
    """
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from tests.torchsym.acquisition.test_joint import brute_joint
    from torchsym.acquisition.joint import chain_gains, question_moments
    from torchsym.testing import index_inputs, random_indexed_gaussian

    one, two, beam16, beam64 = [], [], [], []
    for c in range(cases):
        m = random_indexed_gaussian(12, seed=seed + c, outputscale=16.0)
        X_ref = index_inputs(6, 12)
        qm = question_moments(m, index_inputs(0, 3), X_ref)
        order = torch.tensor([0, 1, 2])
        exact = chain_gains(qm, order)
        adf = chain_gains(qm, order, exact=False)
        total = float(exact.sum())
        one.append((abs(float(adf[1] - exact[1])), abs(float(adf[1] - exact[1])) / total))
        mu, C = m.mean.numpy(), m.cov.numpy()
        b3 = brute_joint(mu, C, [0, 1, 2], list(range(6, 12)), n=40)
        b2 = brute_joint(mu, C, [0, 1], list(range(6, 12)), n=40)
        two.append((abs(float(exact[2]) - (b3 - b2)), abs(float(exact[2]) - (b3 - b2)) / b3))
        big = random_indexed_gaussian(20, seed=seed + c, outputscale=16.0)
        qb = question_moments(big, index_inputs(0, 10), index_inputs(10, 20))
        o = torch.arange(10)
        full = float(chain_gains(qb, o, max_branches=512).sum())
        e16 = abs(float(chain_gains(qb, o, max_branches=16).sum()) - full)
        e64 = abs(float(chain_gains(qb, o, max_branches=64).sum()) - full)
        beam16.append((e16, e16 / full))
        beam64.append((e64, e64 / full))

    def q(v):
        ab, rel = np.array(v).T
        return (
            f"absolute median {np.median(ab):.1e}, 90% {np.quantile(ab, 0.9):.1e}, max "
            f"{np.max(ab):.1e} nats; relative to the set's value median {np.median(rel):.1e}, "
            f"90% {np.quantile(rel, 0.9):.1e}, max {np.max(rel):.1e}"
        )

    return (
        f"relative errors over {cases} random Gaussians (12 / 20 points, output scale 16):\n"
        f"- m = 1 term, ADF branches vs exact quadrature: {q(one)}\n"
        f"- m = 2 term, ADF branches vs brute-force orthant sums: {q(two)}\n"
        f"- 10 questions, beam of 16 branches vs all 512: {q(beam16)}\n"
        f"- 10 questions, beam of 64 branches vs all 512: {q(beam64)}\n"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--symbols", default="on,close")
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--builds", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--candidates", type=int, default=10, help="candidate scenes per build")
    ap.add_argument("--references", type=int, default=100)
    ap.add_argument(
        "--bank", type=int, default=1000, help="situations for the first example and references"
    )
    ap.add_argument("--test", type=int, default=2000)
    ap.add_argument("--settings", default=",".join(f"{q}:{c}" for q, c in SETTINGS))
    ap.add_argument(
        "--no-exact",
        dest="exact",
        action="store_false",
        help="ADF branches for the m = 1 term too (faster)",
    )
    ap.add_argument("--max-branches", type=int, default=16, help="label combinations kept (joint)")
    ap.add_argument("--all-builds", type=int, default=10, help="builds of the Q = all settings")
    ap.add_argument(
        "--max-inducing", type=int, default=0, help="the classifier's max_inducing (0: default)"
    )
    ap.add_argument("--summarise", action="store_true", help="only summarise -o's curves.csv")
    ap.add_argument("-o", "--output", default="docs/results/questions-per-build")
    ap.add_argument(
        "--accuracy",
        type=int,
        default=0,
        metavar="CASES",
        help="only measure the approximations' errors on CASES random Gaussians",
    )
    a = ap.parse_args()
    torch.set_num_threads(1)
    if a.accuracy:
        print(accuracy(a.accuracy, a.seed))
        return
    out = Path(a.output)
    out.mkdir(parents=True, exist_ok=True)
    symbols = a.symbols.split(",")
    settings = [tuple(s.split(":")) for s in a.settings.split(",")]
    rows = []
    path = out / "curves.csv"
    if a.summarise:
        with open(path, encoding="utf-8") as f:
            for r in csv.DictReader(f):
                rows.append(
                    {
                        **r,
                        "run": int(r["run"]),
                        "build": int(r["build"]),
                        "answers": int(r["answers"]),
                        "rate": float(r["rate"]),
                    }
                )
    else:
        data, scenes = {}, {}
        for sym in symbols:
            t0 = time.perf_counter()
            data[sym] = symbol_data(sym, a.bank, a.test, seed=a.seed)
            scenes[sym] = build_scenes(sym, a.builds * a.candidates * 2, a.seed)
            print(
                f"{sym}: sampled in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True
            )
        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(
                ["symbol", "Q", "choice", "run", "build", "answers", "rate", "set_gain", "seconds"]
            )
            for run in range(a.runs):  # runs outside: a run cut short still covers every symbol
                for sym in symbols:
                    for q, ch in settings:
                        t1 = time.perf_counter()
                        res = one_run(a, sym, data[sym], scenes[sym], run, q, ch)
                        dt = time.perf_counter() - t1
                        for b, n, rate, g in res:
                            rows.append(
                                {
                                    "symbol": sym,
                                    "Q": q,
                                    "choice": ch,
                                    "run": run,
                                    "build": b,
                                    "answers": n,
                                    "rate": rate,
                                }
                            )
                            w.writerow(
                                [sym, q, ch, run, b, n, f"{rate:.6f}", f"{g:.6g}", f"{dt:.2f}"]
                            )
                        f.flush()
                        print(
                            f"{sym} run {run} Q={q} {ch}: rate {res[-1][2]:.3f} after "
                            f"{res[-1][1]} answers ({dt:.1f} s)",
                            file=sys.stderr,
                            flush=True,
                        )
    keys = {(r["symbol"], r["Q"], r["choice"]) for r in rows}
    have: dict[int, set] = {}
    for r in rows:
        have.setdefault(r["run"], set()).add((r["symbol"], r["Q"], r["choice"]))
    done = {run for run, k in have.items() if k == keys}  # a run cut short is left out
    rows = [r for r in rows if r["run"] in done]
    table = summarise(rows, out, symbols, a.builds)
    head = "# Several questions per build: results\n\n"
    head += f"Command: `{' '.join(['python', *sys.argv])}`\n\n"
    (out / "table.md").write_text(head + table, encoding="utf-8")
    print(table)


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    main()
