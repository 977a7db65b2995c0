"""Time of the analytic steadiness check on a six-object scene (was a timed unit test).

The scene of ``tests/scenegen/test_stability.py::test_six_object_scene_is_steady``: a stack of a
cube, a box and a standing cylinder, a tray with a ball in it and a lying cylinder. The check is
run ``--repeats`` times per round after a warm-up, with the garbage collector off; the median of
the best of ``--rounds`` rounds is printed with its ratio to the budget of 5 ms per check that
the test suite used to assert (a ratio below 1 is within the budget).

Run::

    python benchmarks/check_steady_six_objects.py
    python benchmarks/check_steady_six_objects.py --rounds 5 --repeats 200
"""

from __future__ import annotations

import argparse
import gc
import math
import platform
import statistics
import time

import numpy as np

from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.stability import check_steady
from scenegen.transforms import quat_from_axis_angle

BUDGET = 5e-3
"""Seconds per check that the old timed test allowed."""


def six_object_scene() -> Scene:
    lying = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.pi / 2)
    tray = Tray((0.3, 0.2, 0.06), 0.01)
    return Scene(
        (
            SceneObject("a", Box((0.1, 0.1, 0.1)), np.array([0.0, 0.0, 0.05])),
            SceneObject("b", Box((0.08, 0.08, 0.08)), np.array([0.0, 0.0, 0.14])),
            SceneObject("c", Cylinder(0.025, 0.08), np.array([0.0, 0.0, 0.22])),
            SceneObject("tr", tray, np.array([-0.3, 0.0, 0.03])),
            SceneObject("s", Ball(0.02), np.array([-0.3, 0.0, 0.03])),
            SceneObject("l", Cylinder(0.03, 0.12), np.array([0.1, 0.0, 0.03]), lying),
        )
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=50)
    a = ap.parse_args()
    scene = six_object_scene()
    report = check_steady(scene)
    if not report.steady:
        raise SystemExit(f"the benchmark scene is not steady: {report}")
    for _ in range(5):  # warm-up
        check_steady(scene)
    medians = []
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for _ in range(a.rounds):
            ts = []
            for _ in range(a.repeats):
                t0 = time.perf_counter()
                check_steady(scene)
                ts.append(time.perf_counter() - t0)
            medians.append(statistics.median(ts))
    finally:
        if gc_was:
            gc.enable()
    best = min(medians)
    print(f"python {platform.python_version()} on {platform.machine()}")
    print(f"check_steady, {len(scene)} objects: median {1e3 * best:.3f} ms (best of {a.rounds})")
    print(f"rounds (ms): {', '.join(f'{1e3 * m:.3f}' for m in medians)}")
    print(f"ratio to the {1e3 * BUDGET:.0f} ms budget: {best / BUDGET:.2f}")


if __name__ == "__main__":
    main()
