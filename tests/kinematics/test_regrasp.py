"""Regrasping through an intermediate placement: the turn it makes, and a real regrasp."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from kinematics.planning.hint import face_turn
from kinematics.planning.regrasp import intermediate_rotation, plan_regrasp
from kinematics.robot import Robot
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball, Box, Cylinder
from scenegen.transforms import quat_from_axis_angle, quat_to_matrix


def _rot(axis: tuple[float, float, float], angle: float) -> np.ndarray:
    return quat_to_matrix(quat_from_axis_angle(np.asarray(axis, dtype=float), angle))


@pytest.mark.parametrize("yaw", [0.0, 0.7, 2.5])
def test_face_turn_and_the_intermediate_orientation(yaw: float) -> None:
    box = SceneObject(
        "b",
        Box((0.04, 0.06, 0.08)),
        np.array([0.1, 0.0, 0.04]),
        quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), 0.3),
    )
    target = _rot((0, 0, 1), yaw) @ _rot((1, 0, 0), math.pi / 2)  # onto another face
    assert face_turn(box, target) == pytest.approx(math.pi / 2, abs=1e-12)
    assert face_turn(box, _rot((0, 0, 1), yaw)) == pytest.approx(0.0, abs=1e-7)
    r = intermediate_rotation(box, target)
    assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    # the axis that is up at the target is up at the intermediate placement ...
    assert_allclose(r.T @ [0, 0, 1.0], target.T @ [0, 0, 1.0], atol=1e-12)
    # ... so the target is a turn about the vertical away, and the turn there was horizontal
    rel = target @ r.T
    assert_allclose(rel[:, 2], [0, 0, 1.0], atol=1e-12)
    axis_angle = r @ box.rotation.T
    assert abs(0.5 * (np.trace(axis_angle) - 1.0)) < 1e-12  # a quarter turn (cos = 0)
    ball = SceneObject("s", Ball(0.03), np.array([0.0, 0.0, 0.03]))
    assert face_turn(ball, target) == 0.0


@pytest.mark.slow
def test_a_lying_cylinder_is_stood_up_with_validated_steps() -> None:
    robot = Robot.default()
    lying = SceneObject(
        "c",
        Cylinder(0.03, 0.12),
        np.array([0.05, 0.05, 0.03]),
        quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), math.pi / 2),
    )
    target = np.eye(4)
    target[:3, 3] = [0.18, 0.12, 0.06]
    plan = plan_regrasp(robot, Scene((lying,)), "c", target)
    assert plan.success, plan.reason
    for step in plan.steps:
        assert step.success
        assert all(v.ok for v in step.validation.values())
    end = plan.steps[-1].placed_pose
    assert_allclose(end[:3, 3], target[:3, 3], atol=5e-3)
    assert abs(end[2, 2]) > math.cos(0.05)  # standing
