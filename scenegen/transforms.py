"""Rotations as unit quaternions ``(w, x, y, z)`` (numpy, float64).

A quaternion maps local coordinates to world coordinates: ``p_world = R(q) @ p_local + t``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "IDENTITY",
    "quat_between",
    "quat_from_axis_angle",
    "quat_from_matrix",
    "quat_multiply",
    "quat_to_matrix",
    "rotation_angle",
]

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def quat_to_matrix(q: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix of a unit quaternion.

    Args:
        q: Quaternion ``(w, x, y, z)``, shape ``... x 4`` (normalised here).

    Returns:
        Rotation matrices, shape ``... x 3 x 3``.
    """
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    r = np.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    )
    return r.reshape((*q.shape[:-1], 3, 3))


def quat_from_axis_angle(axis: ArrayLike, angle: float | ArrayLike) -> NDArray[np.float64]:
    """Quaternion of a rotation by ``angle`` radians about ``axis``.

    Args:
        axis: Rotation axis, shape ``... x 3`` (need not be unit length, must be non-zero).
        angle: Angle in radians, shape ``...``.

    Returns:
        Unit quaternions ``(w, x, y, z)``, shape ``... x 4``.
    """
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def quat_multiply(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``).

    Args:
        a: Quaternions, shape ``... x 4``.
        b: Quaternions, shape ``... x 4``.

    Returns:
        The products, shape ``... x 4``.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_from_matrix(r: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion ``(w, x, y, z)`` of a rotation matrix, with ``w >= 0``.

    Args:
        r: Rotation matrix, shape ``3 x 3``.

    Returns:
        Quaternion, shape ``4``.
    """
    r = np.asarray(r, dtype=np.float64)
    t = np.trace(r)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        q = np.array(
            [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
        )
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = np.empty(4)
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def rotation_angle(q1: ArrayLike, q2: ArrayLike) -> NDArray[np.float64]:
    """Angle (radians, in ``[0, pi]``) of the relative rotation between two quaternions.

    Args:
        q1: Quaternions, shape ``... x 4``.
        q2: Quaternions, shape ``... x 4``.

    Returns:
        Angles, shape ``...``.
    """
    q1 = np.asarray(q1, dtype=np.float64)
    q2 = np.asarray(q2, dtype=np.float64)
    q1 = q1 / np.linalg.norm(q1, axis=-1, keepdims=True)
    q2 = q2 / np.linalg.norm(q2, axis=-1, keepdims=True)
    d = np.clip(np.abs(np.sum(q1 * q2, axis=-1)), 0.0, 1.0)
    return 2.0 * np.arccos(d)


def quat_between(u: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
    """Quaternion of the smallest rotation taking unit vector ``u`` to unit vector ``v``.

    Args:
        u: Unit vector, shape ``3``.
        v: Unit vector, shape ``3``.

    Returns:
        Unit quaternion, shape ``4`` (a half turn about an axis normal to ``u`` when ``v = -u``).
    """
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    axis = np.cross(u, v)
    s = float(np.linalg.norm(axis))
    c = float(u @ v)
    if s < 1e-12:
        if c > 0:
            return np.array([1.0, 0.0, 0.0, 0.0])
        other = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        return quat_from_axis_angle(np.cross(u, other), math.pi)
    return quat_from_axis_angle(axis, math.atan2(s, c))
