"""Tests of scenegen.transforms: quaternions (w, x, y, z), local -> world (numpy, seeded)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from scenegen.transforms import (
    IDENTITY,
    quat_from_axis_angle,
    quat_from_matrix,
    quat_multiply,
    quat_to_matrix,
    rotation_angle,
)


def _random_quaternions(seed: int, n: int) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _rx(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _same_rotation(q1: np.ndarray, q2: np.ndarray, atol: float = 1e-12) -> None:
    """Equal up to the sign (q and -q are the same rotation)."""
    sign = np.where(np.sum(q1 * q2, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    assert_allclose(q1, sign * q2, atol=atol)


# Rotations by pi (trace -1) and near pi exercise the non-trace branches of quat_from_matrix.
SPECIAL = [
    quat_from_axis_angle(axis, angle)
    for axis in ([1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -2, 3], [0, 1, 1])
    for angle in (0.0, 1e-9, 0.5, math.pi / 2, math.pi - 1e-6, math.pi, 3.0)
]


def test_identity():
    assert_allclose(quat_to_matrix(IDENTITY), np.eye(3), atol=0)
    assert_allclose(quat_from_matrix(np.eye(3)), IDENTITY, atol=0)


def test_matrix_is_orthonormal_with_det_one():
    q = _random_quaternions(0, 1000)
    r = quat_to_matrix(q)
    assert r.shape == (1000, 3, 3)
    assert_allclose(r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape), atol=1e-13)
    assert_allclose(np.linalg.det(r), np.ones(1000), atol=1e-13)


def test_matrix_normalises_its_input():
    q = _random_quaternions(1, 50)
    scale = np.random.default_rng(2).uniform(0.1, 10.0, size=(50, 1))
    assert_allclose(quat_to_matrix(q * scale), quat_to_matrix(q), atol=1e-14)


def test_matrix_batch_shapes():
    q = _random_quaternions(3, 24).reshape(2, 3, 4, 4)
    r = quat_to_matrix(q)
    assert r.shape == (2, 3, 4, 3, 3)
    assert_allclose(r[1, 2, 3], quat_to_matrix(q[1, 2, 3]), atol=0)


@pytest.mark.parametrize("t", [0.0, 0.3, -1.2, math.pi / 2, math.pi, 2.5, 2 * math.pi])
@pytest.mark.parametrize(("axis", "closed_form"), [(0, _rx), (1, _ry), (2, _rz)])
def test_matrix_closed_form_about_axes(t, axis, closed_form):
    q = np.zeros(4)
    q[0] = math.cos(t / 2)
    q[1 + axis] = math.sin(t / 2)
    assert_allclose(quat_to_matrix(q), closed_form(t), atol=1e-15)
    e = np.zeros(3)
    e[axis] = 1.0
    assert_allclose(quat_from_axis_angle(e, t), q, atol=1e-16)


def test_local_to_world_convention():
    # A quarter turn about z takes local x to world y.
    r = quat_to_matrix(quat_from_axis_angle([0.0, 0.0, 1.0], math.pi / 2))
    assert_allclose(r @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)


def test_axis_angle_rodrigues():
    rng = np.random.default_rng(4)
    for _ in range(50):
        axis = rng.normal(size=3) * rng.uniform(0.1, 5.0)
        angle = rng.uniform(-2 * math.pi, 2 * math.pi)
        k = axis / np.linalg.norm(axis)
        kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        rodrigues = np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx
        q = quat_from_axis_angle(axis, angle)
        assert_allclose(np.linalg.norm(q), 1.0, atol=1e-15)
        assert_allclose(quat_to_matrix(q), rodrigues, atol=1e-13)


def test_axis_angle_batched():
    axes = np.random.default_rng(5).normal(size=(7, 3))
    angles = np.linspace(-3, 3, 7)
    q = quat_from_axis_angle(axes, angles)
    assert q.shape == (7, 4)
    for i in range(7):
        assert_allclose(q[i], quat_from_axis_angle(axes[i], angles[i]), atol=1e-16)


@pytest.mark.parametrize("q", [*_random_quaternions(6, 300), *SPECIAL])
def test_from_matrix_inverts_to_matrix(q):
    r = quat_to_matrix(q)
    back = quat_from_matrix(r)
    assert back[0] >= 0.0
    assert_allclose(np.linalg.norm(back), 1.0, atol=1e-15)
    _same_rotation(back, q, atol=1e-12)
    assert_allclose(quat_to_matrix(back), r, atol=1e-12)


def test_from_matrix_sign_convention():
    q = np.array([-0.5, 0.5, 0.5, 0.5])
    assert_allclose(quat_from_matrix(quat_to_matrix(q)), -q, atol=1e-15)


def test_multiply_composes_matrices():
    a = _random_quaternions(7, 200)
    b = _random_quaternions(8, 200)
    ab = quat_multiply(a, b)
    assert ab.shape == (200, 4)
    assert_allclose(np.linalg.norm(ab, axis=-1), np.ones(200), atol=1e-14)
    # Apply b first, then a.
    assert_allclose(quat_to_matrix(ab), quat_to_matrix(a) @ quat_to_matrix(b), atol=1e-13)


def test_multiply_algebra():
    a, b, c = _random_quaternions(9, 3)
    assert_allclose(quat_multiply(IDENTITY, a), a, atol=0)
    assert_allclose(quat_multiply(a, IDENTITY), a, atol=0)
    assert_allclose(quat_multiply(a, _conj(a)), IDENTITY, atol=1e-15)
    assert_allclose(
        quat_multiply(quat_multiply(a, b), c), quat_multiply(a, quat_multiply(b, c)), atol=1e-15
    )
    # Basis: i j = k, j k = i, k i = j, i i = -1.
    i, j, k = np.eye(4)[1], np.eye(4)[2], np.eye(4)[3]
    assert_allclose(quat_multiply(i, j), k)
    assert_allclose(quat_multiply(j, k), i)
    assert_allclose(quat_multiply(k, i), j)
    assert_allclose(quat_multiply(i, i), -IDENTITY)


def test_multiply_adds_angles_about_one_axis():
    axis = np.array([0.3, -0.4, 0.5])
    q = quat_multiply(quat_from_axis_angle(axis, 0.4), quat_from_axis_angle(axis, 0.7))
    assert_allclose(q, quat_from_axis_angle(axis, 1.1), atol=1e-15)


def test_multiply_broadcasts():
    a = _random_quaternions(10, 1)[0]
    b = _random_quaternions(11, 5)
    ab = quat_multiply(a, b)
    assert ab.shape == (5, 4)
    for n in range(5):
        assert_allclose(ab[n], quat_multiply(a, b[n]), atol=0)


@pytest.mark.parametrize("angle", [0.0, 1e-3, 0.5, 1.0, math.pi / 2, 2.0, 3.0, math.pi])
def test_rotation_angle_of_known_rotation(angle):
    rng = np.random.default_rng(12)
    for q in _random_quaternions(13, 20):
        axis = rng.normal(size=3)
        p = quat_multiply(q, quat_from_axis_angle(axis, angle))
        assert_allclose(rotation_angle(q, p), angle, atol=1e-7)
        assert_allclose(rotation_angle(p, q), angle, atol=1e-7)
        # q and -q are the same rotation.
        assert_allclose(rotation_angle(q, -p), angle, atol=1e-7)
        # Scale does not matter.
        assert_allclose(rotation_angle(3 * q, 0.5 * p), angle, atol=1e-7)


def test_rotation_angle_matches_matrix_trace():
    q1 = _random_quaternions(14, 500)
    q2 = _random_quaternions(15, 500)
    a = rotation_angle(q1, q2)
    assert a.shape == (500,)
    assert np.all((a >= 0) & (a <= math.pi))
    rel = np.swapaxes(quat_to_matrix(q1), -1, -2) @ quat_to_matrix(q2)
    cos = np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1)
    assert_allclose(a, np.arccos(cos), atol=1e-6)


def test_rotation_angle_of_identity_is_zero():
    q = _random_quaternions(16, 10)
    assert_allclose(rotation_angle(q, q), np.zeros(10), atol=2e-8)
    assert_allclose(rotation_angle(IDENTITY, quat_from_axis_angle([0, 0, 1], 2 * math.pi)), 0.0)
