"""Tests of kinematics.execution: noisy execution and perception.

Settling itself is tested in tests/scenegen/test_settle.py; building with these operations in
tests/kinematics/test_build.py.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from kinematics.execution import NoiseModel, execute, sense
from scenegen.poses import pose_matrix
from scenegen.samplers import sample_scenes
from scenegen.scene import Scene
from scenegen.settle import SettleConfig
from tests.scenegen.blocks import assert_clean, box, pose_at

ANALYTIC = SettleConfig(method="analytic")


# ------------------------------------------------------------------------------- helpers
@dataclasses.dataclass
class FakePlan:
    placed_pose: np.ndarray
    success: bool = True
    reason: str = ""
    seconds: float = 0.001


# ------------------------------------------------------------------------------- noise model
def test_noise_model_defaults_none_and_validation():
    n = NoiseModel()
    assert 0.003 <= n.place_sigma_xy <= 0.005
    assert 0.0 < n.grasp_failure < 0.1
    assert 0.002 <= n.sense_sigma_position <= 0.003
    z = NoiseModel.none()
    assert all(getattr(z, f.name) == 0.0 for f in dataclasses.fields(z))
    with pytest.raises(ValueError, match="place_sigma_xy"):
        NoiseModel(place_sigma_xy=-1.0)
    with pytest.raises(ValueError, match="grasp_failure"):
        NoiseModel(grasp_failure=1.5)
    with pytest.raises(ValueError, match="sense_sigma_rotation"):
        NoiseModel(sense_sigma_rotation=math.nan)


# ------------------------------------------------------------------------------- execute
def test_placement_noise_statistics():
    s = Scene((box("b1", (0.05, 0.04, 0.06), (-0.2, 0.0)),))
    noise = NoiseModel(place_sigma_xy=0.004, place_sigma_yaw=math.radians(3.0), grasp_failure=0.0)
    target = pose_at(s["b1"], (0.2, 0.1), 0.0, yaw=0.3)
    plan = FakePlan(target)
    g = np.random.default_rng(7)
    n = 600
    d = np.empty((n, 3))
    for i in range(n):
        out, rec = execute(s, plan, "b1", noise, g, settle=ANALYTIC)
        achieved = out["b1"]
        d[i, :2] = achieved.position[:2] - target[:2, 3]
        r = target[:3, :3].T @ achieved.rotation  # a pure yaw
        d[i, 2] = math.atan2(r[1, 0], r[0, 0])
        assert achieved.position[2] == target[2, 3]
        assert rec.settle is not None and rec.settle.moved == ()
        assert_allclose(rec.position_error, np.hypot(*d[i, :2]), atol=1e-12)
        assert_allclose(rec.control_noise, d[i], atol=1e-9)
    sigma = np.array([0.004, 0.004, math.radians(3.0)])
    assert_allclose(d.std(axis=0), sigma, rtol=0.1)  # std error of a std: 1/sqrt(2n) ~ 3%
    assert np.all(np.abs(d.mean(axis=0)) < 4 * sigma / math.sqrt(n))


def test_grasp_failure_rate_and_failed_grasp_leaves_the_object():
    s = Scene((box("b1", (0.05, 0.05, 0.05), (0.0, 0.0)),))
    plan = FakePlan(pose_at(s["b1"], (0.2, 0.0), 0.0))
    noise = NoiseModel(grasp_failure=0.2)
    g = np.random.default_rng(3)
    n = 600
    failed = 0
    for _ in range(n):
        out, rec = execute(s, plan, "b1", noise, g, settle=ANALYTIC)
        if rec.grasp_failed:
            failed += 1
            assert out is s and not rec.success and rec.released_pose is None
            assert_array_equal(rec.achieved_pose, pose_matrix(s["b1"]))
        else:
            assert_allclose(out["b1"].position[:2], [0.2, 0.0], atol=0.03)
    assert abs(failed / n - 0.2) < 4 * math.sqrt(0.2 * 0.8 / n)


def test_none_noise_execute_is_exact():
    s = Scene((box("b1", (0.05, 0.05, 0.05), (0.0, 0.0)),))
    target = pose_at(s["b1"], (0.1, -0.1), 0.0, yaw=0.4)
    out, rec = execute(s, FakePlan(target), "b1", NoiseModel.none(), np.random.default_rng(0))
    assert_allclose(pose_matrix(out["b1"]), target, atol=1e-15, rtol=0)
    assert rec.position_error == 0.0 and rec.rotation_error < 1e-7


def test_execute_bad_input_names_the_argument():
    s = Scene((box("b1", (0.05, 0.05, 0.05), (0.0, 0.0)),))
    ok = FakePlan(pose_at(s["b1"], (0.1, 0.0), 0.0))
    g = np.random.default_rng(0)
    with pytest.raises(ValueError, match="obj: no object named 'zz'"):
        execute(s, ok, "zz", NoiseModel(), g)
    with pytest.raises(ValueError, match="plan: a failed plan"):
        execute(s, FakePlan(ok.placed_pose, success=False, reason="x"), "b1", NoiseModel(), g)
    with pytest.raises(ValueError, match=r"plan\.placed_pose"):
        execute(s, FakePlan(np.eye(3)), "b1", NoiseModel(), g)
    with pytest.raises(TypeError, match="noise"):
        execute(s, ok, "b1", 0.01, g)
    with pytest.raises(TypeError, match="rng"):
        execute(s, ok, "b1", NoiseModel(), 0)


def test_execute_settles_what_it_releases():
    base = box("B", (0.08, 0.08, 0.06), (0.0, 0.0))
    a = box("A", (0.05, 0.05, 0.05), (0.3, 0.0))
    s = Scene((base, a))
    plan = FakePlan(pose_at(a, (0.01, 0.0), 0.10))  # 4 cm above B's top
    out, rec = execute(s, plan, "A", NoiseModel.none(), np.random.default_rng(0), settle=ANALYTIC)
    assert_clean(out)
    assert_allclose(out["A"].bottom_z(), 0.06, atol=1e-12)
    assert rec.settle is not None and rec.settle.moved == ("A",)
    assert_allclose(rec.released_pose, plan.placed_pose, atol=0, rtol=0)
    assert_allclose(rec.achieved_pose, pose_matrix(out["A"]), atol=0, rtol=0)
    assert rec.position_error == pytest.approx(0.04, abs=1e-12)


# ------------------------------------------------------------------------------- sense
def test_sensed_differs_from_built_by_the_perception_noise():
    scene = next(sample_scenes("on", 1, seed=2))
    noise = NoiseModel(sense_sigma_position=0.0025, sense_sigma_rotation=math.radians(1.5))
    g = np.random.default_rng(5)
    dp, ang = [], []
    for _ in range(300):
        seen = sense(scene, noise, g)
        assert seen.names == scene.names and seen.table == scene.table
        for a, b in zip(scene, seen, strict=True):
            dp.append(b.position - a.position)
            ang.append(math.acos(min(1.0, 0.5 * (np.trace(a.rotation.T @ b.rotation) - 1))))
    dp = np.array(dp)
    assert_allclose(dp.std(axis=0), 0.0025, rtol=0.1)
    # the angle of a rotation vector N(0, s^2 I_3) is Maxwell distributed: mean 2 s sqrt(2/pi)
    s = math.radians(1.5)
    assert_allclose(np.mean(ang), 2 * s * math.sqrt(2 / math.pi), rtol=0.1)
    assert sense(scene, NoiseModel.none(), g) == scene
