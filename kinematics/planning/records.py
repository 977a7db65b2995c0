"""What the planner returns: a grasp, a placement and a whole pick-and-place motion plan.

Shapes: ``T`` waypoints, ``dof`` joints of the robot; poses are ``4 x 4`` matrices.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray
from torch import Tensor

from kinematics.validate import Validation

__all__ = ["GraspResult", "MotionPlan", "PlaceResult"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class GraspResult:
    """A planned grasp.

    Attributes:
        ok: The reach validated (exact geometry, limits) and the hand closes on the object.
        reason: Why not (empty when ``ok``).
        trajectory: Reach waypoints from the start to the pregrasp, ``T x dof`` (robot dtype).
        grasp_q: The closed grasp (the pregrasp's arm, the closed hand), ``dof``.
        palm_T_object: Pose of the object in the palm frame at the grasp, ``4 x 4``.
        costs: Cost terms of the returned seed (unweighted) and ``"total"`` (weighted).
        seed: Index of the returned seed in the batch.
        validation: Verdict on the reach followed by the closing of the hand.
        seconds: Wall time of the grasp planning.
    """

    ok: bool
    reason: str
    trajectory: Tensor
    grasp_q: Tensor
    palm_T_object: NDArray[np.float64]  # noqa: N815 - the pose convention a_T_b
    costs: dict[str, float]
    seed: int
    validation: Validation | None
    seconds: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class PlaceResult:
    """A planned placement.

    Attributes:
        ok: The trajectory validated and the object ends within the tolerances of the target.
        reason: Why not (empty when ``ok``).
        trajectory: Place waypoints from the grasp to the release, ``T x dof`` (robot dtype).
        placed_pose: World pose of the object at the release, from FK, ``4 x 4``.
        placement_error: Position error of ``placed_pose`` against the target (m).
        rotation_error: Rotation error against the target, up to the shape's symmetries (rad).
        costs: Cost terms of the returned seed (unweighted) and ``"total"`` (weighted).
        seed: Index of the returned seed in the batch.
        validation: Verdict on the trajectory with the object held.
        seconds: Wall time of the place planning.
    """

    ok: bool
    reason: str
    trajectory: Tensor
    placed_pose: NDArray[np.float64]
    placement_error: float
    rotation_error: float
    costs: dict[str, float]
    seed: int
    validation: Validation | None
    seconds: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class MotionPlan:
    """A pick-and-place motion plan (trajectories of the robot, not a symbolic plan).

    Attributes:
        success: Both trajectories validated and the placement is within tolerance.
        reason: Why it failed ("" if it did not).
        reach: Start to pregrasp, ``T x dof`` (the robot's dtype).
        grasp_q: Hand closed on the object, ``dof``.
        place: Grasp to release, carrying the object, ``T x dof``; ``place[0] == grasp_q``.
        palm_T_object: Object pose in the palm frame while held, ``4 x 4``.
        placed_pose: World pose of the object at the release as planned (FK), ``4 x 4``.
        placement_error: Position error of ``placed_pose`` against the target (m).
        rotation_error: Rotation error against the target up to the shape's symmetries (rad).
        costs: ``"grasp/<term>"`` and ``"place/<term>"`` cost terms of the returned seeds.
        seconds: Wall time of the whole planning.
        validation: ``{"reach": ..., "place": ...}``, the verdicts of both phases (a phase that
            was not planned is missing).
    """

    success: bool
    reason: str
    reach: Tensor
    grasp_q: Tensor
    place: Tensor
    palm_T_object: NDArray[np.float64]  # noqa: N815 - the pose convention a_T_b
    placed_pose: NDArray[np.float64]
    placement_error: float
    rotation_error: float
    costs: dict[str, float]
    seconds: float
    validation: dict[str, Validation]
