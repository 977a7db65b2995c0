"""What a grasp needs to know about the placement that follows it.

:class:`PlaceHint` holds the target's equivalent orientations and a comfortable approach there;
the grasp seeds approaches from it (:meth:`PlaceHint.source_approaches`: for a face change, the
*split* approaches that tilt the hand part of the turn at the grasp and the rest at the
release), moves the grasp centre so that the fingertips clear the table at the target too
(:meth:`PlaceHint.grasp_centre`) and ranks the grasp seeds (:meth:`PlaceHint.penalty`).

Shapes: ``B`` seeds, ``K`` equivalent target orientations; metres, radians, world frame z up.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from scenegen.scene import SceneObject
from scenegen.shapes import Ball, Cylinder

__all__ = ["FACE_TURN", "PlaceHint", "face_turn", "horizontal"]

_UP = np.array([0.0, 0.0, 1.0])

FACE_TURN = math.radians(10.0)
"""A target whose up axis is turned more than this from the object's is a face change: the
grasp is seeded with split approaches (:meth:`PlaceHint.source_approaches`)."""


def face_turn(obj: SceneObject, target_rotation: NDArray[np.float64]) -> float:
    """How far the object's up axis turns to reach the target orientation (radians).

    The object-frame axis that points up at the target, seen at the object's pose now, against
    the vertical; 0 for a ball and for any turn about the vertical. ``target_rotation`` should
    be the equivalent rotation nearest the current one
    (:func:`scenegen.poses.equivalent_rotation`), as :func:`kinematics.build.build` passes it.

    Args:
        obj: The object where it is now.
        target_rotation: Its orientation at the target, ``3 x 3``.

    Returns:
        The angle in ``[0, pi]``.
    """
    if isinstance(obj.shape, Ball):
        return 0.0
    v = obj.rotation @ np.asarray(target_rotation).T @ _UP
    return math.acos(max(-1.0, min(1.0, float(v[2]))))


def _half_extents(obj: SceneObject) -> NDArray[np.float64]:
    """Half extents of the object along its local axes (a cylinder's axis is z)."""
    s = obj.shape
    if isinstance(s, Cylinder):
        return np.array([s.radius, s.radius, 0.5 * s.height])
    if isinstance(s, Ball):
        return np.full(3, s.radius)
    return np.asarray(s.half_extents(), dtype=np.float64)


def horizontal(v: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """The unit horizontal part of ``v`` (shape ``3``), ``None`` when ``v`` is vertical."""
    h = np.array([v[0], v[1], 0.0])
    n = float(np.linalg.norm(h))
    return None if n < 1e-6 else h / n


@dataclasses.dataclass
class PlaceHint:
    """What the grasp needs to know about the placement that follows.

    Attributes:
        rotations: Equivalent world orientations of the object at the target, ``K x 3 x 3``.
        approach: A comfortable approach direction at the target, ``3``.
        free: The shape's orientation does not matter (a ball): every grasp suits.
    """

    rotations: NDArray[np.float64]
    approach: NDArray[np.float64]
    free: bool

    def face_turn(self, obj: SceneObject) -> tuple[float, NDArray[np.float64]]:
        """The smallest turn of the object's up axis to a target orientation, and that axis.

        Returns:
            ``(theta, w)``: the angle (radians) between the vertical and the object-frame axis
            ``w`` that is up at the nearest equivalent target orientation, seen at the pose now.
        """
        best, axis = math.pi, np.array([0.0, 0.0, 1.0])
        for r in self.rotations:
            theta = face_turn(obj, r)
            if theta < best:
                best, axis = theta, r.T @ _UP
        return best, axis

    def source_approaches(self, obj: SceneObject, limit: int = 4) -> list[NDArray[np.float64]]:
        """Approaches at the object's current pose that suit the placement at the target.

        When the object turns onto another face (:meth:`face_turn` above
        :data:`FACE_TURN`), first the *split* approaches: the hand tilts part of the turn at
        the grasp and the rest at the release, ``-a = slerp(z, v, lam)`` with ``v`` the
        object axis that is up at the target (seen now) and ``lam`` the share of the turn made
        at the grasp: half, and the object's height now over the sum of its heights now and
        at the target (a tall object is grasped more from the side, so that the hand stays
        nearer the vertical where the object ends low). Then the approaches that are
        comfortable ones at the target (pointing down). At most ``limit`` in all.
        """
        if self.free:
            return []
        out: list[NDArray[np.float64]] = []

        def add(a: NDArray[np.float64]) -> None:
            a = a / np.linalg.norm(a)
            if len(out) < limit and all(float(a @ b) < 0.99 for b in out):
                out.append(a)

        theta, w = self.face_turn(obj)
        if FACE_TURN < theta < math.radians(150.0):
            v = obj.rotation @ w
            k = np.cross(_UP, v)
            k /= np.linalg.norm(k)
            half = _half_extents(obj)
            now, there = float(np.abs(obj.rotation.T @ _UP) @ half), float(np.abs(w) @ half)
            for lam in (now / (now + there), 0.5):
                ang = lam * theta
                add(-(_UP * math.cos(ang) + np.cross(k, _UP) * math.sin(ang)))
        for r in self.rotations:
            a = obj.rotation @ r.T @ self.approach
            if a[2] < -0.3:
                add(a)
        return out

    def grasp_centre(
        self, obj: SceneObject, centre: NDArray[np.float64], tip_radius: float
    ) -> NDArray[np.float64]:
        """The grasp centre moved so that the fingertips clear the table at the target too.

        For a face change the centre chosen at the object's pose now (the fingers near its
        top) may end low at the target: it is moved along the axis that is up at the target
        until it lies ``tip_radius + 1 cm`` above the object's bottom there (and 5 mm below
        its top), which is a move across the object's faces now, not up or down.
        """
        theta, w = self.face_turn(obj)
        if self.free or theta <= FACE_TURN:
            return centre
        local = obj.rotation.T @ (centre - obj.position)
        h = float(np.abs(w) @ _half_extents(obj))  # half height at the target
        height = float(local @ w) + h
        want = min(max(height, tip_radius + 0.01), 2 * h - 0.005)
        return obj.position + obj.rotation @ (local + (want - height) * w)

    def penalty(self, obj: SceneObject, approach: Tensor) -> Tensor:
        """``1 - max_k (R*_k R^T a) . a_good`` for palm approach axes ``B x 3`` (0 for balls)."""
        if self.free:
            return approach.new_zeros(approach.shape[0])
        m = torch.as_tensor(self.rotations @ obj.rotation.T, dtype=approach.dtype)  # K x 3 x 3
        at_target = torch.einsum("kij,bj->bki", m, approach)
        good = torch.as_tensor(self.approach, dtype=approach.dtype)
        return 1.0 - (at_target * good).sum(-1).amax(-1)
