"""Noisy simulated execution of pick-and-place plans, and building a queried scene from them.

Paper, section 3.2 ("Robot manipulation to generate informative situations"): the robot cannot
build exactly the situation it chose in simulation, so the sample the teacher labels differs
from the one that was generated. This module is that step of the loop:

- :func:`execute` applies one planned pick-and-place (:func:`kinematics.planning.plan_pick_place`)
  to a simulated scene. With probability :attr:`NoiseModel.grasp_failure` the grasp fails and the
  object stays where it was. Otherwise the object is released at the plan's ``placed_pose``
  plus control noise, a world-xy offset ``(dx, dy) ~ N(0, place_sigma_xy^2 I)`` and a yaw
  ``dpsi ~ N(0, place_sigma_yaw^2)`` about the vertical through its centre, and the scene is
  settled (:func:`settle_scene`).
- :func:`sense` is the scene as perceived: every pose with perception noise, a position offset
  ``N(0, sense_sigma_position^2 I_3)`` and a rotation by the rotation vector
  ``N(0, sense_sigma_rotation^2 I_3)``. The teacher labels it and the learner featurises it.
- :func:`build` turns the objects on the table into a target arrangement of the same objects,
  one pick-and-place at a time (unstacking before stacking, moving blockers away), planning each
  operation against the current simulated scene and executing it with noise.

Settling (:func:`settle_scene`). The analytic check of :mod:`scenegen.stability` decides. With
the MuJoCo extra installed (``method="auto"`` or ``"mujoco"``) the released scene is first
simulated for :attr:`SettleConfig.duration` seconds (the MJCF model of
:func:`scenegen.physics.scene_to_mjcf`); if nothing moved more than ``still_translation`` /
``still_rotation`` and the analytic check finds the scene steady, the poses are kept exactly;
otherwise the simulated poses are taken. Whatever
the analytic check still rejects (always the case without MuJoCo, ``method="analytic"``) is
resolved by two rules, one object at a time, until the scene is steady and free of penetration:

1. *Drop*: the lowest floating object (and, once, an object that penetrates something) falls
   straight down, orientation unchanged, onto the highest surface below it (the table, a top
   face of a box or standing cylinder, a tray's floor or rim; the top of a ball or lying
   cylinder, which then fails the check), or is lifted onto one by at most
   :attr:`SettleConfig.max_lift`, at the first height where it penetrates nothing.
2. *Fall*: any other unsteady object (off its support, tilted, balanced on a ball, still
   penetrating, or floating with nothing below it), the one just released first and otherwise
   the highest, topples onto the table: turned to its nearest flat resting orientation and put
   at the free table spot nearest to where it was (clear of every other object by
   :attr:`SettleConfig.clearance`). What it carried then floats and drops by rule 1.

A scene that these rules cannot make steady raises :class:`SettleError`; a settled scene is
never left floating or penetrating.

Shapes: ``T`` waypoints, ``dof`` joints; poses are ``4 x 4`` homogeneous matrices (world frame)
of an object's frame: its position (the centre of its local bounding box) and rotation.
All lengths are metres, angles radians, times seconds.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import time
from collections.abc import Callable, Mapping
from types import ModuleType
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from scenegen.collision import default_backend, penetrations, table_penetration
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball, Box, Cylinder, Shape, Tray
from scenegen.stability import TABLE, check_steady, top_surfaces
from scenegen.tolerance import tol
from scenegen.transforms import (
    quat_from_axis_angle,
    quat_from_matrix,
    quat_multiply,
    quat_to_matrix,
    rotation_angle,
)

if TYPE_CHECKING:
    from kinematics.robot import Robot

__all__ = [
    "BuildConfig",
    "BuildResult",
    "ExecutionRecord",
    "NoiseModel",
    "Operation",
    "PlanLike",
    "SettleConfig",
    "SettleError",
    "SettleOutcome",
    "build",
    "execute",
    "mujoco_available",
    "object_pose",
    "pose_error",
    "sense",
    "settle_scene",
]

Array = NDArray[np.float64]

_MISSING_MUJOCO = (
    "settling with MuJoCo needs the 'physics' extra: pip install 'torchsym[physics]' "
    "(or use SettleConfig(method='analytic'))"
)
_SETTLE_METHODS = ("auto", "analytic", "mujoco")


# --------------------------------------------------------------------------- configuration
@dataclasses.dataclass(frozen=True)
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
        return cls(0.0, 0.0, 0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class SettleConfig:
    """How a released scene is settled (see the module docstring).

    Attributes:
        method: ``"auto"`` (MuJoCo where installed, else analytic), ``"analytic"`` or
            ``"mujoco"`` (fails if MuJoCo is missing).
        duration: Simulated time of the MuJoCo settle, seconds.
        still_translation: Below this translation (metres) MuJoCo counts an object as still;
            an analytically steady scene in which every object stays still keeps its poses.
        still_rotation: Below this rotation (radians) MuJoCo counts an object as still.
        max_lift: The furthest (metres) the drop rule lifts an object that sinks into a surface.
        clearance: Gap (metres) between a fallen object and everything else on the table.
        edge_margin: Distance (metres) a fallen object keeps from the table's edge.
        grid: Spacing (metres) of the candidate spots searched for a fallen object.
    """

    method: str = "auto"
    duration: float = 1.0
    still_translation: float = 2e-3
    still_rotation: float = math.radians(2.0)
    max_lift: float = 5e-3
    clearance: float = 3e-3
    edge_margin: float = 0.01
    grid: float = 5e-3

    def __post_init__(self) -> None:
        if self.method not in _SETTLE_METHODS:
            raise ValueError(
                f"SettleConfig.method must be one of {list(_SETTLE_METHODS)}, got {self.method!r}"
            )
        for f in dataclasses.fields(self):
            if f.name == "method":
                continue
            v = getattr(self, f.name)
            if not math.isfinite(v) or v < 0 or (f.name == "grid" and v == 0):
                raise ValueError(f"SettleConfig.{f.name} must be a finite number >= 0, got {v!r}")


@dataclasses.dataclass(frozen=True)
class BuildConfig:
    """Tolerances and policies of :func:`build`.

    Attributes:
        move_position: An object farther than this from its target (metres) must move.
        move_rotation: An object turned more than this from its target (radians) must move.
        accept_position: An object the robot has placed counts as built within this distance of
            its goal (metres): noise-sized errors are accepted, gross failures (it fell, the
            grasp failed) are re-done.
        accept_rotation: The same for orientation (radians).
        max_attempts: Failed operations of one object after which it is given up (skipped).
            Every new attempt gives the planner another seed (``generator``).
        nudge: Largest shift (metres) of a goal that the objects already placed (with noise)
            now overlap: the goal moves up off its support or sideways away from the other
            object by the overlap, so a noisy placement does not make the next one
            impossible. Goals that would need more stay where they are.
        park_clearance: Gap (metres) between a parked object and every other object and
            every goal footprint.
        symmetric: Compare orientations up to the object's symmetries (a ball's orientation
            does not matter, a cylinder is its axis up to sign, a box up to the rotations that
            map it onto itself) and ask the planner for the equivalent target orientation
            nearest to the current one.
        relative_to_support: Place an object whose target rests on a single other object
            relative to where that support actually is (the target's relative pose), not at
            its absolute target pose.
        settle: How released scenes are settled.
    """

    move_position: float = 2e-3
    move_rotation: float = math.radians(2.0)
    accept_position: float = 0.02
    accept_rotation: float = math.radians(15.0)
    max_attempts: int = 3
    nudge: float = 0.01
    park_clearance: float = 0.02
    symmetric: bool = True
    relative_to_support: bool = True
    settle: SettleConfig = dataclasses.field(default_factory=SettleConfig)

    def __post_init__(self) -> None:
        for name in (
            "move_position",
            "move_rotation",
            "accept_position",
            "accept_rotation",
            "nudge",
            "park_clearance",
        ):
            v = getattr(self, name)
            if not math.isfinite(v) or v < 0:
                raise ValueError(f"BuildConfig.{name} must be a finite number >= 0, got {v!r}")
        if int(self.max_attempts) != self.max_attempts or self.max_attempts < 1:
            raise ValueError(
                f"BuildConfig.max_attempts must be an integer >= 1, got {self.max_attempts!r}"
            )


# --------------------------------------------------------------------------- records
class PlanLike(Protocol):
    """What :func:`execute` reads of a :class:`kinematics.planning.Plan`."""

    success: bool
    reason: str
    placed_pose: Array
    seconds: float


class SettleError(RuntimeError):
    """The settle rules could not make a scene steady (e.g. no free spot left on the table)."""


@dataclasses.dataclass(frozen=True)
class SettleOutcome:
    """What settling did to a released scene.

    Attributes:
        method: ``"analytic"`` or ``"mujoco"`` (the method used).
        steady_on_release: Whether the released scene was already steady (analytic check).
        moved: Names of the objects whose poses settling changed, in the scene's order.
        events: What happened, in words, in order (empty when nothing moved).
    """

    method: str
    steady_on_release: bool
    moved: tuple[str, ...]
    events: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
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


@dataclasses.dataclass(frozen=True)
class Operation:
    """One pick-and-place of :func:`build` (planned, and executed where the plan succeeded).

    Attributes:
        object: The object's name.
        purpose: ``"place"`` (to its goal) or ``"park"`` (out of the way, to come back later).
        target_pose: The pose asked of the planner, ``4 x 4``.
        plan_success: Whether the planner found a valid plan.
        plan_reason: The planner's reason when it failed.
        grasp_failed: Whether execution failed the grasp.
        planning_seconds: The planner's time (``plan.seconds``).
        seconds: Wall time of the operation: planning, execution and settling.
        planned_error: Distance between the planned release position and the achieved
            position (``nan`` when nothing was executed).
        target_error: Distance between the target position and the achieved position.
        success: The plan succeeded, the grasp held and the object ended within
            :attr:`BuildConfig.accept_position` / ``accept_rotation`` of the target.
        execution: The execution record (``None`` when the plan failed).
        plan: The planner's result, kept for replaying the trajectories.
    """

    object: str
    purpose: str
    target_pose: Array
    plan_success: bool
    plan_reason: str
    grasp_failed: bool
    planning_seconds: float
    seconds: float
    planned_error: float
    target_error: float
    success: bool
    execution: ExecutionRecord | None
    plan: Any = dataclasses.field(default=None, repr=False, compare=False)


@dataclasses.dataclass(frozen=True)
class BuildResult:
    """The outcome of :func:`build`.

    Attributes:
        operations: Every operation tried, in order.
        built: The true simulated scene at the end.
        sensed: The scene as the robot perceives it (:func:`sense` of ``built``): what the
            teacher labels.
        success: Every object ended within tolerance of its goal and ``built`` is steady.
        failed_operations: Operations that did not succeed (failed plan, failed grasp, object
            not where it was meant to go).
        seconds: Wall time of the whole build.
        unbuilt: Objects not within tolerance of their goals at the end.
        given_up: Objects skipped after :attr:`BuildConfig.max_attempts` failed operations.
    """

    operations: tuple[Operation, ...]
    built: Scene
    sensed: Scene
    success: bool
    failed_operations: int
    seconds: float
    unbuilt: tuple[str, ...] = ()
    given_up: tuple[str, ...] = ()

    @property
    def planning_seconds(self) -> float:
        """Total time spent in the planner."""
        return float(sum(op.planning_seconds for op in self.operations))


# --------------------------------------------------------------------------- pose helpers
def object_pose(obj: SceneObject) -> Array:
    """The object's frame as a ``4 x 4`` world pose (rotation and bounding-box centre)."""
    m = np.eye(4)
    m[:3, :3] = obj.rotation
    m[:3, 3] = obj.position
    return m


def _with_pose(obj: SceneObject, pose: Array) -> SceneObject:
    return obj.moved(np.array(pose[:3, 3], dtype=np.float64), quat_from_matrix(pose[:3, :3]))


def _rigid_inverse(m: Array) -> Array:
    """Inverse of a rigid ``4 x 4`` pose."""
    out = np.eye(4)
    out[:3, :3] = m[:3, :3].T
    out[:3, 3] = -m[:3, :3].T @ m[:3, 3]
    return out


def _angle(a: Array, b: Array) -> float:
    """Angle of the rotation between two rotation matrices."""
    c = 0.5 * (float(np.trace(a.T @ b)) - 1.0)
    return float(math.acos(min(1.0, max(-1.0, c))))


def _rotation_between(u: Array, v: Array) -> Array:
    """Quaternion of the smallest rotation taking unit vector ``u`` to unit vector ``v``."""
    axis = np.cross(u, v)
    s = float(np.linalg.norm(axis))
    c = float(u @ v)
    if s < 1e-12:
        if c > 0:
            return np.array([1.0, 0.0, 0.0, 0.0])
        other = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        return quat_from_axis_angle(np.cross(u, other), math.pi)
    return quat_from_axis_angle(axis, math.atan2(s, c))


@functools.lru_cache(maxsize=256)
def _symmetries(kind: str, extents: tuple[float, ...]) -> tuple[Array, ...]:
    """Local rotations (signed permutations, det +1) that map a box or tray onto itself."""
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


def _equivalent_rotation(shape: Shape, r_target: Array, r_current: Array) -> Array:
    """The rotation equivalent to ``r_target`` under the shape's symmetry nearest ``r_current``."""
    if isinstance(shape, Ball):
        return r_current.copy()
    if isinstance(shape, Cylinder):
        a = r_target[:, 2] if float(r_target[:, 2] @ r_current[:, 2]) >= 0 else -r_target[:, 2]
        return quat_to_matrix(_rotation_between(r_current[:, 2], a)) @ r_current
    if isinstance(shape, (Box, Tray)):
        ext = tuple(float(v) for v in shape.extents)
        best = min(_symmetries(shape.kind, ext), key=lambda p: _angle(r_current, r_target @ p))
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
    r_b = _equivalent_rotation(a.shape, b.rotation, a.rotation) if symmetric else b.rotation
    return d, _angle(a.rotation, r_b)


# --------------------------------------------------------------------------- MuJoCo
def mujoco_available() -> bool:
    """Whether the MuJoCo extra (``torchsym[physics]``) can be imported."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def _import_mujoco() -> ModuleType:
    try:
        import mujoco
    except ImportError as err:
        raise ImportError(_MISSING_MUJOCO) from err
    return mujoco


def _simulate(scene: Scene, duration: float) -> Scene | None:
    """The scene after ``duration`` seconds of MuJoCo from rest (``None`` if it diverged)."""
    mujoco = _import_mujoco()
    from scenegen.physics import scene_to_mjcf

    model = mujoco.MjModel.from_xml_string(scene_to_mjcf(scene))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    n_steps = round(duration / model.opt.timestep)
    if n_steps > 0:
        mujoco.mj_step(model, data, nstep=n_steps)
    if int(data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number) > 0:
        return None
    objs = []
    for o in scene.objects:
        body = model.body(o.name).id
        adr = int(model.jnt_qposadr[model.body_jntadr[body]])
        qpos = np.array(data.qpos[adr : adr + 7], dtype=np.float64)  # position, (w, x, y, z)
        if not np.all(np.isfinite(qpos)):
            return None
        objs.append(o.moved(qpos[:3], qpos[3:]))
    return scene.replace(objects=tuple(objs))


# --------------------------------------------------------------------------- settling
def _penetrates(scene: Scene, name: str) -> bool:
    """Whether the named object overlaps the table or another object beyond ``tol.contact``."""
    o = scene[name]
    if table_penetration(o, scene.table) > tol.contact:
        return True
    backend = default_backend()
    lo, hi = o.aabb()
    for s in scene.objects:
        if s.name == name:
            continue
        slo, shi = s.aabb()
        if float(np.max(np.maximum(slo - hi, lo - shi))) > -tol.contact:
            continue
        if backend.signed_distance(o, s) < -tol.contact:
            return True
    return False


def _drop(scene: Scene, name: str, max_lift: float) -> Scene | None:
    """Rule 1: the object straight down (or up by at most ``max_lift``) onto a surface."""
    o = scene[name]
    bottom = o.bottom_z()
    lo, hi = o.aabb()
    heights = []
    if bool(scene.table.contains_xy(o.com[:2])):
        heights.append(0.0)
    for s in scene.objects:
        if s.name == name:
            continue
        slo, shi = s.aabb()
        if np.any(slo[:2] >= hi[:2]) or np.any(lo[:2] >= shi[:2]):
            continue  # not under or over it
        heights.extend([z for z, _ in top_surfaces(s)] or [s.top_z()])
    for h in sorted({h for h in heights if h <= bottom + max_lift}, reverse=True):
        if abs(h - bottom) < 1e-9:
            continue
        cand = scene.with_object(o.moved(o.position + np.array([0.0, 0.0, h - bottom])))
        if not _penetrates(cand, name):
            return cand
    return None


def _flattened(obj: SceneObject) -> SceneObject:
    """The object turned by the smallest rotation into a flat resting orientation."""
    s = obj.shape
    if isinstance(s, Ball):
        return obj
    r = obj.rotation
    if isinstance(s, Cylinder):
        a = r[:, 2]
        if abs(a[2]) >= 0.5:
            source, target = a, np.array([0.0, 0.0, math.copysign(1.0, a[2])])
        else:
            source, target = a, np.array([a[0], a[1], 0.0]) / math.hypot(a[0], a[1])
    elif isinstance(s, Tray):
        source, target = r[:, 2], np.array([0.0, 0.0, 1.0])
    else:
        k = int(np.argmax(np.abs(r[2, :])))
        source, target = r[:, k], np.array([0.0, 0.0, math.copysign(1.0, r[2, k])])
    q = quat_multiply(_rotation_between(source, target), obj.quaternion)
    return obj.moved(quaternion=q / np.linalg.norm(q))


def _free_spot(
    scene: Scene,
    obj: SceneObject,
    near: Array,
    clearance: float,
    edge_margin: float,
    grid: float,
    avoid: list[tuple[Array, Array]] | None = None,
) -> SceneObject | None:
    """The object (in its current orientation) on the table at the free spot nearest ``near``.

    Free: its bounding box lies ``edge_margin`` inside the table and keeps ``clearance`` (in
    xy) from the bounding boxes of the other objects of ``scene`` and from ``avoid`` (pairs of
    xy corners ``(lower, upper)``).
    """
    h = obj.world_half_extents()
    room = 0.5 * np.asarray(scene.table.extents, dtype=np.float64) - edge_margin - h[:2]
    if np.any(room < 0):
        return None
    axes = [np.arange(-math.floor(r / grid), math.floor(r / grid) + 1) * grid for r in room]
    xy = np.stack(np.meshgrid(axes[0], axes[1], indexing="ij"), axis=-1).reshape(-1, 2)
    boxes = [
        (o.aabb()[0][:2], o.aabb()[1][:2]) for o in scene.objects if o.name != obj.name
    ] + list(avoid or [])
    if boxes:
        lo_b = np.array([b[0] for b in boxes])  # K x 2
        hi_b = np.array([b[1] for b in boxes])
        gap = np.max(
            np.maximum(lo_b[None] - (xy[:, None] + h[:2]), (xy[:, None] - h[:2]) - hi_b[None]),
            axis=-1,
        )  # G x K
        xy = xy[np.all(gap >= clearance, axis=1)]
    if not len(xy):
        return None
    best = xy[int(np.argmin(np.sum((xy - near[:2]) ** 2, axis=1)))]
    return obj.moved(np.array([best[0], best[1], h[2]]))


def _resolve(scene: Scene, prefer: str | None, cfg: SettleConfig, events: list[str]) -> Scene:
    """Apply the drop and fall rules until the scene is steady and free of penetration."""
    tried_lift: set[str] = set()
    for _ in range(4 * len(scene) + 4):
        report = check_steady(scene)
        if report.steady:
            return scene
        bad: dict[str, set[str]] = {}
        for issue in report.issues:
            bad.setdefault(issue.object, set()).add(issue.code)
        for p in penetrations(scene):
            for n in (p.a, p.b):
                if n != TABLE:
                    bad.setdefault(n, set()).add("penetration")
        floating = [n for n, codes in bad.items() if codes == {"floating"}]
        if floating:
            name = min(floating, key=lambda n: (scene[n].bottom_z(), scene.index(n)))
            dropped = _drop(scene, name, cfg.max_lift)
            if dropped is not None:
                dz = scene[name].bottom_z() - dropped[name].bottom_z()
                events.append(f"{name} dropped {1e3 * dz:.1f} mm")
                scene = dropped
                continue
        else:
            name = max(
                bad,
                key=lambda n: (n == prefer, scene[n].bottom_z(), scene[n].top_z(), -scene.index(n)),
            )
            if "penetration" in bad[name] and name not in tried_lift:
                tried_lift.add(name)
                dropped = _drop(scene, name, cfg.max_lift)
                if dropped is not None:
                    dz = dropped[name].bottom_z() - scene[name].bottom_z()
                    events.append(f"{name} settled vertically by {1e3 * dz:+.1f} mm")
                    scene = dropped
                    continue
        o = scene[name]
        spot = _free_spot(
            scene, _flattened(o), o.position, cfg.clearance, cfg.edge_margin, cfg.grid
        )
        if spot is None:
            raise SettleError(
                f"{name} fell ({', '.join(sorted(bad[name]))}) and no free spot is left on the "
                "table"
            )
        events.append(
            f"{name} fell ({', '.join(sorted(bad[name]))}) to the table at "
            f"({spot.position[0]:.3f}, {spot.position[1]:.3f})"
        )
        scene = scene.with_object(spot)
    report = check_steady(scene)
    if report.steady:
        return scene
    raise SettleError(f"the settle rules could not make the scene steady: {report.issues}")


def settle_scene(
    scene: Scene, released: str | None = None, config: SettleConfig | None = None
) -> tuple[Scene, SettleOutcome]:
    """Settle a released scene: MuJoCo where installed, then the analytic rules.

    See the module docstring for the rules.

    Args:
        scene: The scene just after a release.
        released: The object just released: the first to fall when several are unsteady.
        config: Settle options (default :class:`SettleConfig`).

    Returns:
        ``(settled scene, outcome)``; the settled scene is steady and free of penetration.

    Raises:
        ImportError: For ``method="mujoco"`` without MuJoCo.
        SettleError: If the rules find no steady arrangement.
    """
    cfg = config or SettleConfig()
    if released is not None and released not in scene:
        raise ValueError(f"released: no object named {released!r} in the scene ({scene.names})")
    method = cfg.method
    if method == "auto":
        method = "mujoco" if mujoco_available() else "analytic"
    start = scene
    steady = check_steady(scene).steady
    events: list[str] = []
    if method == "mujoco":
        sim = _simulate(scene, cfg.duration)
        if sim is None:
            events.append("MuJoCo diverged: analytic rules only")
        else:
            dpos = np.array(
                [np.linalg.norm(a.position - b.position) for a, b in zip(scene, sim, strict=True)]
            )
            drot = np.array(
                [
                    float(rotation_angle(a.quaternion, b.quaternion))
                    for a, b in zip(scene, sim, strict=True)
                ]
            )
            still = (dpos <= cfg.still_translation) & (drot <= cfg.still_rotation)
            if not steady or not np.all(still):
                # an analytically unsteady scene always takes the simulated poses, even when
                # the motion was small (a leaning box tipping 1 degree onto its wall)
                names = [o.name for o, ok in zip(scene, still, strict=True) if not ok]
                events.append(f"MuJoCo moved {', '.join(names) or 'nothing far'}")
                scene = sim
    if not (steady and scene is start):
        scene = _resolve(scene, released, cfg, events)
    moved = tuple(
        a.name
        for a, b in zip(start.objects, scene.objects, strict=True)
        if not (
            np.array_equal(a.position, b.position) and np.array_equal(a.quaternion, b.quaternion)
        )
    )
    return scene, SettleOutcome(method, steady, moved, tuple(events))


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
        plan: A successful plan for ``obj`` (:class:`kinematics.planning.Plan`, or anything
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
    planned_obj = _with_pose(start, planned)
    if grasp_failed:
        d, a = pose_error(start, planned_obj)
        return scene, ExecutionRecord(
            obj, object_pose(start), planned.copy(), None, object_pose(start), True, e, None, d, a
        )
    released = np.eye(4)
    released[:3, :3] = (
        quat_to_matrix(quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), e[2])) @ planned[:3, :3]
    )
    released[:3, 3] = planned[:3, 3] + np.array([e[0], e[1], 0.0])
    out, outcome = settle_scene(scene.with_object(_with_pose(start, released)), obj, settle)
    achieved = out[obj]
    d, a = pose_error(achieved, planned_obj)
    record = ExecutionRecord(
        obj,
        object_pose(start),
        planned.copy(),
        released,
        object_pose(achieved),
        False,
        e,
        outcome,
        d,
        a,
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


# --------------------------------------------------------------------------- build
Planner = Callable[..., PlanLike]


def _default_planner() -> Planner:
    from kinematics.planning import plan_pick_place

    return plan_pick_place


def _check_targets(scene: Scene, target: Scene) -> None:
    if not isinstance(target, Scene):
        raise TypeError(f"target_scene: expected a Scene, got {type(target).__name__}")
    have, want = set(scene.names), set(target.names)
    if have != want:
        raise ValueError(
            "target_scene: must hold the same objects as scene; "
            f"missing {sorted(have - want)}, unknown {sorted(want - have)}"
        )
    for o in scene.objects:
        if target[o.name].shape != o.shape:
            raise ValueError(
                f"target_scene: object {o.name!r} has shape {target[o.name].shape} there but "
                f"{o.shape} in scene"
            )
    if tuple(target.table.extents) != tuple(scene.table.extents):
        raise ValueError(
            f"target_scene: table {target.table.extents} differs from scene's {scene.table.extents}"
        )


def _carried(supports: Mapping[str, tuple[str, ...]]) -> dict[str, set[str]]:
    """For each object, everything resting on it directly or through others."""
    direct: dict[str, set[str]] = {n: set() for n in supports}
    for n, sup in supports.items():
        for s in sup:
            if s in direct and s != n:
                direct[s].add(n)
    out = {}
    for n in supports:
        seen: set[str] = set()
        stack = list(direct[n])
        while stack:
            k = stack.pop()
            if k not in seen and k != n:
                seen.add(k)
                stack.extend(direct[k])
        out[n] = seen
    return out


class _Goals:
    """Goal poses of every object given the current scene, and whether each is in place."""

    def __init__(
        self,
        current: Scene,
        target: Scene,
        target_supports: Mapping[str, tuple[str, ...]],
        placed: Mapping[str, bool],
        cfg: BuildConfig,
    ) -> None:
        self.pose: dict[str, Array] = {}
        self.ok: dict[str, bool] = {}
        self._target_eq: dict[str, Array] = {}
        self._cur, self._tgt, self._sup, self._placed, self._cfg = (
            current,
            target,
            target_supports,
            placed,
            cfg,
        )
        for n in current.names:
            self._visit(n, set())

    def _visit(self, n: str, visiting: set[str]) -> None:
        if n in self.pose:
            return
        visiting = visiting | {n}
        cfg = self._cfg
        cur = self._cur[n]
        t = object_pose(self._tgt[n])
        delta = np.eye(4)
        sup = [y for y in self._sup.get(n, ()) if y not in (TABLE, n)]
        if cfg.relative_to_support and len(sup) == 1 and sup[0] not in visiting:
            y = sup[0]
            self._visit(y, visiting)
            if self.ok[y]:
                delta = object_pose(self._cur[y]) @ _rigid_inverse(self._target_eq[y])
                if np.allclose(delta, np.eye(4), rtol=0.0, atol=1e-12):
                    delta = np.eye(4)  # the support is where the target has it: exact goal
        goal = delta @ t
        if cfg.symmetric:
            goal[:3, :3] = _equivalent_rotation(cur.shape, goal[:3, :3], cur.rotation)
        self.pose[n] = goal
        self._target_eq[n] = _rigid_inverse(delta) @ goal
        d = float(np.linalg.norm(cur.position - goal[:3, 3]))
        a = _angle(cur.rotation, goal[:3, :3])
        if self._placed[n]:
            self.ok[n] = d <= cfg.accept_position and a <= cfg.accept_rotation
        else:
            self.ok[n] = d <= cfg.move_position and a <= cfg.move_rotation

    def object_at_goal(self, n: str) -> SceneObject:
        return _with_pose(self._cur[n], self.pose[n])


def _occupants(current: Scene, goal_obj: SceneObject, ok: Mapping[str, bool]) -> set[str]:
    """Objects not yet in place that overlap the given object at its goal."""
    backend = default_backend()
    lo, hi = goal_obj.aabb()
    out = set()
    for w in current.objects:
        if w.name == goal_obj.name or ok[w.name]:
            continue
        wlo, whi = w.aabb()
        if float(np.max(np.maximum(wlo - hi, lo - whi))) > -tol.contact:
            continue
        if backend.signed_distance(goal_obj, w) < -tol.contact:
            out.add(w.name)
    return out


def build(
    robot: Robot,
    scene: Scene,
    target_scene: Scene,
    planner: Planner | None = None,
    noise: NoiseModel | None = None,
    rng: np.random.Generator | None = None,
    max_operations: int | None = None,
    *,
    config: BuildConfig | None = None,
    planner_config: Any = None,
) -> BuildResult:
    """Build ``target_scene`` from ``scene`` by noisy simulated pick-and-place.

    Sequencing, re-evaluated after every operation on the current simulated scene:

    1. *Goals and what must move.* An object's goal is its target pose; where its target
       rests on one other object and that support is in place, the goal follows the support
       (:attr:`BuildConfig.relative_to_support`). An object must move while it is farther
       from its goal than ``move_position`` / ``move_rotation`` (``accept_*`` once the robot
       has placed it).
    2. *Blockers.* An object that must move waits for (a) everything resting on it now
       (unstack first), (b) its target supports that are not in place yet (stack bottom-up)
       and (c) objects not in place that it would penetrate at its goal (move blockers away).
    3. *Choice.* Of the objects with no blocker, the one with the fewest attempts, then the
       lowest goal, then the first in the scene, is planned and executed.
    4. *Deadlock* (every object waits, e.g. a tower A on B to become B on A at the same
       spot, or two objects trading places): the highest blocker with nothing on it is
       parked at the free table spot nearest to it, clear of every object and every goal
       footprint, and comes back later.

    A failed plan, a failed grasp or an object that ends out of tolerance is a failed operation;
    an object is skipped after :attr:`BuildConfig.max_attempts` failed operations.

    Args:
        robot: The robot (passed to the planner).
        scene: The objects on the table now.
        target_scene: The arrangement to build: the same object names and shapes.
        planner: ``planner(robot, scene, obj, target_pose[, config=...]) -> Plan``; default
            :func:`kinematics.planning.plan_pick_place` (imported when first needed).
        noise: The noise model (default :class:`NoiseModel`).
        rng: The random generator (default ``numpy.random.default_rng(0)``).
        max_operations: At most this many operations (default ``4 * len(scene) + 4``).
        config: Tolerances and policies (default :class:`BuildConfig`).
        planner_config: Passed to the planner as ``config=`` when given.

    Returns:
        The :class:`BuildResult`: the operations, the built and the sensed scene.

    Raises:
        ValueError: If ``target_scene`` holds other objects, shapes or table than ``scene``,
            or ``max_operations`` is negative.
        TypeError: For a ``noise``, ``rng`` or ``config`` of the wrong type.
    """
    t_start = time.perf_counter()
    if not isinstance(scene, Scene):
        raise TypeError(f"scene: expected a Scene, got {type(scene).__name__}")
    _check_targets(scene, target_scene)
    noise = _check_noise(NoiseModel() if noise is None else noise)
    rng = _check_rng(np.random.default_rng(0) if rng is None else rng)
    cfg = BuildConfig() if config is None else config
    if not isinstance(cfg, BuildConfig):
        raise TypeError(f"config: expected a BuildConfig, got {type(cfg).__name__}")
    limit = 4 * len(scene) + 4 if max_operations is None else int(max_operations)
    if limit < 0:
        raise ValueError(f"max_operations must be >= 0, got {max_operations}")
    plan_fn = _default_planner() if planner is None else planner

    names = scene.names
    target_supports = check_steady(target_scene).supports
    placed = {n: False for n in names}
    attempts = {n: 0 for n in names}
    failures = {n: 0 for n in names}
    given_up: list[str] = []
    ops: list[Operation] = []
    current = scene
    while len(ops) < limit:
        goals = _Goals(current, target_scene, target_supports, placed, cfg)
        todo = [n for n in names if not goals.ok[n] and n not in given_up]
        if not todo:
            break
        above = _carried(check_steady(current).supports)
        stand_in_way: dict[str, set[str]] = {}
        ready = []
        for x in todo:
            in_way = set(above[x]) | _occupants(current, goals.object_at_goal(x), goals.ok)
            pending = {
                y for y in target_supports.get(x, ()) if y not in (TABLE, x) and not goals.ok[y]
            }
            stand_in_way[x] = in_way
            if not in_way and not pending:
                ready.append(x)
        if ready:
            x = min(
                ready,
                key=lambda n: (
                    attempts[n],
                    float(goals.object_at_goal(n).bottom_z()),
                    names.index(n),
                ),
            )
            purpose, target_pose = "place", goals.pose[x]
        else:
            cands = {c for x in todo for c in stand_in_way[x]}
            cands = {c for c in cands if not above[c] and c not in given_up}
            if not cands:
                break  # waiting on objects that were given up
            x = max(cands, key=lambda n: (current[n].top_z(), -names.index(n)))
            avoid = []
            for n in names:
                g = goals.object_at_goal(n)
                lo, hi = g.aabb()
                avoid.append((lo[:2], hi[:2]))
            o = current[x]
            spot = _free_spot(
                current,
                _flattened(o),
                o.position,
                cfg.park_clearance,
                cfg.settle.edge_margin,
                cfg.settle.grid,
                avoid,
            )
            if spot is None:
                break
            purpose, target_pose = "park", object_pose(spot)
        if purpose == "place":
            target_pose = _nudged(current, x, target_pose, cfg.nudge)
        pcfg = planner_config
        if attempts[x] and (planner is None or planner_config is not None):
            pcfg = _reseeded(planner_config, attempts[x])
        op, current = _operate(
            robot, current, x, purpose, target_pose, plan_fn, pcfg, noise, rng, cfg
        )
        ops.append(op)
        attempts[x] += 1
        placed[x] = purpose == "place" and op.success
        failures[x] += not op.success
        if failures[x] >= cfg.max_attempts:
            given_up.append(x)

    goals = _Goals(current, target_scene, target_supports, placed, cfg)
    unbuilt = tuple(n for n in names if not goals.ok[n])
    sensed = sense(current, noise, rng)
    return BuildResult(
        operations=tuple(ops),
        built=current,
        sensed=sensed,
        success=not unbuilt and check_steady(current).steady,
        failed_operations=sum(not op.success for op in ops),
        seconds=time.perf_counter() - t_start,
        unbuilt=unbuilt,
        given_up=tuple(given_up),
    )


def _nudged(current: Scene, x: str, target_pose: Array, limit: float) -> Array:
    """``target_pose`` moved clear of the objects it now overlaps, by at most ``limit``.

    Each overlap with another object moves the goal by its depth plus a millimetre: straight up
    where the goal rests on that object (its bottom above the other's centre), otherwise
    horizontally away from the other's centre. Overlaps with the table lift the goal.
    """
    from scenegen.collision import penetrations

    pose = np.array(target_pose, dtype=np.float64, copy=True)
    others = tuple(o for o in current.objects if o.name != x)
    for _ in range(4):
        placed = _with_pose(current[x], pose)
        clash = [
            p for p in penetrations(current.replace(objects=(*others, placed))) if x in (p.a, p.b)
        ]
        if not clash:
            break
        for p in clash:
            other = p.b if p.a == x else p.a
            step = p.depth + 1e-3
            if other == TABLE or placed.bottom_z() > current[other].position[2]:
                pose[2, 3] += step
                continue
            away = pose[:2, 3] - current[other].position[:2]
            n = float(np.linalg.norm(away))
            pose[:2, 3] += step * (away / n if n > 1e-9 else np.array([1.0, 0.0]))
    else:
        placed = _with_pose(current[x], pose)
        if any(x in (p.a, p.b) for p in penetrations(current.replace(objects=(*others, placed)))):
            return target_pose
    if float(np.linalg.norm(pose[:3, 3] - target_pose[:3, 3])) > limit:
        return target_pose
    return pose


def _reseeded(planner_config: Any, attempt: int) -> Any:
    """The planner configuration with another seed for a new attempt at the same object."""
    from kinematics.planning import PlannerConfig

    base = PlannerConfig() if planner_config is None else planner_config
    if not hasattr(base, "generator"):
        return planner_config
    return dataclasses.replace(base, generator=int(base.generator) + 7919 * attempt)


def _operate(
    robot: Robot,
    current: Scene,
    x: str,
    purpose: str,
    target_pose: Array,
    plan_fn: Planner,
    planner_config: Any,
    noise: NoiseModel,
    rng: np.random.Generator,
    cfg: BuildConfig,
) -> tuple[Operation, Scene]:
    """Plan and execute one operation of :func:`build`."""
    t0 = time.perf_counter()
    if planner_config is None:
        plan = plan_fn(robot, current, x, target_pose.copy())
    else:
        plan = plan_fn(robot, current, x, target_pose.copy(), config=planner_config)
    planning = float(getattr(plan, "seconds", time.perf_counter() - t0))
    target_obj = _with_pose(current[x], target_pose)
    if not plan.success:
        d, _ = pose_error(current[x], target_obj)
        op = Operation(
            x,
            purpose,
            target_pose,
            False,
            str(getattr(plan, "reason", "")),
            False,
            planning,
            time.perf_counter() - t0,
            math.nan,
            d,
            False,
            None,
            plan,
        )
        return op, current
    new, rec = execute(current, plan, x, noise, rng, settle=cfg.settle)
    d, a = pose_error(new[x], target_obj, cfg.symmetric)
    ok = not rec.grasp_failed and d <= cfg.accept_position and a <= cfg.accept_rotation
    op = Operation(
        x,
        purpose,
        target_pose,
        True,
        str(getattr(plan, "reason", "")),
        rec.grasp_failed,
        planning,
        time.perf_counter() - t0,
        rec.position_error,
        d,
        ok,
        rec,
        plan,
    )
    return op, new
