"""Throughput of scenegen: sampling, the analytic check, the oracles and the MuJoCo settle.

For each task, in one run and on the same scenes:

- sampling: situations per second of ``sample_scenes(task, n, seed)`` (one process), the share
  of that time spent in the analytic check, and the rejection rate of draws (a draw is one call
  of the task sampler; it is rejected when the sampler gives up on it (``Retry``) or when the
  analytic check finds the scene not steady). The counts come from wrapping
  ``scenegen.samplers.check_steady`` and the entries of ``scenegen.samplers.TASKS`` for the
  duration of the run; no library file is changed;
- the analytic check (``check_steady``) per sampled scene: median and p95 in ms;
- the oracle: the fraction of scenes whose query holds (``cleanup`` has no query);
- the MuJoCo settle (``scenegen.physics.settle``, 1.5 s simulated) on the first
  ``--physics-n`` scenes, if MuJoCo is installed: median and p95 in ms, the fraction the
  simulator also finds steady, and the ratio of the median settle time to the median analytic
  check time;
- ``scenegen sample --workers W`` throughput through the command line's own function
  (``scenegen.cli._sample_lines``), against one worker, checking that the lines are identical;
- the projected time for 10,000 situations per task.

Run::

    python benchmarks/scenegen_throughput.py                 # n = 1000 per task
    python benchmarks/scenegen_throughput.py --n 200 --tasks on,inside --physics-n 20
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import scenegen.samplers as samplers
from scenegen.cli import _sample_lines
from scenegen.errors import OracleError, Retry
from scenegen.oracles import holds
from scenegen.samplers import TASKS, sample_scene, sample_scenes
from scenegen.stability import check_steady

PROJECT_N = 10_000


class DrawCounter:
    """Counts sampler draws, ``Retry`` give-ups and unsteady rejections while installed."""

    def __init__(self, task: str) -> None:
        self.task = task
        self.draws = 0
        self.retries = 0
        self.checks = 0
        self.unsteady = 0
        self.check_time = 0.0
        self._fn: Callable[..., Any] | None = None
        self._check: Callable[..., Any] | None = None

    def __enter__(self) -> DrawCounter:
        fn = TASKS[self.task]
        check = samplers.check_steady
        self._fn, self._check = fn, check

        def counted_fn(*args: Any, **kwargs: Any) -> Any:
            self.draws += 1
            try:
                return fn(*args, **kwargs)
            except Retry:
                self.retries += 1
                raise

        def counted_check(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            rep = check(*args, **kwargs)
            self.check_time += time.perf_counter() - t0
            self.checks += 1
            self.unsteady += not rep.steady
            return rep

        TASKS[self.task] = counted_fn
        samplers.check_steady = counted_check  # sample_scene looks it up in its module
        return self

    def __exit__(self, *exc: object) -> None:
        TASKS[self.task] = self._fn  # type: ignore[assignment]
        samplers.check_steady = self._check  # type: ignore[assignment]

    @property
    def rejection_rate(self) -> float:
        return (self.retries + self.unsteady) / self.draws if self.draws else float("nan")


def _ms(values: list[float]) -> tuple[float, float]:
    a = 1e3 * np.asarray(values)
    return float(np.median(a)), float(np.percentile(a, 95))


def _have_mujoco() -> str | None:
    try:
        import mujoco
    except ImportError:
        return None
    return str(mujoco.__version__)


def bench_task(task: str, n: int, seed: int, physics_n: int, workers: int) -> dict[str, Any]:
    # warm up (imports, FCL objects, caches) on another seed so the timed run starts warm
    sample_scene(task, samplers.scene_rng(seed + 1, task, 0))

    with DrawCounter(task) as counter:
        t0 = time.perf_counter()
        scenes = list(sample_scenes(task, n, seed))
        t_sample = time.perf_counter() - t0
    rate = n / t_sample

    check_times = []
    for s in scenes:
        t0 = time.perf_counter()
        check_steady(s)
        check_times.append(time.perf_counter() - t0)
    check_med, check_p95 = _ms(check_times)

    positives = defined = 0
    for s in scenes:
        if s.query is None:
            continue
        try:
            positives += holds(s.query.symbol, s, *s.query.args)
            defined += 1
        except OracleError:
            pass
    pos_frac = positives / defined if defined else None

    out: dict[str, Any] = {
        "task": task,
        "n": n,
        "sample_s": t_sample,
        "scenes_per_s": rate,
        "check_share_of_sampling": counter.check_time / t_sample,
        "draws": counter.draws,
        "retries": counter.retries,
        "unsteady": counter.unsteady,
        "rejection_rate": counter.rejection_rate,
        "draws_per_scene": counter.draws / n if n else float("nan"),
        "check_ms_median": check_med,
        "check_ms_p95": check_p95,
        "oracle_positive": pos_frac,
        "objects_mean": statistics.fmean(len(s) for s in scenes) if scenes else float("nan"),
        "projected_10k_s": PROJECT_N / rate,
    }

    if physics_n > 0 and _have_mujoco():
        from scenegen.physics import settle

        settle(scenes[0])  # warm-up
        sub = scenes[:physics_n]
        times, steady = [], 0
        for s in sub:
            t0 = time.perf_counter()
            rep = settle(s)
            times.append(time.perf_counter() - t0)
            steady += rep.steady()
        med, p95 = _ms(times)
        out.update(
            physics_n=len(sub),
            settle_ms_median=med,
            settle_ms_p95=p95,
            physics_steady=steady / len(sub),
            ratio_settle_over_check=med / check_med,
            projected_10k_settle_s=PROJECT_N * med / 1e3,
        )

    if workers > 1:
        t0 = time.perf_counter()
        one = list(_sample_lines(task, n, seed, 1))
        t1 = time.perf_counter()
        many = list(_sample_lines(task, n, seed, workers))
        t2 = time.perf_counter()
        out.update(
            workers=workers,
            cli_1_per_s=n / (t1 - t0),
            cli_w_per_s=n / (t2 - t1),
            cli_speedup=(t1 - t0) / (t2 - t1),
            cli_identical=one == many,
        )
    return out


def _f(v: Any, fmt: str) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "n/a"
    return format(v, fmt)


def print_tables(rows: list[dict[str, Any]], args: argparse.Namespace) -> None:
    print(
        f"\nscenegen throughput: n = {args.n} per task, seed {args.seed}, "
        f"MuJoCo on the first {args.physics_n} scenes\n"
    )
    print(
        "| task | scenes/s | draws/scene | rejected draws | check ms (median / p95) "
        "| oracle positive | 10k scenes |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['task']} | {r['scenes_per_s']:.0f} | {r['draws_per_scene']:.2f} "
            f"| {100 * r['rejection_rate']:.1f}% "
            f"(retry {r['retries']}, unsteady {r['unsteady']}) "
            f"| {r['check_ms_median']:.2f} / {r['check_ms_p95']:.2f} "
            f"| {_f(r['oracle_positive'] and 100 * r['oracle_positive'], '.1f')}"
            f"{'%' if r['oracle_positive'] is not None else ''} "
            f"| {r['projected_10k_s']:.0f} s |"
        )
    if any("settle_ms_median" in r for r in rows):
        print(
            "\n| task | settle ms (median / p95) | check ms (median) | settle / check "
            "| physics steady | 10k settles |"
        )
        print("|---|---:|---:|---:|---:|---:|")
        for r in rows:
            if "settle_ms_median" not in r:
                continue
            print(
                f"| {r['task']} | {r['settle_ms_median']:.1f} / {r['settle_ms_p95']:.1f} "
                f"| {r['check_ms_median']:.2f} | {r['ratio_settle_over_check']:.0f}x "
                f"| {100 * r['physics_steady']:.0f}% ({r['physics_n']}) "
                f"| {r['projected_10k_settle_s']:.0f} s |"
            )
    if any("workers" in r for r in rows):
        w = rows[0].get("workers")
        print(
            f"\n| task | CLI 1 worker, scenes/s | CLI {w} workers, scenes/s "
            "| speed-up | same lines |"
        )
        print("|---|---:|---:|---:|---|")
        for r in rows:
            if "workers" not in r:
                continue
            print(
                f"| {r['task']} | {r['cli_1_per_s']:.0f} | {r['cli_w_per_s']:.0f} "
                f"| {r['cli_speedup']:.2f}x | {'yes' if r['cli_identical'] else 'NO'} |"
            )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--n", type=int, default=1000, help="scenes per task (default 1000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tasks", default=",".join(TASKS), help="comma-separated (default all)")
    p.add_argument(
        "--physics-n", type=int, default=50, help="scenes per task settled in MuJoCo (0: none)"
    )
    p.add_argument(
        "--workers", type=int, default=2, help="CLI worker processes to compare (<= 1: skip)"
    )
    p.add_argument("--json", help="also write the raw results to this JSON file")
    args = p.parse_args(argv)
    tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
    unknown = [t for t in tasks if t not in TASKS]
    if unknown:
        p.error(f"unknown task(s) {unknown}; expected some of {list(TASKS)}")

    mj = _have_mujoco()
    cpu = platform.processor() or platform.machine()
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, "
        f"mujoco {mj or 'not installed'}, {os.cpu_count()} CPUs, {cpu}",
        file=sys.stderr,
    )
    rows = []
    for t in tasks:
        print(f"benchmarking {t} ...", file=sys.stderr, flush=True)
        rows.append(bench_task(t, args.n, args.seed, args.physics_n if mj else 0, args.workers))
    print_tables(rows, args)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
