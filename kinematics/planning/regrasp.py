"""Regrasping: turning an object onto another face through an intermediate placement.

One pick-and-place keeps the object rigidly in the hand, so it turns the object only as far as
the wrist turns between the grasp and the release. Turning a box or a cylinder onto another
face is a quarter turn about a horizontal axis; the planner seeds such grasps half-way between
the two orientations (:meth:`~kinematics.planning.hint.PlaceHint.source_approaches`), but
near other objects, on a support or at the edge of the workspace there is often no room for
the tilted hand at one of the two ends.

**Why not the full regrasp graph.** The classic regrasp graph (Tournassoud, Lozano-Perez and
Mazer, *Regrasping*, ICRA 1987) has a node per (stable placement x grasp) pair and an edge per
transit or transfer motion, searched for a path, every edge checked by a motion planner. For
the objects here every stable placement is one quarter turn from every other placement of
another face class (a box's three pairs of faces, a cylinder standing or lying), so a shortest
path has one or two transfers, and what costs time is checking edges (one to three seconds
each), not searching. This module therefore walks the graph's short paths directly, cheapest
first, and stops at the first that validates:

1. the direct transfer (:func:`~kinematics.planning.pick_place.plan_pick_place`);
2. a transfer to an *intermediate placement* with the goal's face down, on free table space,
   reached by the shortest turn about a horizontal axis (the turn a tilted grasp makes in open
   space), then a transfer from there to the goal that only moves the object and turns it
   about the vertical (a top-down grasp at both ends). Spots are tried in order: where the
   object is now, next to the goal, and at the middle of the workspace, each the nearest free
   spot (:func:`scenegen.settle.nearest_free_spot`, clear of the other objects and of every
   footprint in ``avoid`` by :attr:`RegraspConfig.clearance`).

Every transfer is planned and validated on exact geometry like any other plan, intermediate
placements included; a :class:`RegraspPlan` succeeds only when every step it planned did.

Shapes: poses ``4 x 4`` local-to-world, metres, radians.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from torch import Tensor

from kinematics.planning.config import PlannerConfig
from kinematics.planning.hint import face_turn
from kinematics.planning.pick_place import plan_pick_place
from kinematics.planning.records import MotionPlan
from kinematics.robot import Robot
from scenegen.poses import pose_matrix, with_pose
from scenegen.scene import Scene, SceneObject
from scenegen.settle import nearest_free_spot
from scenegen.transforms import quat_between, quat_to_matrix

__all__ = [
    "FACE_CHANGE",
    "RegraspConfig",
    "RegraspPlan",
    "intermediate_rotation",
    "plan_regrasp",
]

logger = logging.getLogger(__name__)

_UP = np.array([0.0, 0.0, 1.0])

FACE_CHANGE = math.radians(20.0)
"""A goal whose up axis is turned more than this from the object's is a face change."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class RegraspConfig:
    """Settings of :func:`plan_regrasp`.

    Attributes:
        face_change: A goal whose up axis is turned more than this from the object's (radians)
            is a face change (below it the object keeps its face: one transfer).
        direct_attempts: Validated grasps the direct transfer tries for a face change before
            the intermediate placements (``PlannerConfig.grasp_attempts`` for the rest).
        spots: Intermediate spots tried at most.
        clearance: Gap (m) an intermediate placement keeps from other objects and footprints.
        edge_margin: Distance (m) it keeps from the table's edge.
        grid: Spacing (m) of the free spots searched.
        workspace_centre: A point (x, y) where the arm reaches with a vertical or tilted hand.
        direct: Try the direct transfer first (``False``: always go through an intermediate
            placement for a face change, e.g. to draw one).
        plan_second: Plan (and validate) the transfer from the intermediate placement to the
            goal too; :func:`kinematics.build.build` plans it after executing the first,
            from where the object really landed, and turns this off.
    """

    face_change: float = FACE_CHANGE
    direct_attempts: int = 1
    spots: int = 3
    clearance: float = 0.03
    edge_margin: float = 0.03
    grid: float = 0.02
    workspace_centre: tuple[float, float] = (0.0, 0.0)
    direct: bool = True
    plan_second: bool = True


@dataclasses.dataclass(frozen=True, kw_only=True)
class RegraspPlan:
    """A move of one object to a goal pose: one transfer, or two through a placement.

    Attributes:
        success: Every planned step validated.
        reason: Why not (empty on success): the reason of every alternative tried.
        steps: The planned transfers in order (on failure the last one tried, possibly none).
        intermediate: The intermediate placement's pose, ``4 x 4``, or ``None`` (direct).
        seconds: Wall time of the whole search.
    """

    success: bool
    reason: str
    steps: tuple[MotionPlan, ...]
    intermediate: NDArray[np.float64] | None
    seconds: float

    @property
    def placed_pose(self) -> NDArray[np.float64]:
        """Where the first step releases the object, ``4 x 4`` (NaN when none was planned)."""
        return self.steps[0].placed_pose if self.steps else np.full((4, 4), np.nan)


def intermediate_rotation(
    obj: SceneObject, target_rotation: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The object's orientation turned by the shortest rotation onto the target's up axis.

    The shortest rotation about a horizontal axis that brings the object-frame axis which is up
    at the target to the vertical: from this orientation the target differs by a turn about the
    vertical only.

    Args:
        obj: The object where it is now.
        target_rotation: Its orientation at the target, ``3 x 3``.

    Returns:
        A rotation ``3 x 3``.
    """
    v = obj.rotation @ np.asarray(target_rotation).T @ _UP
    return quat_to_matrix(quat_between(v, _UP)) @ obj.rotation


def _spots(
    scene: Scene,
    obj: SceneObject,
    rotation: NDArray[np.float64],
    target_pose: NDArray[np.float64],
    avoid: Sequence[tuple[NDArray[np.float64], NDArray[np.float64]]],
    cfg: RegraspConfig,
) -> list[NDArray[np.float64]]:
    """Free table spots for the intermediate placement, nearest each wanted point, in order."""
    probe = with_pose(obj, np.block([[rotation, obj.position[:, None]], [np.zeros((1, 3)), 1.0]]))
    wanted = [obj.position[:2], np.asarray(target_pose)[:2, 3], np.asarray(cfg.workspace_centre)]
    out: list[NDArray[np.float64]] = []
    for near in wanted:
        spot = nearest_free_spot(
            scene, probe, near, cfg.clearance, cfg.edge_margin, cfg.grid, list(avoid)
        )
        if spot is None:
            continue
        pose = pose_matrix(spot)
        if all(float(np.linalg.norm(pose[:2, 3] - p[:2, 3])) > 0.05 for p in out):
            out.append(pose)
        if len(out) == cfg.spots:
            break
    return out


def plan_regrasp(
    robot: Robot,
    scene: Scene,
    obj: str,
    target_pose: NDArray[np.float64],
    q_start: Tensor | None = None,
    config: PlannerConfig | None = None,
    *,
    regrasp: RegraspConfig | None = None,
    avoid: Sequence[tuple[NDArray[np.float64], NDArray[np.float64]]] = (),
) -> RegraspPlan:
    """Plan moving an object to a target pose, through an intermediate placement if needed.

    See the module docstring for the order of the alternatives.

    Args:
        robot: The robot.
        scene: The scene.
        obj: The object to move (not a tray).
        target_pose: Its world pose at the goal, ``4 x 4``.
        q_start: Start configuration, ``dof`` (default: the home configuration).
        config: Planner settings of every transfer.
        regrasp: Settings of the search (default :class:`RegraspConfig`).
        avoid: Footprints ``(lower, upper)`` (xy corners) an intermediate placement keeps clear
            of, e.g. the goals of other objects.

    Returns:
        The plan; ``success`` false with every alternative's reason when none validated.

    Raises:
        KeyError: Unknown object.
        ValueError: A tray as ``obj``, or a ``target_pose`` that is not ``4 x 4``.
    """
    cfg = regrasp or RegraspConfig()
    config = config or PlannerConfig()
    t0 = time.perf_counter()
    target_pose = np.asarray(target_pose, dtype=np.float64)
    if target_pose.shape != (4, 4):
        raise ValueError(f"plan_regrasp: target_pose must be 4 x 4, got {target_pose.shape}")
    current = scene[obj]
    turn = face_turn(current, target_pose[:3, :3])
    face_change = turn > cfg.face_change
    direct_cfg = (
        dataclasses.replace(config, grasp_attempts=cfg.direct_attempts) if face_change else config
    )
    reasons: list[str] = []
    failed: tuple[MotionPlan, ...] = ()
    if cfg.direct or not face_change:
        direct = plan_pick_place(robot, scene, obj, target_pose, q_start, direct_cfg)
        if direct.success or not face_change:
            return RegraspPlan(
                success=direct.success,
                reason=direct.reason,
                steps=(direct,),
                intermediate=None,
                seconds=time.perf_counter() - t0,
            )
        reasons.append(f"direct: {direct.reason}")
        failed = (direct,)
    rotation = intermediate_rotation(current, target_pose[:3, :3])
    spots = _spots(scene, current, rotation, target_pose, avoid, cfg)
    for k, spot in enumerate(spots):
        first = plan_pick_place(robot, scene, obj, spot, q_start, config)
        if not first.success:
            reasons.append(f"via spot {k} {np.round(spot[:2, 3], 3).tolist()}: {first.reason}")
            failed = (first,)
            continue
        if not cfg.plan_second:
            return RegraspPlan(
                success=True,
                reason="",
                steps=(first,),
                intermediate=spot,
                seconds=time.perf_counter() - t0,
            )
        there = scene.replace(
            objects=tuple(
                with_pose(o, first.placed_pose) if o.name == obj else o for o in scene.objects
            )
        )
        second = plan_pick_place(robot, there, obj, target_pose, first.place[-1], config)
        if second.success:
            logger.info(
                "regrasp of %s through %s in %.2f s",
                obj,
                np.round(spot[:3, 3], 3).tolist(),
                time.perf_counter() - t0,
            )
            return RegraspPlan(
                success=True,
                reason="",
                steps=(first, second),
                intermediate=spot,
                seconds=time.perf_counter() - t0,
            )
        reasons.append(f"from spot {k} to the goal: {second.reason}")
        failed = (first, second)
    if not spots:
        reasons.append("no free table spot for an intermediate placement")
    return RegraspPlan(
        success=False,
        reason="; ".join(reasons),
        steps=failed,
        intermediate=None,
        seconds=time.perf_counter() - t0,
    )
