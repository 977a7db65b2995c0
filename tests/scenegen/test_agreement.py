"""The analytic steadiness check agrees with MuJoCo on sampled and on deliberately unstable scenes."""

import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from scenegen import Ball, Box, Scene, SceneObject  # noqa: E402
from scenegen.physics import settle  # noqa: E402
from scenegen.samplers import sample_scenes  # noqa: E402
from scenegen.samplers.upright import lean_pose  # noqa: E402
from scenegen.stability import check_steady  # noqa: E402
from scenegen.transforms import quat_from_axis_angle  # noqa: E402

pytestmark = pytest.mark.physics


def _box(name, ext, pos, yaw=0.0):
    q = quat_from_axis_angle([0.0, 0.0, 1.0], yaw)
    return SceneObject(name, Box(tuple(float(e) for e in ext)), np.asarray(pos, float), q)


def unstable_scenes(rng, n):
    """Scenes that must not be steady: overhangs, boxes on balls, floating, falling leans."""
    out = []
    for i in range(n):
        kind = i % 5
        if kind == 0:  # overhang: the top box's centre 1-2.5 cm beyond the lower box's edge
            lo = rng.uniform(0.04, 0.08, 3)
            hi = rng.uniform(0.04, 0.08, 3)
            off = 0.5 * lo[0] + rng.uniform(0.01, 0.025)
            a = _box("b1", lo, [0, 0, lo[2] / 2])
            b = _box("b2", hi, [off, rng.uniform(-0.01, 0.01), lo[2] + hi[2] / 2])
            out.append(Scene((a, b)))
        elif kind == 1:  # a box on a ball, off centre by 5-10 mm
            r = rng.uniform(0.025, 0.04)
            e = rng.uniform(0.04, 0.08, 3)
            s = SceneObject("s1", Ball(r), np.array([0, 0, r]))
            b = _box("b1", e, [rng.uniform(0.005, 0.01), 0, 2 * r + e[2] / 2])
            out.append(Scene((s, b)))
        elif kind == 2:  # floating 2-4 cm above the table
            e = rng.uniform(0.04, 0.08, 3)
            out.append(Scene((_box("b1", e, [0, 0, e[2] / 2 + rng.uniform(0.02, 0.04)]),)))
        elif kind == 3:  # a three-box tower whose combined centre lies beyond the bottom edge
            e = 0.06
            d = rng.uniform(0.022, 0.028)
            boxes = [_box(f"b{k + 1}", [e, e, e], [k * d, 0, e / 2 + k * e]) for k in range(3)]
            out.append(Scene(tuple(boxes)))
        else:  # a thick box tilted 5 degrees short of leaning: it falls back onto its face
            length = float(rng.uniform(0.14, 0.2))
            box = Box((0.05, 0.04, length))
            tilt = math.atan(0.05 / length) - math.radians(5.0)  # centre of mass behind the pivot
            pos, q, wall_x = lean_pose(box, tilt, 1)
            wall = _box("b2", [0.1, 0.12, 0.25], [wall_x + 0.05, 0, 0.125])
            out.append(Scene((SceneObject("b1", box, pos, q), wall)))
    return out


def test_analytic_and_mujoco_agree_on_99_percent():
    scenes = []
    for task in ("upright", "on", "close", "inside", "cleanup"):
        scenes += list(sample_scenes(task, 50, seed=7))
    scenes += unstable_scenes(np.random.default_rng(0), 100)
    agree = 0
    disagreements = []
    for k, s in enumerate(scenes):
        analytic = check_steady(s).steady
        physics = settle(s, duration=1.5).steady(0.01, math.radians(5))
        if analytic == physics:
            agree += 1
        else:
            disagreements.append((k, analytic, physics, str(check_steady(s))))
    rate = agree / len(scenes)
    assert len(scenes) == 350
    assert rate >= 0.99, f"agreement {rate:.3f}; disagreements: {disagreements[:5]}"
    # the unstable scenes really are unstable for the analytic check
    assert sum(not check_steady(s).steady for s in scenes[250:]) >= 99
