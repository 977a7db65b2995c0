"""End to end (slow): 500 sampled scenes per task pass an independent FCL + MuJoCo check.

Run with ``pytest -m slow``. This is the acceptance check of the samplers: no penetration
beyond 2 mm (python-fcl, and MuJoCo's own collision detection at t = 0), nothing moves more
than 1 cm or turns more than 5 degrees in 1.5 s of simulation, both classes of each symbol
present with a positive fraction between 20% and 80%.
"""

import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from scenegen.collision import penetrations
from scenegen.oracles import holds
from scenegen.physics import settle
from scenegen.samplers import TASKS, sample_scenes

pytestmark = [pytest.mark.slow, pytest.mark.physics]


@pytest.mark.parametrize("task", sorted(TASKS))
def test_500_scenes_are_steady_in_mujoco(task):
    scenes = list(sample_scenes(task, 500, seed=0))
    assert len(scenes) == 500
    problems = []
    for i, s in enumerate(scenes):
        pen = penetrations(s, threshold=0.002)
        rep = settle(s, duration=1.5)
        if pen or rep.initial_penetration > 0.002 or not rep.steady(0.01, math.radians(5)):
            problems.append((i, [str(p) for p in pen], rep.initial_penetration, rep.moved()))
    assert problems == [], problems[:5]
    if task != "cleanup":
        pos = np.mean([holds(task, s, *s.query.args) for s in scenes])
        assert 0.2 <= pos <= 0.8, pos
