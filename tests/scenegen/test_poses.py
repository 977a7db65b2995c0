"""Tests of scenegen.poses: pose matrices and orientations up to a shape's symmetries."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from scenegen.poses import (
    equivalent_rotation,
    matrix_angle,
    pose_error,
    pose_matrix,
    rigid_inverse,
    symmetries,
    with_pose,
)
from scenegen.scene import SceneObject
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.transforms import quat_between, quat_from_axis_angle, quat_to_matrix


def yaw_q(angle: float) -> np.ndarray:
    return quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), angle)


def test_pose_matrix_with_pose_and_rigid_inverse_round_trip():
    g = np.random.default_rng(0)
    q = quat_from_axis_angle(g.normal(size=3), 0.7)
    b = SceneObject("b", Box((0.04, 0.05, 0.06)), g.normal(size=3), q)
    m = pose_matrix(b)
    assert m.shape == (4, 4)
    assert_allclose(m[:3, :3], b.rotation)
    assert_allclose(m[:3, 3], b.position)
    assert_allclose(m @ rigid_inverse(m), np.eye(4), atol=1e-12)
    back = with_pose(b.moved(np.zeros(3)), m)
    assert_allclose(pose_matrix(back), m, atol=1e-12)


@pytest.mark.parametrize(
    ("shape", "count"),
    [
        (Box((0.04, 0.05, 0.06)), 4),
        (Box((0.05, 0.05, 0.06)), 8),
        (Box((0.05, 0.05, 0.05)), 24),
        (Tray((0.3, 0.2, 0.05), 0.01), 2),
        (Tray((0.3, 0.3, 0.05), 0.01), 4),
    ],
)
def test_symmetries_are_the_rotations_that_map_the_shape_onto_itself(shape, count):
    syms = symmetries(shape)
    assert len(syms) == count
    assert_allclose(syms[0], np.eye(3))
    ext = np.asarray(shape.extents)
    for p in syms:
        assert_allclose(p.T @ p, np.eye(3))
        assert np.linalg.det(p) == pytest.approx(1.0)
        assert_allclose(np.abs(p) @ ext, ext)  # the extents map onto themselves
        if isinstance(shape, Tray):
            assert p[2, 2] == 1.0  # never turned over


def test_symmetries_of_round_shapes_are_not_discrete():
    with pytest.raises(TypeError, match="ball"):
        symmetries(Ball(0.03))  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="cylinder"):
        symmetries(Cylinder(0.02, 0.1))  # type: ignore[arg-type]


def test_pose_error_respects_the_shape_symmetry():
    flip = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.pi)
    b = SceneObject("b", Box((0.04, 0.05, 0.06)), np.zeros(3))
    assert pose_error(b, b.moved(quaternion=yaw_q(math.pi)))[1] < 1e-7
    assert pose_error(b, b.moved(quaternion=yaw_q(math.pi / 2)))[1] == pytest.approx(math.pi / 2)
    assert pose_error(b, b.moved(quaternion=yaw_q(math.pi)), symmetric=False)[1] == pytest.approx(
        math.pi
    )
    cube = SceneObject("c", Box((0.05, 0.05, 0.05)), np.zeros(3))
    assert pose_error(cube, cube.moved(quaternion=yaw_q(math.pi / 2)))[1] < 1e-7
    cyl = SceneObject("y", Cylinder(0.02, 0.1), np.zeros(3))
    assert pose_error(cyl, cyl.moved(quaternion=flip))[1] < 1e-7
    assert pose_error(cyl, cyl.moved(quaternion=yaw_q(1.0)))[1] < 1e-7
    ball = SceneObject("s", Ball(0.03), np.zeros(3))
    assert pose_error(ball, ball.moved(np.array([0.0, 0.0, 0.01]), flip)) == pytest.approx(
        (0.01, 0.0)
    )
    tray = SceneObject("t", Tray((0.3, 0.2, 0.05), 0.01), np.zeros(3))
    assert pose_error(tray, tray.moved(quaternion=flip))[1] == pytest.approx(math.pi)
    assert pose_error(tray, tray.moved(quaternion=yaw_q(math.pi)))[1] < 1e-7


def test_equivalent_rotation_is_the_symmetric_target_nearest_the_current():
    box = Box((0.04, 0.05, 0.06))
    current = quat_to_matrix(yaw_q(0.1))
    target = quat_to_matrix(yaw_q(math.pi))
    r = equivalent_rotation(box, target, current)
    assert matrix_angle(r, np.eye(3)) < 1e-12  # the half turn is a symmetry: stay near 0
    assert_allclose(equivalent_rotation(Ball(0.03), target, current), current)


def test_quat_between_takes_u_to_v():
    g = np.random.default_rng(1)
    for _ in range(20):
        u, v = g.normal(size=(2, 3))
        u, v = u / np.linalg.norm(u), v / np.linalg.norm(v)
        assert_allclose(quat_to_matrix(quat_between(u, v)) @ u, v, atol=1e-12)
    z = np.array([0.0, 0.0, 1.0])
    assert_allclose(quat_between(z, z), [1.0, 0.0, 0.0, 0.0])
    assert_allclose(quat_to_matrix(quat_between(z, -z)) @ z, -z, atol=1e-12)
