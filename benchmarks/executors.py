"""Experiment 2 on a local Ray instance against the local executor, side by side.

    python benchmarks/executors.py [--runs 2] [--queries 4] [--symbols upright,on,close]
        [--strategies random,local,global] [--candidates 30] [--ray-cpus 2] [--seed 0]
        [-o docs/results/executors]

Runs the same experiment 2 (:func:`~torchsym.experiments.run_robot_experiment`, the default
robot building every query) twice, one after the other in this session: with the local
executor (the units one after the other in this process) and with a Ray instance started
here with ``--ray-cpus`` CPUs (one task per unit). It checks that the two write the very same
``builds.csv``, ``built.jsonl`` and ``curves.csv``, and writes ``summary.json`` (wall times,
their ratio, the units' seconds) and ``summary.txt`` (the Markdown table of
``docs/experiments.md``) to the output folder, beside the two runs' folders (``local/``,
``ray/``). Times live here, not in the tests. The machine is shared: the ratio is what one
session measured.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import torch

from torchsym.experiments import LocalExecutor, RayExecutor, run_robot_experiment

TABLES = ("builds.csv", "built.jsonl", "curves.csv")
"""The outputs that must be the same bytes."""


def _units(folder: Path) -> list[dict]:
    with open(folder / "units.jsonl", encoding="utf-8") as f:
        return [json.loads(line) for line in f]


def main() -> int:
    """Run the comparison; print and write the summary."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=2, help="runs per symbol and strategy")
    p.add_argument("--queries", type=int, default=4)
    p.add_argument("--symbols", default="upright,on,close")
    p.add_argument("--strategies", default="random,local,global")
    p.add_argument("--candidates", type=int, default=30)
    p.add_argument("--test", type=int, default=1000)
    p.add_argument("--ray-cpus", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-o", "--output", default="docs/results/executors")
    a = p.parse_args()
    out = Path(a.output)
    symbols, strategies = a.symbols.split(","), a.strategies.split(",")
    settings = {
        "runs": a.runs,
        "queries": a.queries,
        "test": a.test,
        "candidates": a.candidates,
        "seed": a.seed,
    }
    torch.set_num_threads(1)
    wall: dict[str, float] = {}
    for name, executor in (
        ("local", LocalExecutor()),
        ("ray", RayExecutor(init={"num_cpus": a.ray_cpus})),
    ):
        t0 = time.perf_counter()
        run_robot_experiment(
            out / name, symbols, strategies, executor=executor, overwrite=True, **settings
        )
        wall[name] = time.perf_counter() - t0
        print(f"{name}: {wall[name]:.1f} s", file=sys.stderr)
    same = {t: (out / "local" / t).read_bytes() == (out / "ray" / t).read_bytes() for t in TABLES}
    seconds = [u["seconds"] for u in _units(out / "local")]
    per_query = [s / a.queries for s in seconds]
    summary = {
        "settings": {**settings, "symbols": symbols, "strategies": strategies},
        "units": len(seconds),
        "ray_cpus": a.ray_cpus,
        "wall_local_s": round(wall["local"], 1),
        "wall_ray_s": round(wall["ray"], 1),
        "ratio_ray_over_local": round(wall["ray"] / wall["local"], 3),
        "identical": same,
        "unit_seconds_local": {
            "median": round(statistics.median(seconds), 2),
            "max": round(max(seconds), 2),
            "sum": round(sum(seconds), 1),
        },
        "seconds_per_query_median": round(statistics.median(per_query), 2),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    md = [
        "| executor | wall time | units | identical tables |",
        "| --- | ---: | ---: | --- |",
        f"| local (1 process) | {wall['local']:.0f} s | {len(seconds)} | - |",
        f"| ray (local instance, {a.ray_cpus} CPUs) | {wall['ray']:.0f} s | {len(seconds)} | "
        f"{', '.join(t for t, ok in same.items() if ok) or 'none'} |",
        "",
        f"Ratio ray / local: **{wall['ray'] / wall['local']:.2f}**. A unit (one run of "
        f"{a.queries} queries) took {statistics.median(seconds):.1f} s (median) with the local "
        f"executor, {statistics.median(per_query):.2f} s per query.",
    ]
    (out / "summary.txt").write_text("\n".join(md) + "\n", encoding="utf-8")
    print("\n".join(md))
    return 0 if all(same.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
