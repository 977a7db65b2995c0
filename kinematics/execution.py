"""Noisy simulated execution of pick-and-place plans, and the scene as the robot senses it.

Paper, section 3.2 ("Robot manipulation to generate informative situations"): the robot cannot
build exactly the situation it chose in simulation, so the sample the teacher labels differs
from the one that was generated. This module is that step of the loop:

- :func:`execute` applies one planned pick-and-place (:func:`kinematics.planning.plan_pick_place`)
  to a simulated scene. With probability :attr:`NoiseModel.grasp_failure` the grasp fails and the
  object stays where it was. Otherwise the object is released at the plan's ``placed_pose``
  plus control noise, a world-xy offset ``(dx, dy) ~ N(0, place_sigma_xy^2 I)`` and a yaw
  ``dpsi ~ N(0, place_sigma_yaw^2)`` about the vertical through its centre, and the scene is
  settled (:func:`scenegen.settle.settle_scene`).
- :func:`sense` is the scene as perceived: every pose with perception noise, a position offset
  ``N(0, sense_sigma_position^2 I_3)`` and a rotation by the rotation vector
  ``N(0, sense_sigma_rotation^2 I_3)``. The teacher labels it and the learner featurises it.

Building a whole target arrangement from such operations is :func:`kinematics.build.build`.

Settling is :func:`scenegen.settle.settle_scene` (drop, fall, free spot; MuJoCo where
installed), the geometry this module shares with the clean-up world; a release that cannot be
settled raises :class:`scenegen.errors.SettleError`. Poses are compared up to the objects'
symmetries by :func:`scenegen.poses.pose_error`.

Shapes: poses are ``4 x 4`` homogeneous matrices (world frame) of an object's frame: its
position (the centre of its local bounding box) and rotation. All lengths are metres, angles
radians, times seconds.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from scenegen.poses import pose_error, pose_matrix, with_pose
from scenegen.scene import Scene
from scenegen.settle import SettleConfig, SettleOutcome, settle_scene
from scenegen.transforms import quat_from_axis_angle, quat_multiply, quat_to_matrix

if TYPE_CHECKING:
    from kinematics.planning import PlanLike

__all__ = ["ExecutionRecord", "NoiseModel", "execute", "sense"]

Array = NDArray[np.float64]


# --------------------------------------------------------------------------- configuration
@dataclasses.dataclass(frozen=True, kw_only=True)
class NoiseModel:
    """The noise of simulated execution and perception.

    Attributes:
        place_sigma_xy: Standard deviation of the release position, per world axis x and y.
        place_sigma_yaw: Standard deviation of the release yaw about the vertical.
        grasp_failure: Probability that a grasp fails (the object stays where it was).
        sense_sigma_position: Standard deviation of a sensed position, per world axis.
        sense_sigma_rotation: Standard deviation of each component of the rotation vector of
            the error of a sensed orientation.
    """

    place_sigma_xy: float = 0.004
    place_sigma_yaw: float = math.radians(2.0)
    grasp_failure: float = 0.03
    sense_sigma_position: float = 0.002
    sense_sigma_rotation: float = math.radians(1.0)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"NoiseModel.{f.name} must be a finite number >= 0, got {v!r}")
        if self.grasp_failure > 1:
            raise ValueError(
                f"NoiseModel.grasp_failure is a probability in [0, 1], got {self.grasp_failure}"
            )

    @classmethod
    def none(cls) -> NoiseModel:
        """No noise at all: execution and perception are exact."""
        return cls(
            place_sigma_xy=0.0,
            place_sigma_yaw=0.0,
            grasp_failure=0.0,
            sense_sigma_position=0.0,
            sense_sigma_rotation=0.0,
        )


# --------------------------------------------------------------------------- records
@dataclasses.dataclass(frozen=True, kw_only=True)
class ExecutionRecord:
    """One executed pick-and-place.

    Attributes:
        object: The object's name.
        start_pose: Its pose before the operation, ``4 x 4``.
        planned_pose: Where the plan releases it (``plan.placed_pose``), ``4 x 4``.
        released_pose: Where it was released (planned pose plus control noise), ``4 x 4``, or
            ``None`` when the grasp failed.
        achieved_pose: Its pose after settling, ``4 x 4``.
        grasp_failed: Whether the grasp failed (then the scene is unchanged).
        control_noise: The drawn ``(dx, dy, dyaw)``, shape ``3`` (drawn even when the grasp
            fails, so that the random stream does not depend on the outcome).
        settle: What settling did (``None`` when the grasp failed).
        position_error: Distance between the planned and the achieved position.
        rotation_error: Angle between the planned and the achieved orientation (up to the
            object's symmetries).
    """

    object: str
    start_pose: Array
    planned_pose: Array
    released_pose: Array | None
    achieved_pose: Array
    grasp_failed: bool
    control_noise: Array
    settle: SettleOutcome | None
    position_error: float
    rotation_error: float

    @property
    def success(self) -> bool:
        """Whether the object was picked and released (it may still have fallen)."""
        return not self.grasp_failed


# --------------------------------------------------------------------------- execute, sense
def _check_rng(rng: Any) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
    return rng


def _check_noise(noise: Any) -> NoiseModel:
    if not isinstance(noise, NoiseModel):
        raise TypeError(f"noise: expected a NoiseModel, got {type(noise).__name__}")
    return noise


def _check_pose(pose: Any, where: str) -> Array:
    m = np.asarray(pose, dtype=np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise ValueError(f"{where}: expected a finite 4 x 4 pose, got shape {m.shape}")
    r = m[:3, :3]
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
        raise ValueError(f"{where}: the upper left 3 x 3 block is not a rotation")
    return m


def execute(
    scene: Scene,
    plan: PlanLike,
    obj: str,
    noise: NoiseModel,
    rng: np.random.Generator,
    *,
    settle: SettleConfig | None = None,
) -> tuple[Scene, ExecutionRecord]:
    """Execute one planned pick-and-place in simulation, with noise, and settle the result.

    Draws, in this order: one uniform (the grasp fails when it is below
    ``noise.grasp_failure``), then three standard normals for ``(dx, dy, dyaw)``.

    Args:
        scene: The scene before the operation.
        plan: A successful plan for ``obj`` (:class:`kinematics.planning.MotionPlan`, or anything
            with ``success``, ``reason``, ``placed_pose`` and ``seconds``).
        obj: The name of the object picked and placed.
        noise: The noise model.
        rng: The random generator (advanced by four draws).
        settle: Settle options (default :class:`SettleConfig`).

    Returns:
        ``(scene after the operation, record)``. When the grasp fails the scene is returned
        unchanged.

    Raises:
        ValueError: For an unknown ``obj``, a failed plan or a malformed ``plan.placed_pose``.
        TypeError: For a ``noise`` or ``rng`` of the wrong type.
        SettleError: If the released scene cannot be settled.
    """
    if obj not in scene:
        raise ValueError(f"obj: no object named {obj!r} in the scene (names: {scene.names})")
    if not getattr(plan, "success", False):
        raise ValueError(f"plan: a failed plan cannot be executed ({getattr(plan, 'reason', '')})")
    planned = _check_pose(plan.placed_pose, "plan.placed_pose")
    noise = _check_noise(noise)
    rng = _check_rng(rng)
    start = scene[obj]
    grasp_failed = bool(rng.random() < noise.grasp_failure)
    e = rng.standard_normal(3) * np.array(
        [noise.place_sigma_xy, noise.place_sigma_xy, noise.place_sigma_yaw]
    )
    planned_obj = with_pose(start, planned)
    released: np.ndarray | None = None
    out, achieved, outcome = scene, start, None  # a failed grasp leaves the object
    if not grasp_failed:
        released = np.eye(4)
        released[:3, :3] = (
            quat_to_matrix(quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), e[2])) @ planned[:3, :3]
        )
        released[:3, 3] = planned[:3, 3] + np.array([e[0], e[1], 0.0])
        out, outcome = settle_scene(scene.with_object(with_pose(start, released)), obj, settle)
        achieved = out[obj]
    d, a = pose_error(achieved, planned_obj)
    record = ExecutionRecord(
        object=obj,
        start_pose=pose_matrix(start),
        planned_pose=planned.copy(),
        released_pose=released,
        achieved_pose=pose_matrix(achieved),
        grasp_failed=grasp_failed,
        control_noise=e,
        settle=outcome,
        position_error=d,
        rotation_error=a,
    )
    return out, record


def sense(scene: Scene, noise: NoiseModel, rng: np.random.Generator) -> Scene:
    """The scene as perceived: every object's pose with perception noise.

    Per object (in the scene's order) draws three normals for the position offset and three
    for the rotation vector of the orientation error (applied in the world frame).

    Args:
        scene: The true scene.
        noise: The noise model (its ``sense_*`` fields).
        rng: The random generator.

    Returns:
        The sensed scene (same objects, table and query; not necessarily steady).
    """
    noise = _check_noise(noise)
    rng = _check_rng(rng)
    objs = []
    for o in scene.objects:
        dp = rng.standard_normal(3) * noise.sense_sigma_position
        w = rng.standard_normal(3) * noise.sense_sigma_rotation
        angle = float(np.linalg.norm(w))
        q = o.quaternion
        if angle > 0:
            q = quat_multiply(quat_from_axis_angle(w, angle), q)
            q = q / np.linalg.norm(q)
        objs.append(o.moved(o.position + dp, q))
    return scene.replace(objects=tuple(objs))
