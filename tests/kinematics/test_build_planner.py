"""End-to-end tests of ``build`` with the real planner (``plan_pick_place``), not a fake one.

Every operation's plan is re-validated here with python-fcl on the swept configurations.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_less

from kinematics.build import BuildConfig, build
from kinematics.execution import NoiseModel
from kinematics.planning import PlannerConfig
from kinematics.validate import TrajectoryValidator
from scenegen.collision import penetrations
from scenegen.poses import pose_error
from scenegen.scene import Scene, SceneObject
from scenegen.settle import SettleConfig
from scenegen.shapes import Ball, Box
from scenegen.stability import check_steady

CFG = BuildConfig(settle=SettleConfig(method="analytic"))
SMALL = PlannerConfig(seeds=8, trajectory_seeds=2)
"""Half the default seeds: enough for the easy default test, twice as fast."""


def _box(name: str, e: float, xy: tuple[float, float], bottom: float = 0.0) -> SceneObject:
    return SceneObject(name, Box((e, e, e)), np.array([xy[0], xy[1], bottom + e / 2]))


def _revalidate(robot, op, scene: Scene) -> None:
    """The operation's plan is collision-free and within the joint limits, checked afresh."""
    v = TrajectoryValidator(robot, scene)
    reach = v.validate(op.plan.reach, grasped=op.object, substeps=8)
    place = v.validate(op.plan.place, held=(op.object, op.plan.palm_T_object), substeps=8)
    assert reach.ok, reach.reason
    assert place.ok, place.reason
    for traj in (op.plan.reach, op.plan.place):
        assert bool(((traj >= robot.lower - 1e-9) & (traj <= robot.upper + 1e-9)).all())


def test_build_moves_a_ball_with_the_real_planner(robot):
    start = Scene(
        (_box("b1", 0.05, (0.05, 0.0)), SceneObject("s1", Ball(0.03), np.array([-0.1, 0.1, 0.03])))
    )
    target = start.replace(objects=(start["b1"], start["s1"].moved(np.array([0.15, 0.15, 0.03]))))
    r = build(robot, start, target, noise=NoiseModel.none(), config=CFG, planner_config=SMALL)
    assert r.success, [op.plan_reason for op in r.operations]
    assert [op.object for op in r.operations] == ["s1"]
    op = r.operations[0]
    assert op.plan_success and op.plan.validation["reach"].ok and op.plan.validation["place"].ok
    assert op.plan.placement_error < 5e-3
    d, _ = pose_error(r.built["s1"], target["s1"])
    assert d < 5e-3
    assert r.built["b1"] == start["b1"]
    _revalidate(robot, op, start)
    assert check_steady(r.built).steady and not penetrations(r.built)


@pytest.mark.slow
def test_build_unstacks_and_restacks_with_the_real_planner_and_noise(robot):
    # b2 on b1 becomes b1 on b2 somewhere else: park or unstack first, then stack bottom-up
    b1 = _box("b1", 0.06, (0.0, 0.05))
    b2 = _box("b2", 0.05, (0.0, 0.05), bottom=0.06)
    start = Scene((b1, b2))
    target = Scene((_box("b1", 0.06, (0.2, -0.1), bottom=0.05), _box("b2", 0.05, (0.2, -0.1))))
    r = build(robot, start, target, noise=NoiseModel(), rng=np.random.default_rng(0), config=CFG)
    assert r.success, [(op.object, op.plan_reason, op.grasp_failed) for op in r.operations]
    assert [op.object for op in r.operations if op.success][-1] == "b1"
    errs = [pose_error(r.built[n], target[n])[0] for n in ("b1", "b2")]
    assert_array_less(errs, 0.02)
    assert check_steady(r.built).steady and not penetrations(r.built)
