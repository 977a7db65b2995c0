"""Agreement of the analytic steadiness check with MuJoCo, and their cost side by side.

    python benchmarks/steady_agreement.py --per-task 200 --unstable 250

Settles sampled scenes (every task) and deliberately unstable ones
(:mod:`scenegen.samplers.unstable`) in MuJoCo for 1.5 s ("moved": over 1 cm or 5 degrees) and
prints the confusion matrix against the analytic check, per source, with the time per scene
of each check and their ratio.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from scenegen.physics import settle
from scenegen.samplers import TASKS, sample_scenes
from scenegen.samplers.unstable import UNSTABLE_KINDS, sample_unstable
from scenegen.stability import check_steady


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--per-task", type=int, default=100)
    p.add_argument("--unstable", type=int, default=100)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    groups = {t: list(sample_scenes(t, a.per_task, a.seed)) for t in TASKS}
    rng = np.random.default_rng(a.seed)
    for k in UNSTABLE_KINDS:
        groups[f"unstable:{k}"] = [sample_unstable(rng, k) for _ in range(a.unstable // 5)]
    t_an = t_mj = 0.0
    total = agree = 0
    print(
        f"{'source':<22}{'n':>5}{'both steady':>13}{'both not':>10}{'only analytic':>15}"
        f"{'only mujoco':>13}"
    )
    for name, scenes in groups.items():
        cm = {(True, True): 0, (False, False): 0, (True, False): 0, (False, True): 0}
        for s in scenes:
            t0 = time.perf_counter()
            an = check_steady(s).steady
            t1 = time.perf_counter()
            mj = settle(s, duration=1.5).steady(0.01, math.radians(5))
            t2 = time.perf_counter()
            t_an += t1 - t0
            t_mj += t2 - t1
            cm[(an, mj)] += 1
        n = len(scenes)
        total += n
        agree += cm[(True, True)] + cm[(False, False)]
        print(
            f"{name:<22}{n:>5}{cm[(True, True)]:>13}{cm[(False, False)]:>10}"
            f"{cm[(True, False)]:>15}{cm[(False, True)]:>13}"
        )
    print(f"\nagreement: {agree}/{total} = {agree / total:.4f}")
    print(
        f"analytic check: {1000 * t_an / total:.2f} ms/scene; MuJoCo 1.5 s settle: "
        f"{1000 * t_mj / total:.1f} ms/scene; ratio MuJoCo/analytic = {t_mj / t_an:.0f}x"
    )


if __name__ == "__main__":
    main()
