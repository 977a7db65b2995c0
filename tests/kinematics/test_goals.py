"""Which goals the robot builds: refusals before any motion, and the reasons candidates leave."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kinematics.planning.goals import (
    FLIP_HEIGHT,
    REACH,
    UnreachableGoalError,
    check_goals,
    finger_room,
    goal_problem,
    goal_problems,
    grasp_widths,
)
from kinematics.robot import Robot
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Box, Cylinder
from scenegen.transforms import quat_from_axis_angle


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.default()


def _box(name: str, ext: tuple[float, float, float], xy: tuple[float, float]) -> SceneObject:
    return SceneObject(name, Box(ext), np.array([xy[0], xy[1], 0.5 * ext[2]]))


def test_a_goal_beyond_the_reach_is_refused_in_one_line(robot: Robot) -> None:
    a = _box("a", (0.05, 0.05, 0.05), (0.0, 0.0))
    far = a.moved(np.array([0.55, 0.38, 0.025]))  # 1.06 m from the base axis at (0, -0.55)
    with pytest.raises(UnreachableGoalError) as e:
        check_goals(robot, Scene((a,)), Scene((far,)))
    msg = str(e.value)
    assert "\n" not in msg and "reach" in msg
    assert msg.startswith("goal of a at [0.55, 0.38] is 1.08 m")
    assert f"{REACH[1]:.2f}" in msg


def test_a_goal_inside_another_object_is_refused(robot: Robot) -> None:
    a = _box("a", (0.05, 0.05, 0.05), (0.0, 0.0))
    b = _box("b", (0.05, 0.05, 0.05), (0.2, 0.0))
    inside = b.moved(np.array([0.02, 0.0, 0.025]))
    with pytest.raises(UnreachableGoalError, match=r"^goal of b is inside a \(overlap 30\.0 mm\)$"):
        check_goals(robot, Scene((a, b)), Scene((a, inside)))
    assert goal_problems(robot, Scene((a, b)), Scene((a, inside))) == {
        "b": "goal of b is inside a (overlap 30.0 mm)"
    }


def test_an_object_left_where_it_is_is_not_judged(robot: Robot) -> None:
    far = _box("far", (0.05, 0.05, 0.05), (0.55, 0.38))
    b = _box("b", (0.05, 0.05, 0.05), (0.0, 0.0))
    target = Scene((far, b.moved(np.array([0.1, 0.1, 0.025]))))
    check_goals(robot, Scene((far, b)), target)  # no error: only b moves
    assert goal_problems(robot, Scene((far, b)), target) == {}


def test_wide_and_leaning_goals_are_named(robot: Robot) -> None:
    wide = _box("w", (0.14, 0.12, 0.05), (0.0, 0.0))
    assert grasp_widths(wide) == pytest.approx([0.14, 0.12])
    reason = goal_problem(robot, wide, wide.moved(np.array([0.1, 0.0, 0.025])))
    assert reason == "w: 12.0 cm across now, wider than the hand's 9.5 cm"
    slim = _box("s", (0.03, 0.03, 0.15), (0.0, 0.0))
    lean = slim.moved(quaternion=quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.radians(12)))
    assert goal_problem(robot, slim, lean).startswith("s: leans 12 deg off its faces")
    lying = SceneObject(
        "c",
        Cylinder(0.03, 0.1),
        np.array([0.0, 0.0, 0.03]),
        quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.pi / 2),
    )
    assert goal_problem(robot, lying, lying.moved(np.array([0.1, 0.1, 0.03]))) == ""


def test_the_fingers_need_room_beside_a_goal(robot: Robot) -> None:
    a = _box("a", (0.05, 0.05, 0.05), (0.0, 0.0))
    b = _box("b", (0.05, 0.05, 0.05), (0.2, 0.0))
    # 5 mm apart: the fingertips do not fit in the gap, and closing the other way the two
    # fingers that oppose the thumb (9.4 cm across) reach past b into a
    snug = Scene((a, b.moved(np.array([0.055, 0.0, 0.025]))))
    reason = finger_room(snug["b"], [snug["a"]], 0.095)
    assert reason == "b: no room for the fingers beside it (next to a)"
    # 8 cm apart, the fingers fit (closing along x)
    apart = b.moved(np.array([0.13, 0.0, 0.025]))
    assert finger_room(apart, [a], 0.095) == ""


def test_goal_problems_names_an_unsteady_target_and_a_low_face_change(robot: Robot) -> None:
    a = _box("a", (0.05, 0.05, 0.05), (0.0, 0.0))
    floating = a.moved(np.array([0.1, 0.1, 0.2]))
    problems = goal_problems(robot, Scene((a,)), Scene((floating,)))
    assert problems["a"].startswith("a: the arrangement is not steady (")
    low = _box("f", (0.06, 0.07, 0.03), (0.0, 0.0))  # 3 cm high now
    turned = SceneObject(
        "f", low.shape, np.array([0.15, 0.1, 0.035]),
        quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.pi / 2),
    )  # fmt: skip
    reason = goal_problem(robot, low, turned)
    need = f"(the hand needs {100 * FLIP_HEIGHT:.0f} cm)"
    assert reason == f"f: turning it onto another face with it 3.0 cm high {need}"
