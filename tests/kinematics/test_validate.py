"""Tests of kinematics.validate: interpolation, collisions on exact geometry, allowed contacts,
held objects and joint limits."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from kinematics.planning import home_configuration
from kinematics.robot import Robot
from kinematics.validate import TrajectoryValidator, interpolate
from scenegen.poses import pose_matrix
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball, Box

F64 = torch.float64


@pytest.fixture(scope="module")
def home(robot: Robot) -> torch.Tensor:
    return home_configuration(robot)


def leaned(home: torch.Tensor, pitch: float) -> torch.Tensor:
    """Home with the shoulder pitched forward: 0.6 puts the palm at z = 0.26, 1.2 below z = 0."""
    q = home.clone()
    q[1] = pitch
    return q


def box(name: str, extents: tuple[float, float, float], position: list[float]) -> SceneObject:
    return SceneObject(name, Box(extents), np.array(position))


# ------------------------------------------------------------------------- interpolation
def test_interpolate_shapes_and_values() -> None:
    traj = torch.arange(5 * 3, dtype=F64).reshape(5, 3)
    out = interpolate(traj, 4)
    assert out.shape == (17, 3)
    assert torch.equal(out[::4], traj)  # the waypoints are kept
    assert torch.allclose(out[1], traj[0] + 0.25 * (traj[1] - traj[0]))
    assert torch.equal(interpolate(traj, 1), traj)
    assert interpolate(traj[:1], 4).shape == (1, 3)


def test_interpolate_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="substeps must be >= 1"):
        interpolate(torch.zeros(3, 2), 0)
    with pytest.raises(ValueError, match="T x dof"):
        interpolate(torch.zeros(3), 2)


# ---------------------------------------------------------------------------- collisions
def test_free_motion_validates(robot: Robot, home: torch.Tensor) -> None:
    v = TrajectoryValidator(robot, Scene(()))
    res = v.validate(torch.stack([home, leaned(home, 0.4)]), substeps=4)
    assert res.ok and res.reason == ""
    assert res.steps == 5 and res.collisions == () and res.limit_violations == 0


def test_driving_through_the_table_is_caught(robot: Robot, home: torch.Tensor) -> None:
    v = TrajectoryValidator(robot, Scene(()))
    res = v.validate(torch.stack([home, leaned(home, 1.2)]), substeps=8)
    assert not res.ok
    assert {c.other for c in res.collisions} == {"table"}
    assert all(c.step > 0 for c in res.collisions)  # the start is free
    assert "with table" in res.reason


def test_driving_through_an_object_is_caught(robot: Robot, home: torch.Tensor) -> None:
    q = leaned(home, 0.6)  # fingertips about 0.1 m above the table, under the palm
    palm = robot.palm_pose(q)[:3, 3].tolist()
    tall = box("b1", (0.05, 0.05, 0.15), [palm[0], palm[1], 0.075])
    v = TrajectoryValidator(robot, Scene((tall,)))
    res = v.validate(torch.stack([home, q]))
    assert not res.ok
    hit = {(c.part, c.other) for c in res.collisions}
    assert all(other == "b1" for _, other in hit)
    assert any(part.startswith("finger") for part, _ in hit)


def test_hand_may_touch_the_grasped_object_but_not_others(robot: Robot, home: torch.Tensor) -> None:
    q = leaned(home, 0.6)
    palm = robot.palm_pose(q)[:3, 3].tolist()
    tall = box("b1", (0.05, 0.05, 0.15), [palm[0], palm[1], 0.075])
    other = box("b2", (0.05, 0.05, 0.05), [0.3, 0.2, 0.025])
    v = TrajectoryValidator(robot, Scene((tall, other)))
    assert v.validate(q[None], grasped="b1").ok
    assert not v.validate(q[None], grasped="b2").ok


def test_arm_may_not_touch_the_grasped_object(robot: Robot, home: torch.Tensor) -> None:
    elbow = robot.link_pose(home, "arm_link4")[:3, 3].tolist()  # the elbow of the home pose
    block = box("b1", (0.06, 0.06, 0.06), elbow)
    v = TrajectoryValidator(robot, Scene((block,)))
    res = v.validate(home[None], grasped="b1")
    assert not res.ok
    assert all(not c.part.startswith(("palm", "finger")) for c in res.collisions)


def test_joint_limit_violations_are_counted(robot: Robot, home: torch.Tensor) -> None:
    v = TrajectoryValidator(robot, Scene(()))
    q = home.clone()
    q[0] = 4.0  # upper limit 2.96: the swept values are 0, 1, 2, 3, 4
    res = v.validate(torch.stack([home, q]), substeps=4)
    assert res.limit_violations == 2
    assert not res.ok and "beyond the joint limits" in res.reason
    q[0] = float(robot.upper[0])  # exactly at the limit is allowed
    assert v.validate(torch.stack([home, q]), substeps=4).limit_violations == 0


def test_float32_trajectories_are_checked_in_the_robot_dtype(
    robot: Robot, home: torch.Tensor
) -> None:
    v = TrajectoryValidator(robot, Scene(()))
    traj = torch.stack([home, leaned(home, 1.2)])
    a = v.validate(traj)
    b = v.validate(traj.float())
    assert not b.ok and {c.part for c in a.collisions} == {c.part for c in b.collisions}


# ---------------------------------------------------------------------------- held object
def held_at(robot: Robot, q: torch.Tensor, obj: SceneObject, position: list[float]) -> np.ndarray:
    """``palm_T_object`` that puts ``obj`` (unrotated) at ``position`` for configuration q."""
    palm = robot.palm_pose(q).numpy()
    target = pose_matrix(obj.moved(np.array(position)))
    return np.linalg.solve(palm, target)


def test_held_object_resting_on_the_table_is_allowed(robot: Robot, home: torch.Tensor) -> None:
    b = box("b1", (0.05, 0.05, 0.05), [0.3, 0.2, 0.025])
    v = TrajectoryValidator(robot, Scene((b,)))
    resting = held_at(robot, home, b, [0.0, 0.1, 0.025])
    assert v.validate(home[None], held=("b1", resting)).ok
    sunk = held_at(robot, home, b, [0.0, 0.1, 0.022])  # 3 mm into the table
    res = v.validate(home[None], held=("b1", sunk))
    assert not res.ok
    (c,) = res.collisions
    assert (c.part, c.other) == ("held:b1", "table")
    assert c.depth == pytest.approx(0.003, abs=5e-4)


def test_held_object_collides_with_other_objects_not_its_old_place(
    robot: Robot, home: torch.Tensor
) -> None:
    b = box("b1", (0.05, 0.05, 0.05), [0.0, 0.1, 0.1])
    c = box("b2", (0.05, 0.05, 0.05), [0.2, 0.1, 0.025])
    v = TrajectoryValidator(robot, Scene((b, c)))
    # carried where it stood before: its old copy is not an obstacle
    assert v.validate(home[None], held=("b1", held_at(robot, home, b, [0.0, 0.1, 0.1]))).ok
    res = v.validate(home[None], held=("b1", held_at(robot, home, b, [0.19, 0.1, 0.03])))
    assert [(x.part, x.other) for x in res.collisions] == [("held:b1", "b2")]


def test_arm_may_not_touch_the_held_object(robot: Robot, home: torch.Tensor) -> None:
    b = box("b1", (0.06, 0.06, 0.06), [0.3, 0.2, 0.03])
    v = TrajectoryValidator(robot, Scene((b,)))
    elbow = robot.link_pose(home, "arm_link4")[:3, 3].tolist()
    res = v.validate(home[None], held=("b1", held_at(robot, home, b, elbow)))
    assert not res.ok
    assert all(x.other == "held:b1" for x in res.collisions)


# ------------------------------------------------------------------------- self-collision
def test_a_trajectory_into_a_self_collision_is_rejected(robot: Robot, home: torch.Tensor) -> None:
    folded = home.clone()
    folded[5] = 2.0  # the wrist pitched past pi / 2: arm_link7 sinks into the forearm
    v = TrajectoryValidator(robot, Scene(()))
    res = v.validate(torch.stack([home, folded]), substeps=8)
    assert not res.ok and res.collisions == () and res.limit_violations == 0
    (s,) = res.self_collisions
    assert (s.first, s.second) == ("arm_link5", "arm_link7")
    # q[5] = 1.3 + 0.7 k / 8 passes pi / 2 between steps 3 and 4; steps 0-3 are free
    assert s.step == 4 and s.depth >= 0.0
    assert "1 self-collisions, first arm_link5 with arm_link7 at step 4" in res.reason
    assert v.validate(torch.stack([home, folded])[:1], substeps=8).ok  # home alone is free


def test_self_collisions_are_reported_once_per_pair_in_step_order(
    robot: Robot, home: torch.Tensor
) -> None:
    folded = home.clone()
    folded[5] = 2.0
    closed = folded.clone()
    closed[robot.arm_dof + 1 :] = robot.upper[robot.arm_dof + 1 :]  # then close the fingers
    res = TrajectoryValidator(robot, Scene(())).validate(
        torch.stack([home, folded, closed]), substeps=4
    )
    pairs = [(s.first, s.second) for s in res.self_collisions]
    assert len(pairs) == len(set(pairs)) > 1
    assert [s.step for s in res.self_collisions] == sorted(s.step for s in res.self_collisions)
    assert res.self_collisions[0].first == "arm_link5"
    assert any(
        s.first.startswith("finger") or s.second.startswith("finger") for s in res.self_collisions
    )


def test_broad_phase_is_the_per_primitive_test(robot: Robot) -> None:
    scene = Scene(
        (
            SceneObject("b1", Box((0.05, 0.04, 0.06)), np.array([0.15, 0.0, 0.03])),
            SceneObject("s1", Ball(0.03), np.array([-0.25, 0.2, 0.03])),
        )
    )
    validator = TrajectoryValidator(robot, scene)
    g = np.random.default_rng(0)
    centres = g.uniform([-0.4, -0.4, -0.05], [0.4, 0.4, 0.3], size=(5, len(validator._prims), 3))
    near = validator._near_all(centres)
    names = list(validator._obstacles)
    want = np.array(
        [
            [
                [validator._near(centres[s, k], p[5], n) for n in names]
                for k, p in enumerate(validator._prims)
            ]
            for s in range(5)
        ]
    )
    assert near.shape == want.shape and near.any() and not near.all()
    np.testing.assert_array_equal(near, want)
