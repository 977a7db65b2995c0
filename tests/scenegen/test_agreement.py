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

TASKS = ("upright", "on", "close", "inside", "cleanup")


def _agreement(per_task: int, unstable: int) -> tuple[float, list, list]:
    scenes = []
    for task in TASKS:
        scenes += list(sample_scenes(task, per_task, seed=7))
    rng = np.random.default_rng(0)
    scenes += [sample_unstable(rng, UNSTABLE_KINDS[i % 5]) for i in range(unstable)]
    agree = 0
    disagreements = []
    for k, s in enumerate(scenes):
        analytic = check_steady(s).steady
        physics = settle(s, duration=1.5).steady(0.01, math.radians(5))
        if analytic == physics:
            agree += 1
        else:
            disagreements.append((k, analytic, physics, str(check_steady(s))))
    return agree / len(scenes), disagreements, scenes


def test_analytic_and_mujoco_agree_on_a_few_scenes_of_every_kind():
    rate, disagreements, scenes = _agreement(6, 10)
    assert len(scenes) == 40
    assert rate >= 0.97, f"agreement {rate:.3f}; disagreements: {disagreements[:5]}"
    assert all(not check_steady(s).steady for s in scenes[30:])


@pytest.mark.slow
def test_analytic_and_mujoco_agree_on_99_percent():
    rate, disagreements, scenes = _agreement(50, 100)
    assert len(scenes) == 350
    assert rate >= 0.99, f"agreement {rate:.3f}; disagreements: {disagreements[:5]}"
    # the unstable scenes really are unstable for the analytic check
    assert sum(not check_steady(s).steady for s in scenes[250:]) >= 99
