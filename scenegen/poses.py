"""Object poses as ``4 x 4`` matrices, and orientations compared up to a shape's symmetries.

A pose is the homogeneous local-to-world matrix of an object's frame: its rotation and the
centre of its local bounding box (``SceneObject.position``). Two orientations of a shape are
the same when a symmetry of the shape maps one onto the other: a ball has every orientation, a
cylinder is its axis up to sign, a box (or an upright tray) is determined up to the signed
permutations of its axes that map it onto itself (:func:`symmetries`).

Shapes: poses ``4 x 4``, rotation matrices ``3 x 3``, quaternions ``(w, x, y, z)`` ``4``.
Metres and radians.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np
from numpy.typing import NDArray

from scenegen.scene import SceneObject
from scenegen.shapes import Ball, Box, Cylinder, Shape, Tray
from scenegen.transforms import quat_between, quat_from_matrix, quat_to_matrix

__all__ = [
    "equivalent_rotation",
    "matrix_angle",
    "pose_error",
    "pose_matrix",
    "rigid_inverse",
    "symmetries",
    "with_pose",
]

Array = NDArray[np.float64]


def pose_matrix(obj: SceneObject) -> Array:
    """The object's frame as a world pose (its rotation and bounding-box centre).

    Args:
        obj: The object.

    Returns:
        The pose, ``4 x 4``.
    """
    m = np.eye(4)
    m[:3, :3] = obj.rotation
    m[:3, 3] = obj.position
    return m


def with_pose(obj: SceneObject, pose: Array) -> SceneObject:
    """The object moved to a pose (``4 x 4``; its rotation block must be a rotation)."""
    return obj.moved(np.array(pose[:3, 3], dtype=np.float64), quat_from_matrix(pose[:3, :3]))


def rigid_inverse(m: Array) -> Array:
    """Inverse of a rigid pose, ``4 x 4`` (transposed rotation, no general inversion)."""
    out = np.eye(4)
    out[:3, :3] = m[:3, :3].T
    out[:3, 3] = -m[:3, :3].T @ m[:3, 3]
    return out


def matrix_angle(a: Array, b: Array) -> float:
    """Angle (radians, in ``[0, pi]``) of the rotation between two rotation matrices ``3 x 3``."""
    c = 0.5 * (float(np.trace(a.T @ b)) - 1.0)
    return float(math.acos(min(1.0, max(-1.0, c))))


@functools.lru_cache(maxsize=256)
def _signed_permutations(kind: str, extents: tuple[float, ...]) -> tuple[Array, ...]:
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            p = np.zeros((3, 3))
            for i in range(3):
                p[perm[i], i] = signs[i]
            if np.linalg.det(p) < 0:
                continue
            if any(extents[perm[i]] != extents[i] for i in range(3)):
                continue
            if kind == "tray" and not (perm[2] == 2 and signs[2] > 0):
                continue  # a tray is open at +z: it may not be turned over
            out.append(p)
    return tuple(out)


def symmetries(shape: Box | Tray) -> tuple[Array, ...]:
    """The local rotations that map a box or tray onto itself.

    The signed permutations of the local axes with determinant +1 that swap only axes of equal
    extent; a tray is open at ``+z`` and may not be turned over. The identity comes first.

    Args:
        shape: A box or tray.

    Returns:
        The rotations, each ``3 x 3`` (4 for a box with three different edges, 24 for a cube).
        Cached: do not modify them.

    Raises:
        TypeError: For a ball or cylinder (their symmetries are continuous).
    """
    if not isinstance(shape, (Box, Tray)):
        raise TypeError(f"symmetries: expected a box or tray, got a {shape.kind}")
    return _signed_permutations(shape.kind, tuple(float(v) for v in shape.extents))


def equivalent_rotation(shape: Shape, r_target: Array, r_current: Array) -> Array:
    """The rotation equivalent to ``r_target`` under the shape's symmetry nearest ``r_current``.

    Args:
        shape: The object's shape.
        r_target: The wanted orientation, ``3 x 3``.
        r_current: The orientation to stay near, ``3 x 3``.

    Returns:
        A rotation ``3 x 3`` that puts the shape where ``r_target`` does: for a ball
        ``r_current`` itself, for a cylinder ``r_current`` turned by the smallest rotation onto
        the target's axis (either sign), for a box or tray ``r_target @ G`` with the symmetry
        ``G`` nearest ``r_current``.
    """
    if isinstance(shape, Ball):
        return r_current.copy()
    if isinstance(shape, Cylinder):
        a = r_target[:, 2] if float(r_target[:, 2] @ r_current[:, 2]) >= 0 else -r_target[:, 2]
        return quat_to_matrix(quat_between(r_current[:, 2], a)) @ r_current
    if isinstance(shape, (Box, Tray)):
        best = min(symmetries(shape), key=lambda p: matrix_angle(r_current, r_target @ p))
        return r_target @ best
    return r_target.copy()  # pragma: no cover - every shape kind is handled above


def pose_error(a: SceneObject, b: SceneObject, symmetric: bool = True) -> tuple[float, float]:
    """Distance and rotation angle between two poses of the same object.

    Args:
        a: One pose of the object.
        b: Another pose (same shape).
        symmetric: Measure the rotation up to the object's symmetries (a ball's orientation
            never differs, a cylinder's only by its axis up to sign, a box's up to the rotations
            that map it onto itself).

    Returns:
        ``(distance between the positions in metres, angle in radians)``.
    """
    d = float(np.linalg.norm(a.position - b.position))
    r_b = equivalent_rotation(a.shape, b.rotation, a.rotation) if symmetric else b.rotation
    return d, matrix_angle(a.rotation, r_b)
