"""Tests of kinematics.robot: FK, Jacobians, sphere proxies, reach and errors."""

from __future__ import annotations

import itertools
import logging
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import pytorch_kinematics as pk
import torch
from torch.testing import assert_close

from kinematics.errors import RobotDescriptionError
from kinematics.robot import (
    DEFAULT_ARM_JOINTS,
    DEFAULT_FINGERTIPS,
    DEFAULT_HAND_JOINTS,
    DEFAULT_PALM,
    Robot,
)
from kinematics.urdf import CollisionPrimitive
from scenegen.scene import Table

F64 = torch.float64
TWO_ARM = Path(__file__).parent / "data" / "two_arm.urdf"
TWO_ARM_ARGS = dict(
    arm_joints=["yaw", "shoulder", "elbow"],
    hand_joints=["left_finger_joint", "right_finger_joint"],
    fingertips=["left_tip", "right_tip"],
    palm="gripper",
)
TABLE_THICKNESS = 0.05  # assumed slab under the table top for the clearance test


@pytest.fixture(autouse=True, scope="module")
def one_thread() -> Iterator[None]:
    """Run on one intra-op thread: these batches are small, and on a busy 2-core machine the
    OpenMP regions of pytorch-kinematics' indexing cost milliseconds each (about 4x slower)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def default_text() -> str:
    return resources.files("kinematics.assets").joinpath("arm_hand.urdf").read_text("utf-8")


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.default()


@pytest.fixture(scope="module")
def two_arm() -> Robot:
    return Robot.from_urdf(TWO_ARM, **TWO_ARM_ARGS)


@pytest.fixture(params=["arm_hand", "two_arm"])
def any_robot(request: pytest.FixtureRequest) -> tuple[Robot, str]:
    """Each robot with its URDF text."""
    if request.param == "arm_hand":
        return request.getfixturevalue("robot"), default_text()
    return request.getfixturevalue("two_arm"), TWO_ARM.read_text()


def configs(robot: Robot, n: int, seed: int) -> torch.Tensor:
    return robot.sample_configurations(n, torch.Generator().manual_seed(seed))


def vee(w: torch.Tensor) -> torch.Tensor:
    """Axial vector of the skew part of ``... x 3 x 3``."""
    s = 0.5 * (w - w.transpose(-1, -2))
    return torch.stack([s[..., 2, 1], s[..., 0, 2], s[..., 1, 0]], dim=-1)


# ------------------------------------------------------------------ description


def test_default_description(robot: Robot) -> None:
    assert (robot.dof, robot.arm_dof, robot.hand_dof) == (14, 7, 7)
    assert robot.joint_names == DEFAULT_ARM_JOINTS + DEFAULT_HAND_JOINTS
    assert robot.fingertip_names == DEFAULT_FINGERTIPS
    assert robot.palm_name == DEFAULT_PALM
    assert robot.base_name == "base_link"
    assert robot.link_names[0] == "base_link"
    assert set(DEFAULT_FINGERTIPS) | {DEFAULT_PALM} <= set(robot.link_names)
    expected = torch.eye(4, dtype=F64)
    expected[:3, 3] = torch.tensor([0.0, -0.55, 0.0], dtype=F64)
    assert_close(robot.base_pose, expected)
    assert robot.dtype == F64
    assert robot.device == torch.device("cpu")
    assert robot.sphere_radii.shape == (68,)


def test_second_robot_is_not_hard_wired(two_arm: Robot) -> None:
    assert (two_arm.dof, two_arm.arm_dof, two_arm.hand_dof) == (5, 3, 2)
    assert two_arm.base_name == "pedestal"  # a root with geometry is the base itself
    assert_close(two_arm.base_pose, torch.eye(4, dtype=F64))
    q = configs(two_arm, 7, 0)
    assert two_arm.forward(q).shape == (7, 9, 4, 4)
    assert two_arm.fingertips(q).shape == (7, 2, 3)
    assert two_arm.palm_pose(q).shape == (7, 4, 4)
    assert two_arm.jacobian(q, "left_tip").shape == (7, 6, 5)
    assert two_arm.sphere_centres(q).shape == (7, len(two_arm.sphere_radii), 3)
    from_text = Robot.from_urdf(TWO_ARM.read_text(), **TWO_ARM_ARGS)
    assert_close(from_text.forward(q), two_arm.forward(q))


def test_joint_limits_shape_and_order(any_robot: tuple[Robot, str]) -> None:
    robot, text = any_robot
    joints = {j.get("name"): j for j in ET.fromstring(text).iter("joint")}
    for tensor in (robot.lower, robot.upper, robot.velocity_limits, robot.effort_limits):
        assert tensor.shape == (robot.dof,)
        assert tensor.dtype == robot.dtype
    for i, name in enumerate(robot.joint_names):
        limit = joints[name].find("limit")
        if joints[name].get("type") == "continuous":
            assert robot.lower[i] == -math.inf and robot.upper[i] == math.inf
        else:
            assert robot.lower[i].item() == float(limit.get("lower"))
            assert robot.upper[i].item() == float(limit.get("upper"))
        assert robot.velocity_limits[i].item() == float(limit.get("velocity"))
        assert robot.effort_limits[i].item() == float(limit.get("effort"))
    assert bool((robot.lower < robot.upper).all())
    q = configs(robot, 200, 1)
    assert bool(((q >= robot.lower) & (q <= robot.upper)).all())


def test_collision_geometry(robot: Robot, two_arm: Robot) -> None:
    geometry = robot.collision_geometry()
    assert tuple(geometry) == robot.link_names
    assert all(len(prims) >= 1 for prims in geometry.values())  # every link has geometry
    for link, prims in geometry.items():
        for prim in prims:
            assert isinstance(prim, CollisionPrimitive)
            assert prim.link == link
            assert prim.kind in ("box", "cylinder", "sphere")
            assert prim.pose.shape == (4, 4) and not prim.pose.flags.writeable
    (palm,) = geometry["palm"]
    assert (palm.kind, palm.size) == ("cylinder", (0.05, 0.08))
    assert_close(palm.pose[:3, 3].copy(), np.array([0.0, 0.0, -0.04]))
    (tip,) = geometry["finger1_tip"]
    assert (tip.kind, tip.size) == ("sphere", (0.014,))
    assert_close(robot.fingertip_radii, torch.full((3,), 0.014, dtype=F64))
    # rpy of a collision origin: the upper-arm box of two_arm lies along its link's x axis
    (upper,) = two_arm.collision_geometry()["upper"]
    assert upper.kind == "box" and upper.size == (0.04, 0.05, 0.3)
    assert_close(upper.pose[:3, :3].copy() @ np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    assert two_arm.collision_geometry()["left_tip"] == ()


# ------------------------------------------------------------------ kinematics


def pk_joint_values(robot: Robot, text: str, chain: pk.Chain, q: torch.Tensor) -> torch.Tensor:
    """pytorch-kinematics' joint vector for ``q``, mimic joints read from the URDF text."""
    joints = {j.get("name"): j for j in ET.fromstring(text).iter("joint")}
    columns = []
    for name in chain.get_joint_parameter_names():
        mimic = joints[name].find("mimic")
        if mimic is None:
            columns.append(q[:, robot.joint_names.index(name)])
        else:
            master = q[:, robot.joint_names.index(mimic.get("joint"))]
            mult = float(mimic.get("multiplier", 1.0))
            columns.append(mult * master + float(mimic.get("offset", 0.0)))
    return torch.stack(columns, dim=1)


def test_forward_matches_pytorch_kinematics(any_robot: tuple[Robot, str]) -> None:
    robot, text = any_robot
    chain = pk.build_chain_from_urdf(text).to(dtype=F64)
    q = configs(robot, 16, 2)
    expected = chain.forward_kinematics(pk_joint_values(robot, text, chain, q))
    poses = robot.forward(q)
    assert poses.shape == (16, len(robot.link_names), 4, 4)
    for i, name in enumerate(robot.link_names):
        assert_close(poses[:, i], expected[name].get_matrix(), rtol=0.0, atol=1e-12)


def test_mimic_knuckle_is_symmetric(robot: Robot) -> None:
    """finger2 mirrors finger1 in the palm's xz plane when their joints are equal."""
    q = configs(robot, 8, 3)
    q[:, 10:12] = q[:, 8:10]  # finger2 proximal, distal = finger1's
    palm = robot.palm_pose(q)
    tips = robot.fingertips(q)
    local = torch.einsum("bji,bfj->bfi", palm[:, :3, :3], tips - palm[:, None, :3, 3])
    mirror = torch.tensor([1.0, -1.0, 1.0], dtype=F64)
    assert_close(local[:, 1], local[:, 0] * mirror, rtol=0.0, atol=1e-9)


def autograd_jacobian(robot: Robot, q: torch.Tensor, link: str, analytical: bool) -> torch.Tensor:
    """``B x 6 x dof`` from autograd of the link pose (samples are independent)."""
    i = robot.link_index(link)
    pose = robot.forward(q, analytical_grad=analytical)[:, i]

    def top_rows(x: torch.Tensor) -> torch.Tensor:
        return robot.forward(x, analytical_grad=analytical)[:, i, :3, :].sum(0)

    d = torch.autograd.functional.jacobian(top_rows, q)  # 3 x 4 x B x dof
    lin = d[:, 3].permute(1, 0, 2)  # B x 3 x dof
    d_rot = d[:, :3].permute(2, 3, 0, 1)  # B x dof x 3 x 3
    ang = vee(d_rot @ pose[:, None, :3, :3].transpose(-1, -2)).transpose(1, 2)
    return torch.cat([lin, ang], dim=1)


@pytest.mark.parametrize("analytical", [True, False])
def test_jacobian_matches_autograd(any_robot: tuple[Robot, str], analytical: bool) -> None:
    robot, _ = any_robot
    q = configs(robot, 4, 4)
    for link in (*robot.fingertip_names, robot.palm_name, robot.link_names[2]):
        jac = robot.jacobian(q, link)
        assert jac.shape == (4, 6, robot.dof)
        assert_close(jac, autograd_jacobian(robot, q, link, analytical), rtol=0.0, atol=1e-6)


def test_jacobian_and_pose_is_jacobian_and_link_pose(any_robot: tuple[Robot, str]) -> None:
    robot, _ = any_robot
    q = configs(robot, 3, 8)
    for link in (*robot.fingertip_names, robot.palm_name, robot.link_names[0]):
        jac, pose = robot.jacobian_and_pose(q, link)
        assert_close(jac, robot.jacobian(q, link), rtol=0.0, atol=1e-12)
        assert_close(pose, robot.link_pose(q, link), rtol=0.0, atol=1e-12)
    jac1, pose1 = robot.jacobian_and_pose(q[0], robot.palm_name)  # unbatched
    assert jac1.shape == (6, robot.dof) and pose1.shape == (4, 4)


def test_jacobian_matches_finite_differences(any_robot: tuple[Robot, str]) -> None:
    robot, _ = any_robot
    q = configs(robot, 3, 5)
    eps = 1e-6
    steps = eps * torch.eye(robot.dof, dtype=F64)
    # one batched forward call for all +/- perturbations: (2 x B x dof) x dof
    shifted = torch.cat([q[:, None] + steps, q[:, None] - steps]).reshape(-1, robot.dof)
    poses = robot.forward(shifted).reshape(2, 3, robot.dof, len(robot.link_names), 4, 4)
    base = robot.forward(q)
    for link in (*robot.fingertip_names, robot.palm_name):
        i = robot.link_index(link)
        diff = (poses[0, :, :, i] - poses[1, :, :, i]) / (2 * eps)  # B x dof x 4 x 4
        lin = diff[..., :3, 3].transpose(1, 2)
        ang = vee(diff[..., :3, :3] @ base[:, None, i, :3, :3].transpose(-1, -2)).transpose(1, 2)
        expected = torch.cat([lin, ang], dim=1)
        assert_close(robot.jacobian(q, link), expected, rtol=0.0, atol=1e-6)


def test_jacobian_zero_for_joints_that_do_not_move_the_link(robot: Robot) -> None:
    q = configs(robot, 2, 6)
    jac = robot.jacobian(q, "arm_link4")
    assert bool((jac[:, :, 4:] == 0).all())  # only arm joints 1-4 move arm_link4
    jac = robot.jacobian(q, "finger3_tip")  # the thumb: no knuckle, no other finger
    moving = [robot.joint_names.index(n) for n in ("finger3_proximal", "finger3_distal")]
    still = [i for i in range(robot.arm_dof, robot.dof) if i not in moving]
    assert bool((jac[:, :, still] == 0).all())
    assert_close(robot.jacobian(q, "base_link"), torch.zeros(2, 6, robot.dof, dtype=F64))


def test_gradcheck(two_arm: Robot) -> None:
    q = configs(two_arm, 2, 7).requires_grad_()
    assert torch.autograd.gradcheck(two_arm.sphere_centres, (q,))
    assert torch.autograd.gradcheck(two_arm.fingertips, (q,))


def test_batched_equals_per_sample(robot: Robot) -> None:
    q = configs(robot, 64, 8)
    poses, centres = robot.forward(q), robot.sphere_centres(q)
    tips, palm = robot.fingertips(q), robot.palm_pose(q)
    jac = robot.jacobian(q, "finger2_tip")
    for b in range(64):
        assert_close(robot.forward(q[b]), poses[b])
        assert_close(robot.sphere_centres(q[b]), centres[b])
        assert_close(robot.fingertips(q[b]), tips[b])
        assert_close(robot.palm_pose(q[b]), palm[b])
        assert_close(robot.jacobian(q[b], "finger2_tip"), jac[b])


def test_fingertips_and_palm_consistent_with_forward(any_robot: tuple[Robot, str]) -> None:
    robot, _ = any_robot
    q = configs(robot, 5, 9)
    poses = robot.forward(q)
    tips = [robot.link_index(n) for n in robot.fingertip_names]
    assert_close(robot.fingertips(q), poses[:, tips, :3, 3])
    assert_close(robot.palm_pose(q), poses[:, robot.link_index(robot.palm_name)])
    assert_close(robot.link_pose(q, robot.link_names[1]), poses[:, 1])


def test_to_float32(two_arm: Robot) -> None:
    robot = Robot.from_urdf(TWO_ARM, **TWO_ARM_ARGS)
    q = configs(robot, 4, 10)
    expected = robot.forward(q)
    assert robot.to(dtype=torch.float32) is robot
    assert robot.dtype == torch.float32 and robot.lower.dtype == torch.float32
    poses = robot.forward(q.float())
    assert poses.dtype == torch.float32
    assert_close(poses, expected.float(), rtol=0.0, atol=1e-5)
    assert robot.jacobian(q.float(), "left_tip").dtype == torch.float32
    assert robot.sphere_centres(q.float()).dtype == torch.float32


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_matches_cpu(robot: Robot) -> None:
    gpu = Robot.default(device="cuda")
    q = configs(robot, 8, 11)
    assert_close(gpu.forward(q.cuda()).cpu(), robot.forward(q))
    assert_close(gpu.sphere_centres(q.cuda()).cpu(), robot.sphere_centres(q))
    assert_close(gpu.jacobian(q.cuda(), "palm").cpu(), robot.jacobian(q, "palm"))


# ------------------------------------------------------------------ sphere proxies


def test_sphere_proxies_move_rigidly(any_robot: tuple[Robot, str]) -> None:
    robot, _ = any_robot
    links = robot.sphere_links
    assert links.shape == robot.sphere_radii.shape == robot.sphere_is_hand.shape
    assert bool((robot.sphere_radii > 0).all())
    assert set(links.tolist()) == {
        i for i, n in enumerate(robot.link_names) if robot.collision_geometry()[n]
    }
    q = configs(robot, 2, 12)
    centres = robot.sphere_centres(q)
    poses = robot.forward(q)[:, links]  # B x S x 4 x 4
    local = torch.einsum("bsji,bsj->bsi", poses[..., :3, :3], centres - poses[..., :3, 3])
    assert_close(local, robot.sphere_local_centres.expand(2, -1, -1))
    for i in set(links.tolist()):  # distances within a link do not change
        c = centres[:, links == i]
        assert_close(torch.cdist(c[0], c[0]), torch.cdist(c[1], c[1]))


def test_sphere_is_hand(robot: Robot, two_arm: Robot) -> None:
    names = [robot.link_names[i] for i in robot.sphere_links.tolist()]
    hand = [n == "palm" or n.startswith("finger") for n in names]
    assert robot.sphere_is_hand.tolist() == hand
    assert 0 < sum(hand) < len(hand)
    names = [two_arm.link_names[i] for i in two_arm.sphere_links.tolist()]
    hand = [n in ("gripper", "left_finger", "right_finger") for n in names]
    assert two_arm.sphere_is_hand.tolist() == hand


def sample_in(prim: CollisionPrimitive, n: int, rng: np.random.Generator) -> np.ndarray:
    """Points inside (and on the surface of) a primitive, in its link frame, ``n x 3``."""
    if prim.kind == "box":
        local = (rng.random((n, 3)) - 0.5) * np.asarray(prim.size)
    elif prim.kind == "cylinder":
        r, length = prim.size
        angle = rng.random(n) * 2 * np.pi
        rad = r * np.sqrt(rng.random(n))
        rad[: n // 4] = r  # rims and side surface, the hardest points to cover
        local = np.stack([rad * np.cos(angle), rad * np.sin(angle), 0.0 * angle], axis=1)
        local[:, 2] = (rng.random(n) - 0.5) * length
        local[: n // 8, 2] = 0.5 * length
    else:
        d = rng.normal(size=(n, 3))
        local = prim.size[0] * d / np.linalg.norm(d, axis=1, keepdims=True)
    return local @ prim.pose[:3, :3].T + prim.pose[:3, 3]


def test_sphere_proxies_cover_collision_geometry(any_robot: tuple[Robot, str]) -> None:
    robot, _ = any_robot
    rng = np.random.default_rng(0)
    centres = robot.sphere_local_centres.numpy()
    radii = robot.sphere_radii.numpy()
    for i, (link, prims) in enumerate(robot.collision_geometry().items()):
        mine = robot.sphere_links.numpy() == i
        for prim in prims:
            points = sample_in(prim, 400, rng)
            dist = np.linalg.norm(points[:, None] - centres[mine][None], axis=-1)
            assert np.all((dist - radii[mine]).min(axis=1) <= 1e-12), (link, prim.kind)


# ------------------------------------------------------------------ placement


def test_zero_configuration_clear_of_table(robot: Robot) -> None:
    half = 0.5 * torch.tensor(Table().extents, dtype=F64)
    centres = robot.sphere_centres(torch.zeros(robot.dof, dtype=F64))
    radii = robot.sphere_radii
    # distance of each sphere centre to the table slab |x| <= hx, |y| <= hy, -t <= z <= 0
    lo = torch.tensor([-half[0], -half[1], -TABLE_THICKNESS], dtype=F64)
    hi = torch.tensor([half[0], half[1], 0.0], dtype=F64)
    outside = torch.clamp(lo - centres, min=0) + torch.clamp(centres - hi, min=0)
    assert bool((outside.norm(dim=1) > radii).all())
    # everything but the pedestal beside the table is above the table top
    base = robot.sphere_links == robot.link_index("base_link")
    assert bool((centres[~base, 2] - radii[~base] > 0).all())
    over = (centres[:, :2].abs() <= half).all(dim=1)
    assert bool((centres[over, 2] - radii[over] > 0).all())
    # the pedestal stands beside the table, with room to spare
    (pedestal,) = robot.collision_geometry()["base_link"]
    assert -robot.base_pose[1, 3].item() - pedestal.size[0] > half[1].item() + 0.05


def arm_geometry(robot: Robot) -> dict[str, float | torch.Tensor]:
    """Shoulder, link lengths, elbow range and wrist-to-grasp distance from FK."""
    poses = robot.forward(torch.zeros(robot.dof, dtype=F64))
    point = {n: poses[robot.link_index(n), :3, 3] for n in ("arm_link2", "arm_link4", "arm_link6")}
    shoulder, elbow, wrist = point["arm_link2"], point["arm_link4"], point["arm_link6"]
    upper = (elbow - shoulder).norm().item()
    fore = (wrist - elbow).norm().item()
    bend = max(-robot.lower[3].item(), robot.upper[3].item())  # elbow flexion limit
    # grasp centre: mean of the fingertips of a half-closed hand, in front of the palm
    q = torch.zeros(robot.dof, dtype=F64)
    q[robot.arm_dof :] = torch.tensor([1.05, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6], dtype=F64)
    grasp = robot.fingertips(q).mean(dim=0)
    flange = robot.forward(q)[robot.link_index("arm_link7"), :3, 3]
    return {
        "shoulder": shoulder,
        "upper": upper,
        "fore": fore,
        "r_max": upper + fore,
        "r_min": math.sqrt(upper**2 + fore**2 + 2 * upper * fore * math.cos(bend)),
        "hand": (grasp - wrist).norm().item(),
        "flange": (flange - shoulder).norm().item(),
    }


def test_reach_covers_the_workspace(robot: Robot) -> None:
    """Every grasp point of the workspace has a wrist centre within reach, with a margin.

    Workspace: x in [-0.5, 0.5], y in [-0.35, 0.35], z in [0.02, 0.25] above the table top. For a
    grasp at p with approach direction a (within 60 degrees of straight down), the wrist centre is
    w = p - h a, h the wrist-to-grasp-centre distance of the hand. The arm reaches w when
    r_min <= |w - shoulder| <= upper + fore, r_min set by the elbow flexion limit.
    """
    g = arm_geometry(robot)
    assert 0.9 <= g["flange"] <= 1.01  # shoulder-to-flange reach of about 0.9-1.0 m
    margin = 0.05
    grid = torch.tensor(
        list(
            itertools.product(
                np.linspace(-0.5, 0.5, 11), np.linspace(-0.35, 0.35, 8), np.linspace(0.02, 0.25, 4)
            )
        ),
        dtype=F64,
    )  # P x 3
    tilt, turn = torch.meshgrid(
        torch.linspace(0.0, math.radians(60), 7, dtype=F64),
        torch.linspace(0.0, 2 * math.pi, 25, dtype=F64)[:-1],
        indexing="ij",
    )
    approach = torch.stack(
        [tilt.sin() * turn.cos(), tilt.sin() * turn.sin(), -tilt.cos()], dim=-1
    ).reshape(-1, 3)  # A x 3
    wrist = grid[:, None] - g["hand"] * approach[None]  # P x A x 3
    dist = (wrist - g["shoulder"]).norm(dim=-1)
    # the straight-down wrist centre of the far corners is out of reach: tilting is needed
    assert dist[:, 0].max() > g["r_max"]
    slack = torch.minimum(g["r_max"] - margin - dist, dist - g["r_min"] - margin)
    best = slack.max(dim=1).values
    assert bool((best > 0).all()), grid[best <= 0]
    # the literal check: a wrist centre below the sum of link lengths minus the margin
    assert bool((dist.min(dim=1).values < g["r_max"] - margin).all())


def test_ik_reaches_workspace_points(robot: Robot) -> None:
    """Damped least squares puts the grasp centre on the workspace corners and centres.

    For each point one of three approaches (straight down, tilted 45 degrees away from or
    towards the robot) is reached from one of two seeds (arm turned towards the point, elbow
    bent 0.8 or 1.6 rad), within the joint limits.
    """
    points = torch.tensor(
        list(itertools.product([-0.5, 0.0, 0.5], [-0.35, 0.0, 0.35], [0.02, 0.25])), dtype=F64
    )
    n_points, n_tilts, n_seeds, depth = len(points), 3, 2, 0.10
    shoulder = arm_geometry(robot)["shoulder"]
    out = points[:, :2] - shoulder[:2]
    out = out / out.norm(dim=1, keepdim=True)
    approach = torch.stack(
        [
            torch.cat([out * math.sin(t), torch.full((n_points, 1), -math.cos(t), dtype=F64)], 1)
            for t in (0.0, math.pi / 4, -math.pi / 4)
        ],
        dim=1,
    )  # P x 3 x 3
    seeds = torch.zeros(n_points, n_seeds, robot.dof, dtype=F64)
    # at q = 0 positive pitches lean the arm towards +y: turn that towards the point
    seeds[:, :, 0] = (torch.atan2(out[:, 1], out[:, 0]) - math.pi / 2)[:, None]
    seeds[:, :, 1] = 0.3
    seeds[:, :, 3] = torch.tensor([0.8, 1.6], dtype=F64)
    seeds[:, :, 5] = 1.0
    q = seeds[:, None].expand(-1, n_tilts, -1, -1).reshape(-1, robot.dof).clone()
    target = points[:, None, None].expand(-1, n_tilts, n_seeds, 3).reshape(-1, 3)
    approach = approach[:, :, None].expand(-1, -1, n_seeds, 3).reshape(-1, 3)
    arm = slice(0, robot.arm_dof)
    eye = torch.eye(6, dtype=F64)
    for _ in range(60):
        palm = robot.palm_pose(q)
        z, offset = palm[:, :3, 2], depth * palm[:, :3, 2]
        jac = robot.jacobian(q, "palm")[:, :, arm]
        ang = jac[:, 3:]
        lin = jac[:, :3] + torch.linalg.cross(ang.transpose(1, 2), offset[:, None]).transpose(1, 2)
        task = torch.cat([lin, ang], dim=1)
        error = torch.cat([target - palm[:, :3, 3] - offset, torch.linalg.cross(z, approach)], 1)
        step = task.transpose(1, 2) @ torch.linalg.solve(
            task @ task.transpose(1, 2) + 1e-2 * eye, error[..., None]
        )
        q = q.clone()
        q[:, arm] = torch.clamp(q[:, arm] + step[..., 0], robot.lower[arm], robot.upper[arm])
    palm = robot.palm_pose(q)
    reached = (palm[:, :3, 3] + depth * palm[:, :3, 2] - target).norm(dim=1) < 1e-4
    aligned = (palm[:, :3, 2] * approach).sum(dim=1) > math.cos(1e-3)
    ok = (reached & aligned).reshape(n_points, -1).any(dim=1)
    assert bool(ok.all()), points[~ok]
    assert bool(((q >= robot.lower) & (q <= robot.upper)).all())


# ------------------------------------------------------------------ errors


def test_bad_q(robot: Robot) -> None:
    with pytest.raises(ValueError, match=r"B x 14 or 14 \(joints arm_joint_1, .*finger3_distal"):
        robot.forward(torch.zeros(3, 13, dtype=F64))
    with pytest.raises(ValueError, match=r"got shape \(2, 3, 14\)"):
        robot.sphere_centres(torch.zeros(2, 3, 14, dtype=F64))
    with pytest.raises(ValueError, match=r"dtype torch\.float32"):
        robot.fingertips(torch.zeros(14))
    with pytest.raises(TypeError, match=r"torch\.Tensor"):
        robot.forward([0.0] * 14)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown link 'hand'"):
        robot.jacobian(torch.zeros(14, dtype=F64), "hand")
    with pytest.raises(ValueError, match="unknown link 'hand'"):
        robot.link_pose(torch.zeros(14, dtype=F64), "hand")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (dict(arm_joints=["yaw", "shoulder", "nope"]), "unknown joint 'nope' in arm_joints"),
        (dict(hand_joints=["left_finger_joint"]), "not listed .*: right_finger_joint"),
        (dict(hand_joints=["left_finger_joint", "wrist"]), "joint 'wrist' in hand_joints is fixed"),
        (dict(arm_joints=["yaw", "shoulder", "elbow", "yaw"]), "'yaw' is listed twice"),
        (dict(fingertips=["left_tip", "thumb_tip"]), "unknown link 'thumb_tip' in fingertips"),
        (dict(palm="hand"), "unknown link 'hand' in palm"),
    ],
)
def test_bad_names(change: dict[str, object], message: str) -> None:
    with pytest.raises(RobotDescriptionError, match=message) as info:
        Robot.from_urdf(TWO_ARM, **{**TWO_ARM_ARGS, **change})  # type: ignore[arg-type]
    assert info.value.source == str(TWO_ARM)


def test_mimic_joint_cannot_be_listed() -> None:
    hand = ["finger2_knuckle", *DEFAULT_HAND_JOINTS[1:]]
    with pytest.raises(RobotDescriptionError, match="mimics 'finger1_knuckle'"):
        Robot.from_urdf(default_text(), DEFAULT_ARM_JOINTS, hand, DEFAULT_FINGERTIPS, "palm")


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere.urdf"
    with pytest.raises(FileNotFoundError, match=r"nowhere\.urdf"):
        Robot.from_urdf(missing, **TWO_ARM_ARGS)
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(RobotDescriptionError, match=re.escape(f"{broken}: not a valid URDF")):
        Robot.from_urdf(broken, **TWO_ARM_ARGS)
    dangling = tmp_path / "dangling.urdf"
    dangling.write_text(
        "<robot name='x'><link name='a'/><joint name='j' type='revolute'>"
        "<parent link='a'/><child link='b'/><limit lower='0' upper='1' effort='1' velocity='1'/>"
        "</joint></robot>"
    )
    with pytest.raises(RobotDescriptionError, match="unknown link 'b'"):
        Robot.from_urdf(dangling, **TWO_ARM_ARGS)
    mesh = TWO_ARM.read_text().replace('<sphere radius="0.03"/>', '<mesh filename="f.stl"/>')
    with pytest.raises(RobotDescriptionError, match=r"<urdf text>: link 'fore' .* Mesh"):
        Robot.from_urdf(mesh, **TWO_ARM_ARGS)


def test_parser_warnings_go_to_the_log(
    caplog: pytest.LogCaptureFixture, capsys: pytest.CaptureFixture[str]
) -> None:
    text = TWO_ARM.read_text().replace('<link name="turret">', '<link name="turret"><odd/>')
    with caplog.at_level(logging.WARNING, logger="kinematics.urdf"):
        Robot.from_urdf(text, **TWO_ARM_ARGS)
    assert any('Unknown tag "odd"' in r.getMessage() for r in caplog.records)
    assert capsys.readouterr().err == ""
