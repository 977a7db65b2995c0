import numpy as np
import pytest
import torch
from matplotlib.image import imread

from kinematics.ik import home_configuration
from kinematics.render import render_robot, robot_meshes
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball


def _scene() -> Scene:
    return Scene((SceneObject("s1", Ball(0.03), np.array([0.1, 0.0, 0.03])),))


def test_robot_meshes_sit_at_the_link_poses(robot):
    q = home_configuration(robot)
    meshes = robot_meshes(robot, q)
    n = sum(len(p) for p in robot.collision_geometry().values())
    assert len(meshes) == n and any(h for _, h in meshes) and not all(h for _, h in meshes)
    # the palm's primitives surround the palm position given by forward kinematics
    palm = robot.palm_pose(q)[:3, 3].numpy()
    hand_pts = np.concatenate([m.vertices for m, h in meshes if h])
    assert np.linalg.norm(hand_pts - palm, axis=1).min() < 0.05


def test_render_robot_writes_a_png_with_the_robot_drawn(robot, tmp_path):
    q = home_configuration(robot)
    traj = torch.stack([q, q + 0.05])
    render_robot(robot, _scene(), q, tmp_path / "r.png", trajectory=traj, size=(4, 3), dpi=50)
    img = imread(tmp_path / "r.png")
    assert img.shape[:2] == (150, 200)
    # the arm's grey fills a good part of the picture
    grey = np.all(np.abs(img[..., :3] - np.array([0.55, 0.58, 0.65])) < 0.25, axis=-1)
    assert grey.mean() > 0.01


def test_render_robot_bad_shapes(robot):
    with pytest.raises(ValueError, match="q: expected one configuration"):
        render_robot(robot, _scene(), torch.zeros(3))
    with pytest.raises(ValueError, match="trajectory: expected T x"):
        render_robot(robot, _scene(), home_configuration(robot), trajectory=torch.zeros(4, 3))
