"""Building a queried scene: the objects on the table into a target arrangement.

:func:`build` turns the objects on the table into a target arrangement of the same objects,
one pick-and-place at a time (unstacking before stacking, moving blockers away), planning each
operation against the current simulated scene (by default with
:func:`kinematics.planning.regrasp.plan_regrasp`: one pick-and-place, or two through an
intermediate placement where the object turns onto another face) and executing it with noise
(:func:`kinematics.execution.execute`); the result holds every :class:`Operation`, the built
scene and the scene as sensed (:func:`kinematics.execution.sense`), which the teacher labels.

Shapes: poses are ``4 x 4`` homogeneous matrices (world frame) of an object's frame. All lengths
are metres, angles radians, times seconds.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from kinematics.execution import (
    ExecutionRecord,
    NoiseModel,
    _check_noise,
    _check_rng,
    execute,
    sense,
)
from kinematics.planning import PlannerConfig
from kinematics.planning.goals import check_goals
from kinematics.planning.regrasp import RegraspConfig, plan_regrasp
from scenegen.collision import penetrates, penetrations
from scenegen.poses import (
    equivalent_rotation,
    matrix_angle,
    pose_error,
    pose_matrix,
    rigid_inverse,
    with_pose,
)
from scenegen.scene import Scene, SceneObject
from scenegen.settle import SettleConfig, flattened, nearest_free_spot
from scenegen.stability import TABLE, check_steady

if TYPE_CHECKING:
    from kinematics.planning import Planner
    from kinematics.robot import Robot

__all__ = ["BuildConfig", "BuildResult", "Operation", "build"]

Array = NDArray[np.float64]


# --------------------------------------------------------------------------- configuration
@dataclasses.dataclass(frozen=True, kw_only=True)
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
        regrasp: How the default planner turns an object onto another face
            (:func:`kinematics.planning.regrasp.plan_regrasp`); the transfer from an
            intermediate placement is planned after the first has been executed, from where
            the object landed.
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
    regrasp: RegraspConfig = dataclasses.field(
        default_factory=lambda: RegraspConfig(plan_second=False)
    )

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
@dataclasses.dataclass(frozen=True, kw_only=True)
class Operation:
    """One pick-and-place of :func:`build` (planned, and executed where the plan succeeded).

    Attributes:
        object: The object's name.
        purpose: ``"place"`` (to its goal), ``"park"`` (out of the way, to come back later) or
            ``"regrasp"`` (to an intermediate placement with the goal's face down, from which
            the next operation places it).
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


@dataclasses.dataclass(frozen=True, kw_only=True)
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


# --------------------------------------------------------------------------- build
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
        t = pose_matrix(self._tgt[n])
        delta = np.eye(4)
        sup = [y for y in self._sup.get(n, ()) if y not in (TABLE, n)]
        if cfg.relative_to_support and len(sup) == 1 and sup[0] not in visiting:
            y = sup[0]
            self._visit(y, visiting)
            if self.ok[y]:
                delta = pose_matrix(self._cur[y]) @ rigid_inverse(self._target_eq[y])
                if np.allclose(delta, np.eye(4), rtol=0.0, atol=1e-12):
                    delta = np.eye(4)  # the support is where the target has it: exact goal
        goal = delta @ t
        if cfg.symmetric:
            goal[:3, :3] = equivalent_rotation(cur.shape, goal[:3, :3], cur.rotation)
        self.pose[n] = goal
        self._target_eq[n] = rigid_inverse(delta) @ goal
        d = float(np.linalg.norm(cur.position - goal[:3, 3]))
        a = matrix_angle(cur.rotation, goal[:3, :3])
        if self._placed[n]:
            self.ok[n] = d <= cfg.accept_position and a <= cfg.accept_rotation
        else:
            self.ok[n] = d <= cfg.move_position and a <= cfg.move_rotation

    def object_at_goal(self, n: str) -> SceneObject:
        return with_pose(self._cur[n], self.pose[n])


def _occupants(current: Scene, goal_obj: SceneObject, ok: Mapping[str, bool]) -> set[str]:
    """Objects not yet in place that overlap the given object at its goal."""
    return {
        w.name
        for w in current.objects
        if w.name != goal_obj.name and not ok[w.name] and penetrates(goal_obj, w)
    }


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
        planner: ``planner(robot, scene, obj, target_pose[, config=...]) -> PlanLike``; default
            :func:`kinematics.planning.regrasp.plan_regrasp` (with ``config.regrasp`` and the
            other objects' goal footprints kept clear of intermediate placements). A plan with
            an ``intermediate`` pose is executed as a ``"regrasp"`` operation to that pose.
        noise: The noise model (default :class:`NoiseModel`).
        rng: The random generator (default ``numpy.random.default_rng(0)``).
        max_operations: At most this many operations (default ``4 * len(scene) + 4``).
        config: Tolerances and policies (default :class:`BuildConfig`).
        planner_config: Passed to the planner as ``config=`` when given.

    Returns:
        The :class:`BuildResult`: the operations, the built and the sensed scene.

    Raises:
        UnreachableGoalError: Before any motion, for a goal outside the robot's workspace or
            inside another object (:func:`kinematics.planning.goals.check_goals`).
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
    check_goals(robot, scene, target_scene, overlap=cfg.nudge)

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
            avoid = _footprints(goals, names)
            o = current[x]
            spot = nearest_free_spot(
                current,
                flattened(o),
                o.position,
                cfg.park_clearance,
                cfg.settle.edge_margin,
                cfg.settle.grid,
                avoid,
            )
            if spot is None:
                break
            purpose, target_pose = "park", pose_matrix(spot)
        if purpose == "place":
            target_pose = _nudged(current, x, target_pose, cfg.nudge)
        pcfg = planner_config
        if attempts[x] and (planner is None or planner_config is not None):
            pcfg = _reseeded(planner_config, attempts[x])
        plan_fn = planner or functools.partial(
            plan_regrasp, regrasp=cfg.regrasp, avoid=_footprints(goals, names, x)
        )
        op, current = _operate(
            robot, current, x, purpose, target_pose, plan_fn, pcfg, noise, rng, cfg
        )
        ops.append(op)
        attempts[x] += 1
        placed[x] = op.purpose == "place" and op.success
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
    pose = np.array(target_pose, dtype=np.float64, copy=True)
    others = tuple(o for o in current.objects if o.name != x)
    for _ in range(4):
        placed = with_pose(current[x], pose)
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
        placed = with_pose(current[x], pose)
        if any(x in (p.a, p.b) for p in penetrations(current.replace(objects=(*others, placed)))):
            return target_pose
    if float(np.linalg.norm(pose[:3, 3] - target_pose[:3, 3])) > limit:
        return target_pose
    return pose


def _reseeded(planner_config: Any, attempt: int) -> Any:
    """The planner configuration with another seed for a new attempt at the same object."""
    base = PlannerConfig() if planner_config is None else planner_config
    if not hasattr(base, "generator"):
        return planner_config
    return dataclasses.replace(base, generator=int(base.generator) + 7919 * attempt)


def _footprints(
    goals: _Goals, names: tuple[str, ...], skip: str | None = None
) -> list[tuple[Array, Array]]:
    """The xy bounding boxes of the objects at their goals (but ``skip``'s)."""
    out = []
    for n in names:
        if n != skip:
            lo, hi = goals.object_at_goal(n).aabb()
            out.append((lo[:2], hi[:2]))
    return out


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
    via = getattr(plan, "intermediate", None)
    if plan.success and via is not None:  # a regrasp: first to the intermediate placement
        purpose, target_pose = "regrasp", np.asarray(via, dtype=np.float64)
    steps = getattr(plan, "steps", None)
    kept = steps[0] if steps else plan  # the transfer that is executed now
    target_obj = with_pose(current[x], target_pose)
    if plan.success:
        new, rec = execute(current, plan, x, noise, rng, settle=cfg.settle)
        d, a = pose_error(new[x], target_obj, cfg.symmetric)
        ok = not rec.grasp_failed and d <= cfg.accept_position and a <= cfg.accept_rotation
    else:  # nothing is executed: the scene stays as it is
        new, rec = current, None
        d, _ = pose_error(current[x], target_obj)
        ok = False
    op = Operation(
        object=x,
        purpose=purpose,
        target_pose=target_pose,
        plan_success=bool(plan.success),
        plan_reason=str(getattr(plan, "reason", "")),
        grasp_failed=rec is not None and rec.grasp_failed,
        planning_seconds=planning,
        seconds=time.perf_counter() - t0,
        planned_error=math.nan if rec is None else rec.position_error,
        target_error=d,
        success=ok,
        execution=rec,
        plan=kept,
    )
    return op, new
