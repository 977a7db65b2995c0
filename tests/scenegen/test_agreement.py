"""The analytic steadiness check agrees with MuJoCo on sampled and deliberately unstable scenes."""

import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from scenegen.physics import settle
from scenegen.samplers import sample_scenes
from scenegen.samplers.unstable import UNSTABLE_KINDS, sample_unstable
from scenegen.stability import check_steady

pytestmark = pytest.mark.physics


def test_analytic_and_mujoco_agree_on_99_percent():
    scenes = []
    for task in ("upright", "on", "close", "inside", "cleanup"):
        scenes += list(sample_scenes(task, 50, seed=7))
    rng = np.random.default_rng(0)
    scenes += [sample_unstable(rng, UNSTABLE_KINDS[i % 5]) for i in range(100)]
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
