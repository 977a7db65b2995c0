"""Tests of kinematics.self_collision: the allowed link pairs against a brute-force reading of the
URDF, the sphere distances against a loop, their gradients, and configurations built to collide
(checked with the validator on exact geometry and with the sphere cost)."""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET
from importlib import resources

import fcl
import pytest
import torch

from kinematics.errors import RobotDescriptionError
from kinematics.planning import collision_cost, home_configuration
from kinematics.robot import DEFAULT_URDF, Robot
from kinematics.self_collision import (
    SelfCollisionSpheres,
    rigid_bodies,
    self_collision_distance,
    self_collision_pairs,
    self_collision_spheres,
)
from kinematics.validate import TrajectoryValidator
from scenegen.scene import Scene

F64 = torch.float64


def urdf_text() -> str:
    return resources.files("kinematics.assets").joinpath(DEFAULT_URDF).read_text("utf-8")


def names(robot: Robot, pairs: tuple[tuple[int, int], ...]) -> set[tuple[str, str]]:
    return {(robot.link_names[i], robot.link_names[j]) for i, j in pairs}


def wrist_folded(robot: Robot) -> torch.Tensor:
    """Home with the wrist pitched to 2.0 rad: the flange (arm_link7) sinks into the forearm."""
    q = home_configuration(robot)
    q[5] = 2.0
    return q


def arm_folded(robot: Robot) -> torch.Tensor:
    """Shoulder and elbow pitched to their limits: the forearm comes down onto the pedestal."""
    q = torch.zeros(robot.dof, dtype=F64)
    q[1], q[3] = float(robot.upper[1]), float(robot.upper[3])
    return q


def fingers_closed(robot: Robot) -> torch.Tensor:
    """Home with every finger flexion joint at its upper limit and no object: they interlock."""
    q = home_configuration(robot)
    q[robot.arm_dof + 1 :] = robot.upper[robot.arm_dof + 1 :]
    return q


# ------------------------------------------------------------------------------ the pairs
def brute_force_pairs(robot: Robot) -> set[tuple[str, str]]:
    """Link pairs with geometry whose tree path holds at least two moving joints."""
    root = ET.fromstring(urdf_text())
    up = {}  # child -> (parent, joint type)
    for joint in root.iter("joint"):
        up[joint.find("child").get("link")] = (joint.find("parent").get("link"), joint.get("type"))

    def chain(link: str) -> list[tuple[str, str]]:  # (link, type of the joint above it) to root
        out = []
        while link in up:
            out.append((link, up[link][1]))
            link = up[link][0]
        return out

    geometry = robot.collision_geometry()
    out = set()
    for a, b in itertools.combinations(robot.link_names, 2):
        if not geometry[a] or not geometry[b]:
            continue
        ca, cb = chain(a), chain(b)
        above_a, above_b = {x for x, _ in ca}, {x for x, _ in cb}
        # joints on the path: those above a link below the common ancestor on either side
        path = [t for x, t in ca if x not in above_b] + [t for x, t in cb if x not in above_a]
        if sum(t != "fixed" for t in path) >= 2:
            out.add((a, b))
    return out


def test_pairs_match_a_brute_force_reading_of_the_urdf(robot: Robot) -> None:
    pairs = self_collision_pairs(robot)
    assert all(i < j for i, j in pairs) and list(pairs) == sorted(set(pairs))
    assert names(robot, pairs) == brute_force_pairs(robot)
    assert len(pairs) == 178


@pytest.mark.parametrize(
    ("a", "b", "allowed"),
    [
        ("arm_link6", "arm_link7", False),  # a moving joint between them
        ("base_link", "arm_link1", False),
        ("arm_link7", "palm", False),  # welded by a fixed joint
        ("arm_link6", "palm", False),  # the palm is welded to arm_link7, adjacent to arm_link6
        ("palm", "finger3_proximal", False),  # the thumb's knuckle is welded to the palm
        ("finger1_distal", "finger1_tip", False),
        ("finger1_proximal", "finger1_tip", False),  # the tip is welded to the distal link
        ("palm", "finger1_knuckle", False),
        ("arm_link1", "palm", True),
        ("arm_link5", "arm_link7", True),
        ("base_link", "arm_link2", True),
        ("palm", "finger1_proximal", True),  # the moving knuckle is between them
        ("finger1_knuckle", "finger2_knuckle", True),
        ("finger1_tip", "finger2_tip", True),
        ("finger3_knuckle", "finger1_proximal", True),
    ],
)
def test_adjacent_and_welded_links_are_excluded(
    robot: Robot, a: str, b: str, allowed: bool
) -> None:
    i, j = sorted((robot.link_index(a), robot.link_index(b)))
    assert ((i, j) in self_collision_pairs(robot)) is allowed


def test_rigid_bodies_follow_the_fixed_joints(robot: Robot) -> None:
    bodies = dict(zip(robot.link_names, rigid_bodies(robot), strict=True))
    assert bodies["arm_link7"] == bodies["palm"] == bodies["finger3_knuckle"]
    for k in (1, 2, 3):
        assert bodies[f"finger{k}_distal"] == bodies[f"finger{k}_tip"]
    assert len(set(bodies.values())) == 16  # 21 links, 5 welded onto another


def test_the_urdf_can_be_given_explicitly(robot: Robot) -> None:
    assert self_collision_pairs(robot, urdf=urdf_text()) == self_collision_pairs(robot)
    # the structure of the text decides: with arm_joint_7 fixed, arm_link6 joins the palm's body
    welded = urdf_text().replace(
        '<joint name="arm_joint_7" type="revolute">', '<joint name="arm_joint_7" type="fixed">'
    )
    pairs = names(robot, self_collision_pairs(robot, urdf=welded))
    assert ("arm_link5", "arm_link7") not in pairs and ("arm_link4", "arm_link7") in pairs
    with pytest.raises(RobotDescriptionError, match="not a valid URDF"):
        self_collision_pairs(robot, urdf="<robot")
    assert robot.urdf.source == robot.source  # the description the robot was built from


# ---------------------------------------------------------------------- sphere distances
def test_sphere_distance_matches_a_loop() -> None:
    g = torch.Generator().manual_seed(0)
    centres = torch.randn(3, 2, 6, 3, generator=g, dtype=F64)
    radii = torch.rand(6, generator=g, dtype=F64)
    first, second = torch.tensor([0, 0, 1, 2, 4]), torch.tensor([1, 3, 5, 5, 5])
    pairs = SelfCollisionSpheres(
        first=first, second=second, link_pairs=(), rest_distance=torch.ones(5, dtype=F64)
    )
    d = self_collision_distance(centres, radii, pairs)
    assert d.shape == (3, 2, 5)
    want = torch.empty(3, 2, 5, dtype=F64)
    for b, c, k in itertools.product(range(3), range(2), range(5)):
        i, j = int(first[k]), int(second[k])
        gap = torch.linalg.vector_norm(centres[b, c, i] - centres[b, c, j])
        want[b, c, k] = gap - radii[i] - radii[j]
    torch.testing.assert_close(d, want)


def test_sphere_distance_gradients() -> None:
    g = torch.Generator().manual_seed(1)
    centres = torch.randn(2, 4, 3, generator=g, dtype=F64, requires_grad=True)
    radii = torch.rand(4, generator=g, dtype=F64, requires_grad=True)
    pairs = SelfCollisionSpheres(
        first=torch.tensor([0, 1, 2]),
        second=torch.tensor([3, 2, 3]),
        link_pairs=(),
        rest_distance=torch.ones(3, dtype=F64),
    )
    assert torch.autograd.gradcheck(
        lambda c, r: self_collision_distance(c, r, pairs), (centres, radii)
    )


def test_sphere_table(robot: Robot) -> None:
    table = self_collision_spheres(robot)
    assert self_collision_spheres(robot) is table  # cached
    links = robot.sphere_links
    allowed = set(self_collision_pairs(robot))
    la, lb = links[table.first].tolist(), links[table.second].tolist()
    assert all((i, j) in allowed for i, j in zip(la, lb, strict=True))
    # every sphere pair of an allowed link pair, less those overlapping at rest, each once
    rest = torch.clamp(torch.zeros(robot.dof, dtype=F64), robot.lower, robot.upper)
    c, r = robot.sphere_centres(rest), robot.sphere_radii
    want = {
        (a, b)
        for a, b in itertools.combinations(range(len(r)), 2)
        if (int(links[a]), int(links[b])) in allowed
        and float((c[a] - c[b]).norm() - r[a] - r[b]) > 0
    }
    got = list(zip(table.first.tolist(), table.second.tolist(), strict=True))
    assert len(got) == len(set(got)) and set(got) == want
    assert len(table) == 1877  # 3 of 1880 overlap at rest (see the module docstring)
    torch.testing.assert_close(
        table.rest_distance, self_collision_distance(c, r, table), rtol=0, atol=1e-12
    )
    assert float(table.rest_distance.min()) > 0.0
    t32 = self_collision_spheres(robot, torch.float32)
    assert t32.rest_distance.dtype == torch.float32 and torch.equal(t32.first, table.first)


# ------------------------------------------------------------- configurations that collide
def exact_self_collisions(robot: Robot, q: torch.Tensor) -> set[tuple[str, str]]:
    """Allowed link pairs whose primitives overlap, by python-fcl on every primitive pair."""
    poses = robot.forward(q).numpy()
    geometry = robot.collision_geometry()
    out = set()
    for i, j in self_collision_pairs(robot):
        a, b = robot.link_names[i], robot.link_names[j]
        for pa, pb in itertools.product(geometry[a], geometry[b]):
            objs = []
            for link, p in ((i, pa), (j, pb)):
                w = poses[link] @ p.pose
                shape = {"box": fcl.Box, "cylinder": fcl.Cylinder, "sphere": fcl.Sphere}[p.kind]
                objs.append(fcl.CollisionObject(shape(*p.size), fcl.Transform(w[:3, :3], w[:3, 3])))
            if fcl.collide(*objs, fcl.CollisionRequest(), fcl.CollisionResult()):
                out.add((a, b))
    return out


def sphere_cost(robot: Robot, q: torch.Tensor, margin: float = 0.0) -> float:
    d = self_collision_distance(
        robot.sphere_centres(q[None]), robot.sphere_radii, self_collision_spheres(robot)
    )
    return float(collision_cost(d, margin)[0])


@pytest.mark.parametrize(
    ("make", "expected"),
    [
        (wrist_folded, {("arm_link5", "arm_link7")}),
        (arm_folded, {("base_link", "arm_link5"), ("base_link", "arm_link6")}),
        (fingers_closed, {("finger3_knuckle", "finger1_proximal"), ("palm", "finger3_tip")}),
    ],
)
def test_configurations_built_to_collide(
    robot: Robot, make, expected: set[tuple[str, str]]
) -> None:
    q = make(robot)
    res = TrajectoryValidator(robot, Scene(())).validate(q[None], substeps=1)
    found = {(s.first, s.second) for s in res.self_collisions}
    assert not res.ok
    assert expected <= found
    assert found == exact_self_collisions(robot, q)  # the broad phase loses nothing
    assert all(s.step == 0 for s in res.self_collisions)
    assert "self-collision" in res.reason
    assert sphere_cost(robot, q) > 0.0


@pytest.mark.parametrize("which", ["home", "zero"])
def test_home_and_zero_are_free(robot: Robot, which: str) -> None:
    q = home_configuration(robot) if which == "home" else torch.zeros(robot.dof, dtype=F64)
    res = TrajectoryValidator(robot, Scene(())).validate(q[None], substeps=1)
    assert res.self_collisions == () and not exact_self_collisions(robot, q)
    assert sphere_cost(robot, q) == 0.0
    # a per-pair margin capped by the distances at rest leaves the cost zero at rest for any margin
    if which == "zero":
        table = self_collision_spheres(robot)
        d = self_collision_distance(robot.sphere_centres(q[None]), robot.sphere_radii, table)
        assert float(collision_cost(d, torch.clamp(table.rest_distance, max=0.02))[0]) == 0.0


def test_random_configurations_agree_with_brute_force(robot: Robot) -> None:
    g = torch.Generator().manual_seed(3)
    v = TrajectoryValidator(robot, Scene(()))
    for q in robot.sample_configurations(12, generator=g):
        found = {(s.first, s.second) for s in v.validate(q[None], substeps=1).self_collisions}
        exact = exact_self_collisions(robot, q)
        assert found == exact
        if exact:  # the spheres are conservative: every exact overlap shows in the cost
            assert sphere_cost(robot, q) > 0.0
