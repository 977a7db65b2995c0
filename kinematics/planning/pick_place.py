"""Pick-and-place planning: a validated grasp and a placement that suits it.

:func:`plan_pick_place` ranks the grasp seeds (:mod:`kinematics.planning.grasp`) by their cost
plus how far their approach, carried to the target, is from a comfortable one there, plans the
placement (:mod:`kinematics.planning.place`) for each validated grasp in that order and returns
the first pair that validates.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from kinematics.errors import PlanningError
from kinematics.optim import limited_threads
from kinematics.planning.config import PlannerConfig
from kinematics.planning.costs import _placement_turns
from kinematics.planning.grasp import _grasp_candidates
from kinematics.planning.hint import PlaceHint, horizontal
from kinematics.planning.place import _plan_place, _target_clash, _target_rotations
from kinematics.planning.problem import _robot_as
from kinematics.planning.records import GraspResult, MotionPlan, PlaceResult
from kinematics.robot import Robot
from scenegen.scene import Scene

__all__ = ["plan_pick_place"]

logger = logging.getLogger(__name__)


def _good_approach(
    xy: NDArray[np.float64], base_xy: NDArray[np.float64], tilt: float
) -> NDArray[np.float64]:
    """An approach direction that the arm reaches comfortably at a point of the table.

    Straight down in the middle of the workspace, tilted by ``tilt`` away from the robot far
    from it and towards it close to it (where a vertical wrist is beyond or inside the reach).
    """
    out = horizontal(np.append(np.asarray(xy[:2]) - base_xy, 0.0))
    dist = float(np.linalg.norm(np.asarray(xy[:2]) - base_xy))
    t = tilt if dist > 0.72 else (-tilt if dist < 0.4 else 0.0)
    if out is None:
        out, t = np.array([0.0, 1.0, 0.0]), 0.0
    return np.array([0.0, 0.0, -math.cos(t)]) + out * math.sin(t)


def plan_pick_place(
    robot: Robot,
    scene: Scene,
    obj: str,
    target_pose: NDArray[np.float64],
    q_start: Tensor | None = None,
    config: PlannerConfig | None = None,
) -> MotionPlan:
    """Plan picking an object and placing it at a target pose.

    The grasp seeds are validated best first; for each validated grasp (at most
    ``config.grasp_attempts``) the placement is planned, and the first pair that validates is
    returned. Nothing that failed validation is returned as a success. The whole is tried with
    each fraction of the optimisation budget of ``config.budgets`` in turn (by default half
    of it, then all of it) until a plan validates; ``seconds`` counts every attempt.

    Args:
        robot: The robot.
        scene: The scene.
        obj: Name of the object to move (not a tray).
        target_pose: World pose of the object's frame after placing, ``4 x 4``.
        q_start: Start configuration, ``dof`` (default :func:`home_configuration`).
        config: Planner settings.

    Returns:
        The plan; ``success`` false with a ``reason`` if no validated plan was found.

    Raises:
        KeyError: Unknown object.
        ValueError: A tray as ``obj``, or arguments of the wrong shape.
    """
    config = config or PlannerConfig()
    t0 = time.perf_counter()
    target_pose = np.asarray(target_pose, dtype=np.float64)
    if target_pose.shape != (4, 4):
        raise ValueError(f"plan_pick_place: target_pose must be 4 x 4, got {target_pose.shape}")
    clash = _target_clash(scene, obj, target_pose)
    if clash:  # fail before planning the grasp
        empty = torch.empty(0, robot.dof, dtype=robot.dtype, device=robot.device)
        nan = np.full((4, 4), np.nan)
        logger.info("pick-place of %s: %s", obj, clash)
        return MotionPlan(
            success=False,
            reason=clash,
            reach=empty,
            grasp_q=torch.full((robot.dof,), math.nan, dtype=robot.dtype, device=robot.device),
            place=empty,
            palm_T_object=nan,
            placed_pose=nan,
            placement_error=math.inf,
            rotation_error=math.inf,
            costs={},
            seconds=time.perf_counter() - t0,
            validation={},
        )
    plan = None
    for fraction in config.budgets:  # a cheap attempt first; the whole budget if it fails
        plan = _plan(robot, scene, obj, target_pose, q_start, config.scaled(fraction), t0)
        if plan.success:
            break
        logger.debug("pick-place of %s at %.0f%% of the budget failed", obj, 100 * fraction)
    if plan is None:  # budgets is never empty (PlannerConfig checks it)
        raise PlanningError("plan_pick_place: no planning budget")
    return plan


def _plan(
    robot: Robot,
    scene: Scene,
    obj: str,
    target_pose: NDArray[np.float64],
    q_start: Tensor | None,
    config: PlannerConfig,
    t0: float,
) -> MotionPlan:
    """One attempt of :func:`plan_pick_place` with the budget of ``config``."""
    with limited_threads(config.threads):
        grasp: GraspResult | None = None
        place: PlaceResult | None = None
        tried = 0
        base = _robot_as(robot, torch.float64).base_pose[:2, 3].numpy()
        mode, _ = _placement_turns(scene[obj])
        hint = PlaceHint(
            np.stack(_target_rotations(scene[obj], target_pose)),
            _good_approach(target_pose[:2, 3], base, config.tilt),
            mode == "free",
        )
        for g in _grasp_candidates(robot, scene, obj, q_start, config, hint):
            if grasp is None or (g.ok and not grasp.ok):
                grasp = g
            if not g.ok:
                continue
            grasp = g
            tried += 1
            p = _plan_place(robot, scene, obj, g.grasp_q, g.palm_T_object, target_pose, config)
            if place is None or p.ok or p.placement_error < place.placement_error:
                place = p
            if p.ok or tried >= config.grasp_attempts:
                break
    if grasp is None:
        raise PlanningError(f"plan_pick_place: no grasp candidate was produced for {obj!r}")
    seconds = time.perf_counter() - t0
    costs = {f"grasp/{k}": v for k, v in grasp.costs.items()}
    validation = {"reach": grasp.validation} if grasp.validation is not None else {}
    if place is None:
        logger.info("pick-place of %s failed: %s (%.2f s)", obj, grasp.reason, seconds)
        empty = torch.empty(0, robot.dof, dtype=robot.dtype, device=robot.device)
        return MotionPlan(
            success=False,
            reason=grasp.reason,
            reach=grasp.trajectory,
            grasp_q=grasp.grasp_q,
            place=empty,
            palm_T_object=grasp.palm_T_object,
            placed_pose=np.full((4, 4), np.nan),
            placement_error=math.inf,
            rotation_error=math.inf,
            costs=costs,
            seconds=seconds,
            validation=validation,
        )
    costs.update({f"place/{k}": v for k, v in place.costs.items()})
    if place.validation is not None:
        validation["place"] = place.validation
    reason = "" if place.ok else place.reason
    logger.info(
        "pick-place of %s: %s in %.2f s (placement error %.2f mm)",
        obj,
        "ok" if place.ok else f"failed ({reason})",
        seconds,
        1000 * place.placement_error,
    )
    return MotionPlan(
        success=place.ok and grasp.ok,
        reason=reason,
        reach=grasp.trajectory,
        grasp_q=grasp.grasp_q,
        place=place.trajectory,
        palm_T_object=grasp.palm_T_object,
        placed_pose=place.placed_pose,
        placement_error=place.placement_error,
        rotation_error=place.rotation_error,
        costs=costs,
        seconds=seconds,
        validation=validation,
    )
