"""``torchsym experiment`` and ``torchsym cleanup``: the paper's experiments 1-3 as units.

Both run their units (:mod:`torchsym.experiments.sweep`) with ``--executor local`` (this
process, or ``--workers N`` processes) or ``--executor ray [--address ...]``, show one
progress bar over the units (done, running, failed, time left), continue a killed run with
``--resume``, and say on Ctrl-C how many units are kept.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from tqdm import tqdm

from scenegen.cli import whole_number

if TYPE_CHECKING:
    from torchsym.experiments.executors import Executor
    from torchsym.experiments.sweep import SweepProgress

__all__ = ["add_executor_options", "run_cleanup", "run_experiment"]


def add_executor_options(parser: argparse.ArgumentParser, resumable: str) -> None:
    """The options every experiment command shares: executor, workers, address, resume."""
    from torchsym.experiments.executors import EXECUTORS

    parser.add_argument(
        "--executor",
        choices=EXECUTORS,
        default="local",
        help="what runs the units: this machine (default) or a Ray cluster (torchsym[ray])",
    )
    parser.add_argument(
        "--workers",
        type=whole_number(1),
        default=1,
        help="--executor local: processes running units (default 1: this process)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="--executor ray: 'auto' (the cluster of `ray start --head` here) or "
        "ray://HOST:PORT; default: start a local instance",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help=f"continue the run in -o DIR: only the {resumable} its units.jsonl lacks are run",
    )


class _UnitBar:
    """One tqdm bar over units: done (resumed ones included), running, failed, time left."""

    def __init__(self) -> None:
        self.bar: tqdm | None = None
        self.last: SweepProgress | None = None

    def __call__(self, p: SweepProgress) -> None:
        if self.bar is None:
            self.bar = tqdm(total=p.total, initial=p.resumed, unit="unit", file=sys.stderr)
        self.last = p
        self.bar.update(p.done + p.failed - self.bar.n)
        self.bar.set_postfix(running=p.running, failed=p.failed, refresh=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def interrupted(self, out: str) -> int:
        p = self.last
        done, total = (p.done, p.total) if p is not None else (0, "?")
        print(
            f"\ninterrupted; {done} of {total} units done, kept in {out} (--resume continues)",
            file=sys.stderr,
        )
        return 130


def _run(
    a: argparse.Namespace,
    work: Callable[[_UnitBar, Executor], Path],
    files: Sequence[str],
) -> int:
    """Run an experiment function with the executor and bar of the options; one-line endings."""
    from torchsym.experiments.executors import make_executor

    executor = make_executor(a.executor, a.workers, a.address)
    bar = _UnitBar()
    try:
        out = work(bar, executor)
    except KeyboardInterrupt:
        bar.close()
        return bar.interrupted(a.output)
    finally:
        bar.close()
    print(f"wrote {', '.join(str(out / f) for f in files)}", file=sys.stderr)
    return 0


def run_experiment(a: argparse.Namespace, symbols: list[str], strategies: list[str]) -> int:
    """``torchsym experiment``: experiment 1, or 2 with ``--robot``."""
    from torchsym.active.robot import ROBOT_CANDIDATES
    from torchsym.experiments import run_experiment as experiment1
    from torchsym.experiments import run_robot_experiment

    if a.robot:
        if a.block_runs is not None:
            raise ValueError("--block-runs is for experiment 1 (each robot run is one unit)")

        def work(bar: _UnitBar, executor: Executor) -> Path:
            return run_robot_experiment(
                a.output,
                symbols,
                strategies,  # type: ignore[arg-type]
                a.runs or 3,
                a.queries,
                a.test,
                a.candidates or ROBOT_CANDIDATES,
                a.seed,
                progress=bar,
                keep_faces=a.keep_faces,
                executor=executor,
                resume=a.resume,
                overwrite=a.overwrite,
            )

        files = ("builds.csv", "built.jsonl", "curves.csv", "timings.csv", "fig3.png")
        return _run(a, work, (*files, "config.json"))

    def work1(bar: _UnitBar, executor: Executor) -> Path:
        return experiment1(
            a.output,
            symbols,
            strategies,  # type: ignore[arg-type]
            a.runs or 1000,
            a.queries,
            a.test,
            a.bank,
            a.candidates or 100,
            a.references,
            a.seed,
            bar,
            block=a.block_runs,
            executor=executor,
            resume=a.resume,
            overwrite=a.overwrite,
        )

    return _run(a, work1, ("curves.csv", "fig2.png", "config.json"))


def run_cleanup(a: argparse.Namespace, groundings: list[str], queries: list[int]) -> int:
    """``torchsym cleanup``: experiment 3."""
    from torchsym.experiments.cleanup import run_cleanup_experiment

    def work(bar: _UnitBar, executor: Executor) -> Path:
        return run_cleanup_experiment(
            a.output,
            groundings,
            queries,
            a.runs,
            a.actions,
            a.seed,
            transitions=a.transitions,
            episode=a.episode,
            pool=a.pool,
            candidates=a.candidates,
            discount=a.discount,
            horizon=a.horizon,
            samples=a.samples,
            progress=bar,
            executor=executor,
            resume=a.resume,
            overwrite=a.overwrite,
        )

    files = ("rewards.csv", "fig5.png", "runs.csv", "settings.csv", "timings.csv")
    return _run(a, work, (*files, "config.json", "rules/"))
