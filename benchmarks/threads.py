"""Thread scaling of torchsym's workloads, on an idle and on a busy machine, side by side.

    python benchmarks/threads.py [--threads 1,2] [--repeats 3] [--only NAME,...]

For each workload at the sizes the commands use, the seconds (the best of ``--repeats``) with
``torch.set_num_threads(t)`` for each ``t`` of ``--threads``, first on the machine as it is
("idle": nothing of ours running besides), then with one busy-looping process per core started
beside it ("busy": the machine shared with other work, as a newcomer's laptop or a CI runner
is). It prints the machine's cores and load and one row per workload and condition with the
ratio of each thread count's time to one thread's.

Workloads:

- ``refit``: one learner's Newton refit at n = 20 labels (``torchsym learn``, ``teach``);
- ``refit-1000``: 1000 batched learners refitted at n = 20 (``torchsym experiment``);
- ``global-500``: the closed-form global criterion, one learner, 500 candidates x 200
  references (``torchsym learn``'s default pool);
- ``global-2000``: the same at 2000 candidates x 1000 references;
- ``global-1000``: 1000 batched learners, 100 candidates x 100 references each (experiment 1);
- ``test-rate``: 1000 batched learners' test rate on 5000 situations (experiment 1);
- ``planner``: one pick-and-place plan (``torchsym experiment --robot``, ``teach --robot``);
- ``prada``: one PRADA plan in the clean-up world of ``benchmarks/prada.py``
  (``torchsym cleanup``).
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import time
from collections.abc import Callable

import numpy as np
import torch
from timing import best_of  # benchmarks/timing.py, beside this script

from torchsym.acquisition import GlobalEntropyReduction
from torchsym.active.learner import classification_rate
from torchsym.symbols import symbol_classifier
from torchsym.symbols.data import labelled


def _spin() -> None:  # pragma: no cover - a busy loop in a child process
    while True:
        pass


def workloads() -> dict[str, Callable[[], object]]:
    """Each workload as a function of no arguments, its data made once here."""
    X, y = labelled("on", 3000, 0)
    Xt, yt = labelled("on", 5000, 1)
    g = torch.Generator().manual_seed(0)
    n = 20
    idx = torch.stack([torch.randperm(3000, generator=g)[:n] for _ in range(1000)])
    idx[:, 0] = int(torch.nonzero(y == 1)[0, 0])
    one = symbol_classifier("on").fit(X[idx[0]], y[idx[0]])
    many = symbol_classifier("on").fit(X[idx], y[idx])
    cand = X[torch.randint(0, 3000, (1000, 100), generator=g)]
    ref = X[torch.randint(0, 3000, (1000, 100), generator=g)]

    def refit() -> None:
        symbol_classifier("on").fit(X[idx[0]], y[idx[0]])

    def refit_many() -> None:
        symbol_classifier("on").fit(X[idx], y[idx])

    def prada() -> object:
        from prada import cleanup_world  # benchmarks/prada.py, beside this script

        from torchsym.relational.prada import PRADA

        rules, belief, reward = cleanup_world(3, 3)
        return PRADA(rules, reward, horizon=4, samples=200, seed=0).plan_sequence(belief)

    def planner() -> object:
        from kinematics.planning import plan_pick_place
        from kinematics.robot import Robot
        from scenegen.poses import pose_matrix
        from scenegen.scene import Scene, SceneObject
        from scenegen.shapes import Ball, Box

        scene = Scene(
            (
                SceneObject("b1", Box((0.05, 0.04, 0.06)), np.array([0.15, 0.0, 0.03])),
                SceneObject("s1", Ball(0.03), np.array([-0.25, 0.2, 0.03])),
            )
        )
        target = pose_matrix(scene["b1"].moved(np.array([-0.1, 0.1, 0.03])))
        return plan_pick_place(Robot.default(), scene, "b1", target)

    return {
        "refit": refit,
        "refit-1000": refit_many,
        "global-500": lambda: GlobalEntropyReduction(one, X[1000:1200])(X[:500]),
        "global-2000": lambda: GlobalEntropyReduction(one, X[2000:3000])(X[:2000]),
        "global-1000": lambda: GlobalEntropyReduction(many, ref)(cand),
        "test-rate": lambda: classification_rate(many, Xt, yt),
        "planner": planner,
        "prada": prada,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", default="1,2")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--only", default="", help="comma-separated workload names")
    a = p.parse_args()
    threads = [int(t) for t in a.threads.split(",")]
    loads = workloads()
    names = [s for s in a.only.split(",") if s] or list(loads)
    cores = os.cpu_count() or 1
    print(f"cores = {cores}, load = {os.getloadavg()[0]:.2f}, threads {threads}")
    print(f"{'workload':<12} {'machine':<6} " + "".join(f"{t:>4} thr (s)" for t in threads)
          + "".join(f"  {t}/1" for t in threads[1:]))  # fmt: skip
    rows: dict[str, dict[str, list[float]]] = {}
    for condition in ("idle", "busy"):
        hogs = []
        if condition == "busy":
            ctx = multiprocessing.get_context("spawn")
            hogs = [ctx.Process(target=_spin, daemon=True) for _ in range(cores)]
            for h in hogs:
                h.start()
            time.sleep(1.0)
        try:
            for name in names:
                secs = []
                for t in threads:
                    torch.set_num_threads(t)
                    secs.append(best_of(loads[name], a.repeats))
                rows.setdefault(name, {})[condition] = secs
                ratio = "".join(f"{s / secs[0]:6.2f}" for s in secs[1:])
                print(f"{name:<12} {condition:<6} " + "".join(f"{s:12.4f}" for s in secs) + ratio)
        finally:
            for h in hogs:
                h.terminate()


if __name__ == "__main__":
    main()
