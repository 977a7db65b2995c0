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
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from kinematics.errors import PlanningError
from kinematics.planning.config import PlannerConfig
from kinematics.planning.hint import face_turn
from kinematics.planning.regrasp import FACE_CHANGE
from kinematics.robot import Robot
from scenegen.collision import penetrates, penetrations
from scenegen.poses import equivalent_rotation
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.stability import check_steady
from scenegen.transforms import quat_from_axis_angle

__all__ = [
    "FINGER_FACE",
    "FINGER_ROOM",
    "FINGER_SPAN",
    "FLAT_TOLERANCE",
    "FLIP_HEIGHT",
    "REACH",
    "UnreachableGoalError",
    "check_goals",
    "finger_room",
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
    return list(dict.fromkeys(w for _, w, _ in _closing_axes(obj, math.inf)))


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


FINGER_ROOM = 0.03
"""Free space (m) the fingers need beside an object, at its grasp height, along the closing
axis: a fingertip ball is 2.8 cm across."""

FINGER_SPAN = 0.094
"""Extent (m) of the hand across the closing axis at the fingertips: the two fingers that
oppose the thumb, 6.6 cm apart, and their 1.4 cm balls."""


def _closing_axes(obj: SceneObject, span: float) -> list[tuple[NDArray[np.float64], float, float]]:
    """Horizontal closing axes the hand may use at the object's pose: ``(axis, width, across)``.

    ``across`` is the object's extent across the axis (horizontal). Balls and standing
    cylinders may be closed along any horizontal axis (four are tried).
    """
    s = obj.shape
    if isinstance(s, Ball) or (isinstance(s, Cylinder) and abs(obj.rotation[2, 2]) > 0.7):
        d = 2.0 * s.radius
        return [
            (np.array([math.cos(a), math.sin(a), 0.0]), d, d)
            for a in np.linspace(0.0, math.pi, 4, endpoint=False)
        ]
    if isinstance(s, Cylinder):  # lying: across the axis, the fingers along it
        u = obj.rotation[:, 2]
        k = np.cross(u, [0.0, 0.0, 1.0])
        return [(k / np.linalg.norm(k), 2.0 * s.radius, float(s.height))]
    if not isinstance(s, Box):
        return []
    ext = np.asarray(s.extents, dtype=np.float64)
    up = int(np.argmax(np.abs(obj.rotation[2])))
    out = []
    for m in (k for k in range(3) if k != up):
        n = 3 - up - m
        if ext[m] <= span and ext[n] >= FINGER_FACE:
            a = obj.rotation[:, m].copy()
            a[2] = 0.0
            out.append((a / np.linalg.norm(a), float(ext[m]), float(ext[n])))
    return out


def finger_room(obj: SceneObject, others: Sequence[SceneObject], span: float) -> str:
    """Whether the fingers fit beside an object at its pose among other objects, or why not.

    For each closing axis (:func:`_closing_axes`) the hand's room is a box centred on the
    object: along the axis its width plus :data:`FINGER_ROOM` each side, across it at least
    :data:`FINGER_SPAN`, from 1 cm above the object's bottom up to its top. The fingers fit
    when one such box is clear of every other object.

    Args:
        obj: The object where the hand closes on it.
        others: The objects around it (not those it rests on or that rest on it).
        span: The hand's widest grasp (m).

    Returns:
        ``""`` when the fingers fit, else a one-line reason naming the nearest object in the way.
    """
    axes = _closing_axes(obj, span)
    if not axes:
        return ""  # judged by goal_problem's width tests
    bottom, top = obj.bottom_z(), obj.top_z()
    h = max(top - bottom - 0.01, 0.005)
    blocked = []
    for a, width, across in axes:
        yaw = math.atan2(a[1], a[0])
        room = SceneObject(
            "hand room",
            Box((width + 2 * FINGER_ROOM, max(across, FINGER_SPAN), h)),
            np.array([obj.position[0], obj.position[1], bottom + 0.01 + 0.5 * h]),
            quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw),
        )
        clash = [o.name for o in others if penetrates(room, o, threshold=0.0)]
        if not clash:
            return ""
        blocked.extend(clash)
    return f"{obj.name}: no room for the fingers beside it (next to {sorted(set(blocked))[0]})"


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


FLIP_HEIGHT = 0.05
"""Lowest height (m) of an object, before and after, that the hand turns onto another face:
the two fingers opposing the thumb are 6.6 cm apart, and a tilted hand lowers one of them by
part of that. Measured on single moves (docs/kinematics.md): laying objects down onto a face
lower than about 5 cm mostly failed, a finger meeting the table."""


def _height(obj: SceneObject) -> float:
    return float(obj.top_z() - obj.bottom_z())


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
    turn = face_turn(now, equivalent_rotation(now.shape, goal.rotation, now.rotation))
    low = min(_height(now), _height(goal))
    if turn > FACE_CHANGE and low < FLIP_HEIGHT:
        return (
            f"{goal.name}: turning it onto another face with it {100 * low:.1f} cm high "
            f"(the hand needs {100 * FLIP_HEIGHT:.0f} cm)"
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
        :func:`check_goals` refuses maps its object to that reason, and so does a target that
        is not steady (:func:`scenegen.stability.check_steady`; e.g. an object left resting on
        the place where :func:`keep_ungraspable` no longer has its support).
    """
    refusal = _refusal(robot, scene, target)
    if refusal is not None:
        return {refusal[0]: refusal[1]}
    moving = set(_moving(scene, target))
    report = check_steady(target)
    for issue in report.issues:  # e.g. resting on an object kept in place
        if issue.object in moving:
            return {issue.object: f"{issue.object}: the arrangement is not steady ({issue})"}
    span = (config or PlannerConfig()).max_grasp_width
    stacked = {(n, s) for n, sup in report.supports.items() for s in sup}
    out = {}
    for name in _moving(scene, target):
        others = [
            o
            for o in target.objects
            if o.name != name and (name, o.name) not in stacked and (o.name, name) not in stacked
        ]
        reason = goal_problem(robot, scene[name], target[name], config) or finger_room(
            target[name], others, span
        )
        if reason:
            out[name] = reason
    return out
