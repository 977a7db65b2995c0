"""Which goals the robot can build: its workspace, the hand's span, poses it can place.

Two uses. :func:`check_goals` refuses, before any motion, a target arrangement that no robot
could build (a goal outside the workspace, or inside another object); :func:`kinematics.build.
build` calls it first. :func:`goal_problems` also names the goals this robot's planner does
not build (an object wider than the hand spans, a leaning pose, which needs a support to lean
on), so that a candidate source can leave such situations out and say why (torchsym's
``RobotSource``).

Shapes: poses ``4 x 4`` local-to-world, metres, radians.
"""

from __future__ import annotations

import math

import numpy as np

from kinematics.errors import PlanningError
from kinematics.planning.config import PlannerConfig
from kinematics.robot import Robot
from scenegen.collision import penetrations
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball, Box, Cylinder, Tray

__all__ = [
    "FINGER_FACE",
    "FLAT_TOLERANCE",
    "REACH",
    "UnreachableGoalError",
    "check_goals",
    "goal_problem",
    "goal_problems",
    "grasp_widths",
    "graspable",
    "keep_ungraspable",
]

REACH = (0.25, 0.92)
"""The horizontal distance (m) of a goal from the robot's base axis that the arm reaches with
the hand at most 40 degrees from the vertical (the planner's tilt): nearer, the wrist folds
into the shoulder; farther, a finger meets the table first."""

FLAT_TOLERANCE = math.radians(5.0)
"""A goal rests flat on a face when that face's normal is within this of the vertical."""

_CONTACT = 1e-3  # overlap (m) that still counts as touching at a goal


class UnreachableGoalError(PlanningError, ValueError):
    """A target arrangement that cannot be built: a goal out of reach or inside an object."""


def _moving(scene: Scene, target: Scene) -> list[str]:
    return [
        o.name
        for o in scene.objects
        if not np.allclose(o.position, target[o.name].position, atol=1e-9)
        or not np.allclose(o.rotation, target[o.name].rotation, atol=1e-9)
    ]


def _distance(robot: Robot, obj: SceneObject) -> float | None:
    """Horizontal distance from the base axis; ``None`` for a stand-in that is not a Robot."""
    if not isinstance(robot, Robot):
        return None
    base = robot.base_pose[:2, 3].double().cpu().numpy()
    return float(np.linalg.norm(np.asarray(obj.position[:2]) - base))


def _refusal(
    robot: Robot, scene: Scene, target: Scene, overlap: float = _CONTACT
) -> tuple[str, str] | None:
    """The first moving object whose goal no pick-and-place reaches, and why."""
    lo, hi = REACH
    half = 0.5 * np.asarray(target.table.extents, dtype=np.float64)
    moving = set(_moving(scene, target))
    for name in sorted(moving):
        goal = target[name]
        d = _distance(robot, goal)
        xy = np.round(goal.position[:2], 3).tolist()
        if np.any(np.abs(goal.position[:2]) > half):
            return name, f"goal of {name} at {xy} is off the table (half extents {half.tolist()} m)"
        if d is not None and not lo <= d <= hi:
            return name, (
                f"goal of {name} at {xy} is {d:.2f} m from the robot's base axis, outside its "
                f"reach of {lo:.2f}-{hi:.2f} m"
            )
    for p in penetrations(target, threshold=overlap):
        if moving & {p.a, p.b}:
            inside = p.a if p.a in moving else p.b
            other = p.b if inside == p.a else p.a
            return inside, f"goal of {inside} is inside {other} (overlap {1000 * p.depth:.1f} mm)"
    return None


def check_goals(robot: Robot, scene: Scene, target: Scene, overlap: float = _CONTACT) -> None:
    """Refuse a target arrangement no pick-and-place can build, before any motion.

    Only the objects that move are judged (an object left where it is may stand anywhere).

    Args:
        robot: The robot (its base position sets the workspace, :data:`REACH`; the reach of a
            stand-in that is not a :class:`~kinematics.robot.Robot`, as in tests with a fake
            planner, is not judged).
        scene: The objects on the table now.
        target: The arrangement to build (the same objects).
        overlap: Deepest overlap (m) of two goals that is not refused (:func:`kinematics.build.
            build` nudges goals apart by up to ``BuildConfig.nudge``).

    Raises:
        UnreachableGoalError: For the first goal out of reach or off the table, or the
            first pair of goals that overlap (one inside the other), with a one-line reason.
    """
    refusal = _refusal(robot, scene, target, overlap)
    if refusal is not None:
        raise UnreachableGoalError(refusal[1])


FINGER_FACE = 0.038
"""Smallest extent (m) of a box face along the line of the two fingers that oppose the thumb:
their tips are 6.6 cm apart on the shipped hand, and each 1.4 cm ball must land on the face."""


def grasp_widths(obj: SceneObject) -> list[float]:
    """Widths (m) across the horizontal axes the hand may close along, at the object's pose.

    A ball: its diameter; a standing or lying cylinder: its diameter; a box: its extents
    along its two local axes that are (nearly) horizontal, each only where the other
    horizontal extent holds both fingers (:data:`FINGER_FACE`); a tray: none (it is not
    grasped).
    """
    s = obj.shape
    if isinstance(s, Ball | Cylinder):
        return [2.0 * s.radius]
    if not isinstance(s, Box):
        return []
    ext = np.asarray(s.extents, dtype=np.float64)
    up = int(np.argmax(np.abs(obj.rotation[2])))
    i, j = (k for k in range(3) if k != up)
    return [float(ext[m]) for m, n in ((i, j), (j, i)) if ext[n] >= FINGER_FACE]


def graspable(obj: SceneObject, config: PlannerConfig | None = None) -> bool:
    """Whether the planner grasps the object where it is.

    It must rest flat (a leaning object is left where it leans) and the hand must span it
    across some horizontal axis (:func:`grasp_widths`, at most ``max_grasp_width``); trays
    are never grasped.

    Args:
        obj: The object.
        config: Planner settings (its ``max_grasp_width``).
    """
    widths = grasp_widths(obj)
    span = (config or PlannerConfig()).max_grasp_width
    return _tilt(obj) <= FLAT_TOLERANCE and bool(widths) and min(widths) <= span


def keep_ungraspable(table: Scene, target: Scene, config: PlannerConfig | None = None) -> Scene:
    """``target`` with every object the planner does not grasp where it is now left there.

    Args:
        table: The objects on the table now.
        target: A re-arrangement of the same objects.
        config: Planner settings (see :func:`graspable`).

    Returns:
        ``target``, the objects of ``table`` that are not :func:`graspable` at their pose now.
    """
    fixed = {o.name: o for o in table.objects if not graspable(o, config)}
    if not fixed:
        return target
    return target.replace(objects=tuple(fixed.get(o.name, o) for o in target.objects))


def _tilt(obj: SceneObject) -> float:
    """Angle (radians) between the vertical and the nearest face normal (0 for a ball)."""
    s = obj.shape
    if isinstance(s, Ball):
        return 0.0
    r = obj.rotation
    if isinstance(s, Cylinder):
        c = abs(float(r[2, 2]))
        return min(math.acos(min(1.0, c)), math.asin(min(1.0, c)))
    return math.acos(min(1.0, float(np.abs(r[2]).max())))


def goal_problem(
    robot: Robot, now: SceneObject, goal: SceneObject, config: PlannerConfig | None = None
) -> str:
    """Why the planner does not build one object's goal, or ``""``.

    Args:
        robot: The robot.
        now: The object where it is now.
        goal: The same object at its goal.
        config: Planner settings (its ``max_grasp_width``).

    Returns:
        A one-line reason, empty when the goal is one the planner builds.
    """
    config = config or PlannerConfig()
    tilt = _tilt(goal)
    if tilt > FLAT_TOLERANCE:
        return (
            f"{goal.name}: leans {math.degrees(tilt):.0f} deg off its faces at the goal "
            "(needs a support to lean on)"
        )
    span = config.max_grasp_width
    for where, o in (("now", now), ("at the goal", goal)):
        if isinstance(o.shape, Tray):
            return f"{goal.name}: a tray, which the hand does not grasp"
        widths = grasp_widths(o)
        if not widths:
            return f"{goal.name}: no face {where} holds both fingers ({100 * FINGER_FACE:.1f} cm)"
        if min(widths) > span:
            return (
                f"{goal.name}: {100 * min(widths):.1f} cm across {where}, wider than the "
                f"hand's {100 * span:.1f} cm"
            )
    return ""


def goal_problems(
    robot: Robot, scene: Scene, target: Scene, config: PlannerConfig | None = None
) -> dict[str, str]:
    """The moving objects of a target arrangement whose goals the planner does not build.

    Args:
        robot: The robot.
        scene: The objects on the table now.
        target: The arrangement (the same objects).
        config: Planner settings.

    Returns:
        ``{name: reason}`` (empty when every goal is one the planner builds); a target that
        :func:`check_goals` refuses maps its object to that reason.
    """
    refusal = _refusal(robot, scene, target)
    if refusal is not None:
        return {refusal[0]: refusal[1]}
    out = {}
    for name in _moving(scene, target):
        reason = goal_problem(robot, scene[name], target[name], config)
        if reason:
            out[name] = reason
    return out
