"""Tests of kinematics.build: the build sequencing.

The sequencing tests use a fake planner whose plans always succeed and release the object
exactly at the asked pose, so they do not depend on the real planner (that is
tests/kinematics/test_build_planner.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from kinematics.build import BuildConfig, build
from kinematics.execution import NoiseModel
from kinematics.planning import PlannerConfig
from kinematics.planning.goals import UnreachableGoalError
from scenegen.collision import penetrations
from scenegen.oracles import on
from scenegen.poses import pose_error
from scenegen.samplers import sample_scenes
from scenegen.scene import Scene
from scenegen.shapes import Box
from scenegen.stability import check_steady
from tests.kinematics.test_execution import ANALYTIC, FakePlan
from tests.scenegen.blocks import assert_clean, box, pose_at, tower

CFG = BuildConfig(settle=ANALYTIC)
ROBOT = object()  # the fake planner only checks that it is passed through


class FakePlanner:
    """Succeeds (releasing exactly at the target) except for the names in ``fail``."""

    def __init__(self, fail: tuple[str, ...] = ()) -> None:
        self.fail = fail
        self.calls: list[tuple[str, np.ndarray, Scene]] = []

    def __call__(self, robot, scene, obj, target_pose, q_start=None, config=None):
        assert robot is ROBOT
        self.calls.append((obj, np.array(target_pose), scene))
        if obj in self.fail:
            return FakePlan(np.array(target_pose), success=False, reason="unreachable")
        return FakePlan(np.array(target_pose))


def sampled_pair(seed: int) -> tuple[Scene, Scene]:
    start = next(sample_scenes("on", 1, seed=seed))
    target = next(sample_scenes("on", 1, seed=1000 + seed, objects=start.objects))
    return start, target


def ops(result) -> list[tuple[str, str]]:
    return [(op.object, op.purpose) for op in result.operations]


# ------------------------------------------------------------------------------- build
def test_build_config_validation():
    with pytest.raises(ValueError, match="max_attempts"):
        BuildConfig(max_attempts=0)
    with pytest.raises(ValueError, match="nudge"):
        BuildConfig(nudge=-1.0)


def test_tower_is_unstacked_before_it_is_restacked():
    s, a, b = tower()  # A on B at the origin
    target = Scene((a.moved(np.array([0.2, 0.1, 0.025])), b.moved(np.array([0.2, 0.1, 0.08]))))
    planner = FakePlanner()
    r = build(ROBOT, s, target, planner, NoiseModel.none(), config=CFG)
    assert ops(r) == [("A", "place"), ("B", "place")]
    assert r.success and r.failed_operations == 0 and r.unbuilt == ()
    assert planner.calls[1][2]["A"] == r.built["A"]  # B was planned with A already in place
    for n in ("A", "B"):
        assert_array_equal(r.built[n].position, target[n].position)
    assert check_steady(r.built).supports["B"] == ("A",)


def test_tower_inverted_in_place_parks_both_then_rebuilds():
    s, a, b = tower()
    target = Scene((a.moved(np.array([0.0, 0.0, 0.025])), b.moved(np.array([0.0, 0.0, 0.08]))))
    r = build(ROBOT, s, target, FakePlanner(), NoiseModel.none(), config=CFG)
    assert ops(r) == [("A", "park"), ("B", "park"), ("A", "place"), ("B", "place")]
    assert r.success
    for op in r.operations[:2]:  # parked clear of the goal footprints (B's: 7 x 7 cm)
        half = s[op.object].world_half_extents()[:2]
        gap = np.max(np.abs(op.target_pose[:2, 3]) - half - 0.035)
        assert gap >= CFG.park_clearance - 1e-9
    for n in ("A", "B"):
        assert pose_error(r.built[n], target[n]) == pytest.approx((0.0, 0.0), abs=1e-9)


def test_blocker_with_a_free_target_moves_first():
    a = box("A", (0.05, 0.05, 0.05), (-0.2, 0.0))
    c = box("C", (0.06, 0.06, 0.06), (0.1, 0.0))  # sits where A must go
    s = Scene((a, c))
    target = Scene((a.moved(np.array([0.1, 0.0, 0.025])), c.moved(np.array([0.1, 0.2, 0.03]))))
    r = build(ROBOT, s, target, FakePlanner(), NoiseModel.none(), config=CFG)
    assert ops(r) == [("C", "place"), ("A", "place")]
    assert r.success


def test_objects_trading_places_park_one_blocker():
    a = box("A", (0.05, 0.05, 0.05), (-0.1, 0.0))
    c = box("C", (0.06, 0.06, 0.06), (0.1, 0.0))
    s = Scene((a, c))
    target = Scene((a.moved(np.array([0.1, 0.0, 0.025])), c.moved(np.array([-0.1, 0.0, 0.03]))))
    r = build(ROBOT, s, target, FakePlanner(), NoiseModel.none(), config=CFG)
    purposes = [p for _, p in ops(r)]
    assert purposes == ["park", "place", "place"]
    parked = r.operations[0]
    assert ops(r)[2][0] == parked.object  # the parked one comes back last
    assert r.success and r.unbuilt == ()
    assert_clean(r.built)


def test_objects_already_in_place_are_not_moved():
    a = box("A", (0.05, 0.05, 0.05), (-0.1, 0.0))
    c = box("C", (0.06, 0.06, 0.06), (0.1, 0.0))
    s = Scene((a, c))
    target = Scene((a, c.moved(np.array([0.1, 0.2, 0.03]))))
    r = build(ROBOT, s, target, FakePlanner(), NoiseModel(), config=CFG)
    assert [o for o, _ in ops(r)] == ["C"] or r.operations[0].grasp_failed
    assert r.built["A"] == a


@pytest.mark.parametrize("seed", [0, 2, 3])
def test_none_noise_reproduces_the_sampled_target(seed):
    start, target = sampled_pair(seed)
    r = build(ROBOT, start, target, FakePlanner(), NoiseModel.none(), config=CFG)
    assert r.success and r.failed_operations == 0
    for n in target.names:
        assert_array_equal(r.built[n].position, target[n].position)
        assert pose_error(r.built[n], target[n])[1] < 1e-7
    assert r.sensed == r.built
    literal = BuildConfig(symmetric=False, settle=ANALYTIC)
    r = build(ROBOT, start, target, FakePlanner(), NoiseModel.none(), config=literal)
    for n in target.names:
        assert_allclose(r.built[n].rotation, target[n].rotation, atol=1e-12, rtol=0)


def test_noisy_build_is_steady_close_to_the_target_and_stacks_follow_their_support():
    s, a, b = tower()
    target = Scene((a.moved(np.array([0.2, 0.1, 0.025])), b.moved(np.array([0.2, 0.1, 0.08]))))
    noise = NoiseModel(place_sigma_xy=0.004, grasp_failure=0.0)
    for seed in range(8):
        r = build(ROBOT, s, target, FakePlanner(), noise, np.random.default_rng(seed), config=CFG)
        assert r.success
        assert_clean(r.built)
        assert on(r.built, "B", "A")
        for op in r.operations:
            assert op.planned_error < 0.03 and op.target_error < 0.03
        assert r.sensed != r.built


def test_build_is_deterministic_under_a_seed():
    start, target = sampled_pair(4)
    noise = NoiseModel(grasp_failure=0.2)

    def run(seed):
        return build(
            ROBOT, start, target, FakePlanner(), noise, np.random.default_rng(seed), config=CFG
        )

    r1, r2, r3 = run(1), run(1), run(2)
    assert r1.built == r2.built and r1.sensed == r2.sensed
    assert ops(r1) == ops(r2)
    assert [op.grasp_failed for op in r1.operations] == [op.grasp_failed for op in r2.operations]
    assert r3.sensed != r1.sensed


def test_grasp_failures_are_retried_and_counted():
    s, a, b = tower()
    target = Scene((a.moved(np.array([0.2, 0.1, 0.025])), b.moved(np.array([0.2, 0.1, 0.08]))))
    noise = NoiseModel(place_sigma_xy=0.0, place_sigma_yaw=0.0, grasp_failure=0.5)
    cfg = BuildConfig(max_attempts=10, settle=ANALYTIC)
    r = build(ROBOT, s, target, FakePlanner(), noise, np.random.default_rng(3), config=cfg)
    grasp_failures = sum(op.grasp_failed for op in r.operations)
    assert grasp_failures > 0
    assert r.failed_operations == grasp_failures
    assert r.success
    assert ops(r)[-1] == ("B", "place")


def test_failed_plans_are_retried_then_skipped():
    s, a, b = tower()
    target = Scene((a.moved(np.array([0.2, 0.1, 0.025])), b.moved(np.array([0.2, 0.1, 0.08]))))
    cfg = BuildConfig(max_attempts=2, settle=ANALYTIC)
    r = build(ROBOT, s, target, FakePlanner(fail=("A",)), NoiseModel.none(), config=cfg)
    assert ops(r) == [("A", "place"), ("A", "place")]  # B waits under A, never moved
    assert not r.success and r.failed_operations == 2
    assert r.given_up == ("A",) and set(r.unbuilt) == {"A", "B"}
    assert all(not op.plan_success and op.plan_reason == "unreachable" for op in r.operations)
    assert r.built == s
    r = build(ROBOT, s, target, FakePlanner(), NoiseModel.none(), max_operations=1, config=cfg)
    assert len(r.operations) == 1 and not r.success


def test_retries_give_the_planner_new_seeds():
    s, a, b = tower()
    target = Scene((a.moved(np.array([0.2, 0.1, 0.025])), b.moved(np.array([0.2, 0.1, 0.08]))))
    seeds: list[int] = []

    def planner(robot, scene, obj, target_pose, config=None):
        seeds.append(config.generator)
        return FakePlan(np.array(target_pose), success=False, reason="unreachable")

    cfg = BuildConfig(max_attempts=3, settle=ANALYTIC)
    build(ROBOT, s, target, planner, NoiseModel.none(), config=cfg, planner_config=PlannerConfig())
    assert len(seeds) == 3 and len(set(seeds)) == 3 and seeds[0] == PlannerConfig().generator


def test_a_goal_overlapped_by_a_noisy_placement_is_nudged_clear():
    a = box("A", (0.05, 0.05, 0.05), (0.0, 0.0))
    b = box("B", (0.05, 0.05, 0.05), (0.3, 0.0))
    s = Scene((a, b))
    # B's goal overlaps A (already placed, off by noise) by 3 mm sideways
    goal = pose_at(b, (0.047, 0.0), 0.0)
    planner = FakePlanner()
    r = build(
        ROBOT, s, Scene((a, b.moved(goal[:3, 3].copy()))), planner, NoiseModel.none(), config=CFG
    )
    asked = planner.calls[0][1]
    assert asked[0, 3] >= 0.05 + 1e-3 - 1e-9  # pushed out of A along +x
    assert_allclose(asked[1:3, 3], goal[1:3, 3], atol=1e-12)
    assert not penetrations(r.built)
    # an overlap larger than BuildConfig.nudge is a goal inside another object: refused
    # with a one-line reason before any motion (the planner is never asked)
    planner = FakePlanner()
    deep = pose_at(b, (0.03, 0.0), 0.0)
    cfg = BuildConfig(nudge=0.01, settle=ANALYTIC, max_attempts=1)
    with pytest.raises(UnreachableGoalError, match=r"^goal of B is inside A \(overlap 20\.0 mm\)$"):
        build(
            ROBOT,
            s,
            Scene((a, b.moved(deep[:3, 3].copy()))),
            planner,
            NoiseModel.none(),
            config=cfg,
        )
    assert planner.calls == []


def test_build_bad_input_names_the_argument():
    s, a, b = tower()
    other = Scene((a, dataclasses.replace(b, name="Z")))
    with pytest.raises(ValueError, match=r"target_scene.*missing \['B'\].*unknown \['Z'\]"):
        build(ROBOT, s, other, FakePlanner())
    bigger = Scene((a, dataclasses.replace(b, shape=Box((0.1, 0.1, 0.06)))))
    with pytest.raises(ValueError, match="target_scene: object 'B' has shape"):
        build(ROBOT, s, bigger, FakePlanner())
    with pytest.raises(TypeError, match="target_scene"):
        build(ROBOT, s, [a, b], FakePlanner())
    with pytest.raises(ValueError, match="max_operations"):
        build(ROBOT, s, s, FakePlanner(), max_operations=-1)
    with pytest.raises(TypeError, match="rng"):
        build(ROBOT, s, s, FakePlanner(), rng=3)
    r = build(ROBOT, s, s, FakePlanner(), config=CFG)  # nothing to do
    assert r.operations == () and r.success and r.built == s


def test_a_regrasp_plan_runs_as_a_regrasp_then_the_goal_is_placed():
    """A plan with an intermediate placement moves the object there first ("regrasp"); the
    next operation, planned from where it landed, places it at the goal."""
    import math

    from kinematics.planning.hint import face_turn
    from kinematics.planning.regrasp import RegraspPlan, intermediate_rotation
    from scenegen.transforms import quat_from_axis_angle

    a = box("A", (0.05, 0.06, 0.08), (0.0, 0.0))
    turned = a.moved(
        np.array([0.2, 0.1, 0.03]), quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.pi / 2)
    )
    spot = np.eye(4)
    calls = []

    def planner(robot, scene, obj, target_pose, config=None):
        calls.append(np.array(target_pose))
        now = scene[obj]
        if face_turn(now, target_pose[:3, :3]) > 0.3:  # a face change: through a spot
            spot[:3, :3] = intermediate_rotation(now, target_pose[:3, :3])
            spot[:3, 3] = [0.0, 0.0, 0.03]
            step = FakePlan(spot.copy())
            return RegraspPlan(
                success=True, reason="", steps=(step,), intermediate=spot.copy(), seconds=0.0
            )
        return FakePlan(np.array(target_pose))

    r = build(ROBOT, Scene((a,)), Scene((turned,)), planner, NoiseModel.none(), config=CFG)
    assert [op.purpose for op in r.operations] == ["regrasp", "place"]
    assert r.success and r.failed_operations == 0
    assert_allclose(r.operations[0].target_pose, spot, atol=1e-12)
    assert isinstance(r.operations[0].plan, FakePlan)  # the executed step is kept
    d, ang = pose_error(r.built["A"], turned)
    assert d < 1e-9 and ang < 1e-6
