"""Tests of scenegen.settle: the drop and fall rules, free spots and the optional MuJoCo settle."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose

from scenegen.errors import ScenegenError, SettleError
from scenegen.physics import mujoco_available
from scenegen.poses import pose_matrix, with_pose
from scenegen.samplers import sample_scenes
from scenegen.scene import Scene, SceneObject, Table
from scenegen.settle import (
    SettleConfig,
    SettleOutcome,
    drop,
    flattened,
    nearest_free_spot,
    settle_scene,
)
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.stability import check_steady
from scenegen.transforms import quat_from_axis_angle, quat_to_matrix
from tests.scenegen.blocks import assert_clean, box, pose_at, tower

ANALYTIC = SettleConfig(method="analytic")


def release(scene: Scene, name: str, pose: np.ndarray, config: SettleConfig = ANALYTIC):
    """Put ``name`` at ``pose`` and settle: what a noise-free robot release does."""
    return settle_scene(scene.with_object(with_pose(scene[name], pose)), name, config)


# ------------------------------------------------------------------------------- config
def test_config_is_validated_and_keyword_only():
    with pytest.raises(ValueError, match="method"):
        SettleConfig(method="bullet")
    with pytest.raises(ValueError, match="grid"):
        SettleConfig(grid=0.0)
    with pytest.raises(ValueError, match="max_lift"):
        SettleConfig(max_lift=-1.0)
    with pytest.raises(TypeError):
        SettleConfig("analytic")  # type: ignore[misc]
    with pytest.raises(TypeError):
        SettleOutcome("analytic", True, (), ())  # type: ignore[misc]


def test_unknown_released_name_is_an_error():
    s = Scene((box("b1", (0.05, 0.05, 0.05), (0.0, 0.0)),))
    with pytest.raises(ValueError, match="released"):
        settle_scene(s, "zz", ANALYTIC)


def test_a_steady_scene_is_kept_exactly():
    s, _, _ = tower()
    out, outcome = settle_scene(s, "A", ANALYTIC)
    assert out is s
    assert outcome == SettleOutcome(method="analytic", steady_on_release=True, moved=(), events=())


# ------------------------------------------------------------------------------- rules
def test_settle_drops_a_floating_object_onto_what_is_below():
    base = box("B", (0.08, 0.08, 0.06), (0.0, 0.0))
    a = box("A", (0.05, 0.05, 0.05), (0.3, 0.0))
    s = Scene((base, a))
    out, outcome = release(s, "A", pose_at(a, (0.01, 0.0), 0.10))  # 4 cm above B's top
    assert_clean(out)
    assert_allclose(out["A"].bottom_z(), 0.06, atol=1e-12)
    assert_allclose(out["A"].position[:2], [0.01, 0.0], atol=1e-12)
    assert check_steady(out).supports["A"] == ("B",)
    assert outcome.moved == ("A",) and "dropped" in outcome.events[0]
    out, _ = release(s, "A", pose_at(a, (0.3, 0.2), 0.03))  # above the bare table
    assert_allclose(out["A"].bottom_z(), 0.0, atol=1e-12)
    assert_clean(out)


def test_drop_finds_the_highest_free_surface_or_none():
    base = box("B", (0.08, 0.08, 0.06), (0.0, 0.0))
    a = box("A", (0.05, 0.05, 0.05), (0.0, 0.0), bottom=0.1)
    s = Scene((base, a))
    out = drop(s, "A", 5e-3)
    assert out is not None
    assert_allclose(out["A"].bottom_z(), 0.06, atol=1e-12)
    assert out["B"] == base
    sunk = Scene((base, box("A", (0.05, 0.05, 0.05), (0.0, 0.0), bottom=0.05)))  # 1 cm into B
    assert drop(sunk, "A", 5e-3) is None  # would need a lift of more than 5 mm
    lifted = drop(sunk, "A", 0.02)
    assert lifted is not None
    assert_allclose(lifted["A"].bottom_z(), 0.06, atol=1e-12)


def test_settle_topples_an_overhanging_object_to_a_free_table_spot():
    base = box("B", (0.06, 0.06, 0.06), (0.0, 0.0))
    a = box("A", (0.05, 0.05, 0.05), (0.3, 0.0))
    s = Scene((base, a))
    out, outcome = release(s, "A", pose_at(a, (0.045, 0.0), 0.06))  # 15 mm beyond B's edge
    assert_clean(out)
    assert out["A"].bottom_z() == pytest.approx(0.0, abs=1e-12)
    assert np.linalg.norm(out["A"].position[:2] - [0.045, 0.0]) < 0.06  # fell next to B
    assert out["B"] == base and outcome.moved == ("A",)
    assert any("fell" in e for e in outcome.events)


def test_settle_pushes_a_penetrating_object_aside():
    c = box("C", (0.06, 0.06, 0.06), (0.0, 0.0))
    a = box("A", (0.05, 0.05, 0.05), (0.3, 0.0))
    s = Scene((c, a))
    out, _ = release(s, "A", pose_at(a, (0.05, 0.0), 0.0))  # 5 mm into C
    assert_clean(out)
    assert out["C"] == c
    assert np.linalg.norm(out["A"].position[:2] - [0.05, 0.0]) < 0.02


def test_settle_object_on_a_ball_falls_and_what_loses_its_support_drops():
    ball = SceneObject("s1", Ball(0.03), np.array([0.0, 0.0, 0.03]))
    a = box("A", (0.05, 0.05, 0.05), (0.3, 0.0))
    out, _ = release(Scene((ball, a)), "A", pose_at(a, (0.0, 0.0), 0.06))
    assert_clean(out)
    assert out["A"].bottom_z() == pytest.approx(0.0, abs=1e-12)
    # removing a support from under a stack: what it carried drops onto the table
    s, _, bottom = tower()
    out, outcome = release(s, "B", pose_at(bottom, (0.3, 0.2), 0.0))
    assert_clean(out)
    assert out["A"].bottom_z() == pytest.approx(0.0, abs=1e-12)
    assert outcome.moved == ("A",)  # B stays where it was released


def test_settle_never_leaves_floating_or_penetrating_objects():
    g = np.random.default_rng(11)
    for k in range(25):
        scene = next(sample_scenes("on", 1, seed=k))
        name = scene.names[int(g.integers(len(scene)))]
        o = scene[name]
        q = quat_to_matrix(quat_from_axis_angle(g.normal(size=3), g.uniform(0, math.pi)))
        pose = np.eye(4)
        pose[:3, :3] = q if k % 2 else pose_matrix(o)[:3, :3]  # half tilted at random
        pose[:3, 3] = [*g.uniform(-0.35, 0.35, size=2), g.uniform(0.0, 0.2)]
        out, _ = release(scene, name, pose)
        assert_clean(out)
        assert set(out.names) == set(scene.names)


def test_no_free_spot_left_is_a_settle_error():
    table = Table((0.12, 0.12))
    wide = box("W", (0.11, 0.11, 0.02), (0.0, 0.0))
    a = box("A", (0.05, 0.05, 0.05), (0.0, 0.0), bottom=0.02)
    # A's centre is beyond W's edge: it must fall, and the table has no room beside W
    s = Scene((wide, a.moved(np.array([0.07, 0.0, 0.045]))), table)
    with pytest.raises(SettleError, match="no free spot") as info:
        settle_scene(s, "A", ANALYTIC)
    assert isinstance(info.value, ScenegenError) and isinstance(info.value, RuntimeError)


# ------------------------------------------------------------------------------- geometry
def test_flattened_turns_by_the_smallest_rotation_onto_a_face():
    tilt = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.radians(20.0))
    b = SceneObject("b", Box((0.04, 0.05, 0.06)), np.array([0.0, 0.0, 0.1]), tilt)
    f = flattened(b)
    assert_allclose(f.rotation, np.eye(3), atol=1e-12)
    assert_allclose(f.position, b.position)
    lying = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), math.radians(80.0))
    c = flattened(SceneObject("c", Cylinder(0.02, 0.1), np.zeros(3), lying))
    assert abs(c.rotation[2, 2]) < 1e-12  # axis horizontal
    ball = SceneObject("s", Ball(0.03), np.zeros(3), tilt)
    assert flattened(ball) is ball
    tray = flattened(SceneObject("t", Tray((0.3, 0.2, 0.05), 0.01), np.zeros(3), tilt))
    assert_allclose(tray.rotation[:, 2], [0.0, 0.0, 1.0], atol=1e-12)


def test_nearest_free_spot_keeps_clear_and_is_nearest():
    c = box("C", (0.1, 0.1, 0.06), (0.0, 0.0))
    a = box("A", (0.05, 0.05, 0.05), (0.3, 0.0))
    s = Scene((c, a))
    spot = nearest_free_spot(s, a, np.zeros(2), 0.01, 0.01, 5e-3)
    assert spot is not None
    gap = np.max(np.abs(spot.position[:2]) - 0.05 - 0.025)
    assert 0.01 - 1e-12 <= gap < 0.01 + 5e-3  # clear of C by the clearance, on the grid
    assert spot.bottom_z() == pytest.approx(0.0, abs=1e-15)
    avoid = [(np.array([-0.6, -0.4]), np.array([0.6, 0.4]))]  # the whole table
    assert nearest_free_spot(s, a, np.zeros(2), 0.0, 0.01, 5e-3, avoid) is None
    huge = box("H", (2.0, 0.05, 0.05), (0.0, 0.0))
    assert nearest_free_spot(s, huge, np.zeros(2), 0.0, 0.01, 5e-3) is None


# ------------------------------------------------------------------------------- MuJoCo
@pytest.mark.physics
def test_settle_with_mujoco_uses_the_simulated_poses():
    pytest.importorskip("mujoco")
    mj = SettleConfig(method="mujoco")
    base = box("B", (0.08, 0.08, 0.06), (0.0, 0.0))
    a = box("A", (0.05, 0.05, 0.05), (0.3, 0.0))
    s = Scene((base, a))
    steady_pose = pose_at(a, (0.2, 0.1), 0.0)
    out, outcome = release(s, "A", steady_pose, mj)  # steady as released: poses kept exactly
    assert outcome.method == "mujoco" and outcome.moved == ()
    assert_allclose(pose_matrix(out["A"]), steady_pose, atol=1e-15, rtol=0)
    out, outcome = release(s, "A", pose_at(a, (0.01, 0.0), 0.09), mj)  # 3 cm above B
    assert outcome.method == "mujoco" and "A" in outcome.moved
    assert_clean(out)
    assert out["A"].bottom_z() == pytest.approx(0.06, abs=1e-3)
    out, _ = release(s, "A", pose_at(a, (0.05, 0.0), 0.06), mj)  # overhangs by 1 cm: tips
    assert_clean(out)


def test_auto_settle_without_mujoco_is_analytic_and_mujoco_method_says_how_to_install(
    monkeypatch,
):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # makes `import mujoco` fail
    assert not mujoco_available()
    s = Scene((box("A", (0.05, 0.05, 0.05), (0.0, 0.0), bottom=0.02),))
    out, outcome = settle_scene(s, "A", SettleConfig(method="auto"))
    assert outcome.method == "analytic" and outcome.moved == ("A",)
    assert_clean(out)
    with pytest.raises(ImportError, match="physics"):
        settle_scene(s, "A", SettleConfig(method="mujoco"))
