"""Tests of kinematics.planning: cost terms, seeds, and plans validated on exact geometry."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from kinematics.ik import home_configuration
from kinematics.planning import (
    MotionPlan,
    PlannerConfig,
    collision_cost,
    limit_cost,
    object_proxies,
    opposedness_cost,
    plan_grasp,
    plan_pick_place,
    rotation_error,
    smoothness_cost,
    surface_normals,
)
from kinematics.planning.costs import sparse_collision_cost
from kinematics.planning.grasp import _grasp_seeds, _GraspProblem
from kinematics.planning.problem import _forward, _Kinematics, _robot_as
from kinematics.robot import Robot
from kinematics.sdf import SceneSDF
from kinematics.self_collision import self_collision_distance
from kinematics.validate import TrajectoryValidator
from scenegen.poses import pose_matrix
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball, Box, Cylinder, Tray

F64 = torch.float64
FAST = PlannerConfig(seeds=8, trajectory_seeds=3, iterations=25, trajectory_iterations=15)


def easy_scene() -> Scene:
    return Scene(
        (
            SceneObject("b1", Box((0.05, 0.04, 0.06)), np.array([0.15, 0.0, 0.03])),
            SceneObject("s1", Ball(0.03), np.array([-0.25, 0.2, 0.03])),
        )
    )


def easy_target() -> np.ndarray:
    target = pose_matrix(easy_scene()["b1"].moved(np.array([-0.1, 0.1, 0.03])))
    return target


@pytest.fixture(scope="module")
def easy_plan(robot: Robot) -> MotionPlan:
    return plan_pick_place(robot, easy_scene(), "b1", easy_target())


# ------------------------------------------------------------------------ closed forms
def test_smoothness_cost_closed_form() -> None:
    traj = torch.tensor([[[0.0, 0.0], [1.0, 2.0], [1.0, 4.0]]], dtype=F64)
    assert smoothness_cost(traj).tolist() == [1.0 + 4.0 + 0.0 + 4.0]


def test_limit_cost_closed_form_and_gradient() -> None:
    lower = torch.tensor([-1.0, -math.inf], dtype=F64)
    upper = torch.tensor([1.0, math.inf], dtype=F64)
    q = torch.tensor([[[-0.98, 5.0], [0.5, -7.0], [0.99, 0.0]]], dtype=F64, requires_grad=True)
    c = limit_cost(q, lower, upper, band=0.05)
    assert c.item() == pytest.approx(0.03**2 + 0.04**2)  # continuous joint: no cost
    (g,) = torch.autograd.grad(c.sum(), q)
    assert g[0, 0, 0].item() == pytest.approx(-2 * 0.03)
    assert g[0, 2, 0].item() == pytest.approx(2 * 0.04)
    assert g[0, :, 1].abs().sum().item() == 0.0


def test_collision_cost_closed_form() -> None:
    d = torch.tensor([[0.02, 0.005, -0.01, -0.5]], dtype=F64)
    margin = torch.tensor([0.01, 0.01, 0.01, -1.0], dtype=F64)  # the last pair is off
    assert collision_cost(d, margin).item() == pytest.approx(0.005**2 + 0.02**2)


def _random_arm(robot: Robot, n: int) -> tuple[_Kinematics, torch.Tensor]:
    g = torch.Generator().manual_seed(3)
    return _Kinematics(robot), robot.sample_configurations(n, generator=g)


def test_sparse_collision_cost_is_the_dense_one(robot: Robot) -> None:
    kin, q = _random_arm(robot, 24)
    q = q.reshape(4, 6, -1).requires_grad_(True)
    centres = _forward(kin, q)[0]  # 4 x 6 x S x 3
    sdf = SceneSDF.from_scene(easy_scene(), dtype=F64)
    g = torch.Generator().manual_seed(4)
    margin = 0.1 * torch.rand(6, centres.shape[2], len(sdf), generator=g, dtype=F64) - 0.02
    margin[:, :5] = -1.0  # some pairs switched off
    dense = collision_cost(sdf(centres) - kin.radii[:, None], margin)
    sparse = sparse_collision_cost(sdf, centres, kin.radii, margin)
    assert float(dense.detach().max()) > 0.0  # the test bites: some seeds have violations
    torch.testing.assert_close(sparse, dense)
    (g_dense,) = torch.autograd.grad(dense.sum(), q, retain_graph=True)
    (g_sparse,) = torch.autograd.grad(sparse.sum(), q)
    torch.testing.assert_close(g_sparse, g_dense)


def test_sparse_collision_cost_of_clear_spheres_is_zero(robot: Robot) -> None:
    kin, q = _random_arm(robot, 2)
    centres = _forward(kin, q[:, None])[0] + 10.0  # far above everything
    sdf = SceneSDF.from_scene(easy_scene(), dtype=F64)
    cost = sparse_collision_cost(sdf, centres, kin.radii, torch.tensor(0.01, dtype=F64))
    torch.testing.assert_close(cost, torch.zeros(2, dtype=F64))


@pytest.mark.parametrize("margin", [0.005, 0.05])
def test_self_collision_cost_is_the_dense_one(robot: Robot, margin: float) -> None:
    kin, q = _random_arm(robot, 30)
    q = q.reshape(5, 6, -1).requires_grad_(True)
    centres = _forward(kin, q)[0]
    d = self_collision_distance(centres, kin.radii, kin.self_pairs)
    dense = collision_cost(d, torch.clamp(kin.self_pairs.rest_distance, max=margin))
    sparse = kin.self_collision(centres, margin)
    assert float(dense.detach().max()) > 0.0  # the test bites: some seeds have violations
    torch.testing.assert_close(sparse, dense)
    (g_dense,) = torch.autograd.grad(dense.sum(), q, retain_graph=True)
    (g_sparse,) = torch.autograd.grad(sparse.sum(), q)
    torch.testing.assert_close(g_sparse, g_dense)


def test_opposedness_cost_closed_form() -> None:
    x = torch.tensor([1.0, 0.0, 0.0], dtype=F64)
    y = torch.tensor([0.0, 1.0, 0.0], dtype=F64)
    w = torch.tensor([0.5, 0.5, 1.0], dtype=F64)
    two_vs_one = torch.stack([x, x, -x])[None]
    assert opposedness_cost(two_vs_one, w).item() == pytest.approx(0.0)
    assert opposedness_cost(two_vs_one).item() == pytest.approx(1.0 / 9.0)  # equal weights
    same = torch.stack([x, x, x])[None]
    assert opposedness_cost(same, w).item() == pytest.approx(1.0)
    corner = torch.stack([x, y, -x])[None]  # 0.5 x + 0.5 y - x = (-0.5, 0.5, 0) / 2
    assert opposedness_cost(corner, w).item() == pytest.approx(0.125)


def test_surface_normals_are_unit_gradients_of_the_sdf() -> None:
    obj = SceneObject("b1", Box((0.1, 0.2, 0.3)), np.array([0.1, 0.0, 0.15]))
    sdf = SceneSDF.from_scene(Scene((obj,)), include_table=False)
    pts = torch.tensor([[[0.3, 0.01, 0.12], [0.1, -0.25, 0.2], [0.11, 0.02, 0.16]]], dtype=F64)
    phi, n = surface_normals(lambda p: sdf(p)[..., 0], pts, create_graph=False)
    expect = torch.tensor([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]], dtype=F64)
    assert torch.allclose(n[0], expect)
    assert torch.allclose(phi[0], torch.tensor([0.15, 0.15, -0.04], dtype=F64))
    ball = SceneSDF.from_scene(
        Scene((SceneObject("s1", Ball(0.05), np.zeros(3)),)), include_table=False
    )
    p = torch.tensor([[[0.3, 0.4, 0.0]]], dtype=F64)
    _, n = surface_normals(lambda x: ball(x)[..., 0], p)
    assert torch.allclose(n[0, 0], torch.tensor([0.6, 0.8, 0.0], dtype=F64))


def test_rotation_error_respects_symmetries() -> None:
    def rz(a: float) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    rx_pi = np.diag([1.0, -1.0, -1.0])
    box = SceneObject("b", Box((0.03, 0.05, 0.07)), np.zeros(3))
    cyl = SceneObject("c", Cylinder(0.02, 0.1), np.zeros(3))
    ball = SceneObject("s", Ball(0.03), np.zeros(3))
    assert rotation_error(box, rz(math.pi), np.eye(3)) == pytest.approx(0.0, abs=1e-7)
    assert rotation_error(box, rz(0.3), np.eye(3)) == pytest.approx(0.3)
    assert rotation_error(box, rz(math.pi / 2), np.eye(3)) == pytest.approx(math.pi / 2)
    assert rotation_error(cyl, rz(1.0) @ rx_pi, np.eye(3)) == pytest.approx(0.0, abs=1e-7)
    assert rotation_error(ball, rx_pi @ rz(0.7), np.eye(3)) == 0.0


@pytest.mark.parametrize(
    "shape", [Box((0.05, 0.08, 0.03)), Cylinder(0.03, 0.12), Ball(0.04)], ids=str
)
def test_object_proxies_lie_on_the_surface(shape: Box | Cylinder | Ball) -> None:
    obj = SceneObject("o", shape, np.array([0.1, -0.1, 0.2]), np.array([0.9, 0.1, 0.3, 0.2]))
    pts, radii = object_proxies(obj)
    world = pts @ torch.tensor(obj.rotation).T + torch.tensor(obj.position)
    sdf = SceneSDF.from_scene(Scene((obj,)), include_table=False)
    phi = sdf(world[None])[0, :, 0]
    assert torch.allclose(phi, -radii, atol=1e-9)  # the surface, or a ball's own sphere
    if not isinstance(shape, Ball):  # no surface point farther than the spacing from a proxy
        g = torch.Generator().manual_seed(0)
        probe = (torch.rand(4000, 3, generator=g, dtype=F64) - 0.5) * 0.3 + world.mean(0)
        d = sdf(probe[None])[0, :, 0]
        near = probe[d.abs() < 1e-3]
        assert len(near) > 0
        assert torch.cdist(near, world).amin(1).max() < 0.02


def test_home_configuration_is_clear(robot: Robot) -> None:
    q = home_configuration(robot)
    assert bool(((q >= robot.lower) & (q <= robot.upper)).all())
    palm = robot.palm_pose(q)
    assert palm[2, 3] > 0.4 and palm[2, 2] < -0.99  # high above the table, pointing down
    assert TrajectoryValidator(robot, easy_scene()).validate(q[None]).ok


# ---------------------------------------------------------------- finite differences
def grasp_problem(robot: Robot, config: PlannerConfig) -> tuple[_GraspProblem, list, tuple]:
    scene = easy_scene()
    obj = scene["b1"]
    kin = _Kinematics(_robot_as(robot, F64))
    sdf = SceneSDF.from_scene(scene, dtype=F64)
    obj_sdf = SceneSDF.from_scene(Scene((obj,)), dtype=F64, include_table=False)
    q0 = home_configuration(robot)
    problem = _GraspProblem(kin, config, sdf, obj_sdf, sdf.index("b1"), q0, obj.bottom_z())
    xs, approach, centre = _grasp_seeds(kin, obj, q0, config)
    return problem, xs, (approach, centre)


@pytest.mark.parametrize("stage", ["final", "trajectory"])
def test_grasp_cost_gradient_matches_finite_differences(robot: Robot, stage: str) -> None:
    config = dataclasses.replace(FAST, dtype=F64, seeds=3)
    problem, xs, (approach, centre) = grasp_problem(robot, config)
    if stage == "trajectory":
        back, pre, closed = xs
        T = config.waypoints
        s = torch.linspace(0, 1, T - 1, dtype=F64)[1:, None]
        traj = torch.cat([problem.q0 + s[None] * (back - problem.q0)[:, None], pre[:, None]], 1)
        xs = [traj, closed]
    g = torch.Generator().manual_seed(3)
    xs = [x + 0.02 * torch.randn(x.shape, generator=g, dtype=F64) for x in xs]
    dirs = [torch.randn(x.shape, generator=g, dtype=F64) for x in xs]

    def total(t: float) -> torch.Tensor:
        return problem.terms(
            [x + t * d for x, d in zip(xs, dirs, strict=True)], stage, approach, centre
        )[0]

    leaves = [x.clone().requires_grad_(True) for x in xs]
    c = problem.terms(leaves, stage, approach, centre)[0]
    grads = torch.autograd.grad(c.sum(), leaves)
    analytic = sum((gr * d).reshape(len(d), -1).sum(-1) for gr, d in zip(grads, dirs, strict=True))
    h = 1e-6
    numeric = (total(h) - total(-h)) / (2 * h)
    assert torch.allclose(analytic, numeric, rtol=1e-4, atol=1e-6)


def test_grasp_terms_at_the_warm_start(robot: Robot) -> None:
    """The IK warm start already puts the palm on the approach axis through the grasp centre."""
    problem, xs, (approach, centre) = grasp_problem(robot, dataclasses.replace(FAST, dtype=F64))
    _, terms = problem.terms(xs, "final", approach, centre)
    assert float(terms["approach_axis"].min()) < 1e-4
    assert float(terms["centre"].min()) < 1e-6
    assert set(terms) == {
        "smooth",
        "collision",
        "limits",
        "approach_axis",
        "centre",
        "fingertip",
        "opposedness",
        "support",
        "approach",
        "self_collision",
    }


# ------------------------------------------------------------------------------- plans
def test_easy_plan_succeeds_and_validates(robot: Robot, easy_plan: MotionPlan) -> None:
    plan = easy_plan
    assert plan.success, plan.reason
    assert plan.reason == ""
    T = PlannerConfig().waypoints
    assert plan.reach.shape == (T, robot.dof) and plan.place.shape == (T, robot.dof)
    assert plan.reach.dtype == robot.dtype
    assert torch.equal(plan.reach[0], home_configuration(robot))
    assert torch.equal(plan.place[0], plan.grasp_q)
    assert torch.equal(plan.grasp_q[: robot.arm_dof], plan.reach[-1, : robot.arm_dof])
    assert set(plan.validation) == {"reach", "place"}
    assert all(v.ok for v in plan.validation.values())
    assert plan.placement_error < 0.005 and plan.rotation_error < 0.05
    assert plan.seconds > 0 and "grasp/fingertip" in plan.costs and "place/total" in plan.costs


def test_easy_plan_keeps_limits_and_revalidates(robot: Robot, easy_plan: MotionPlan) -> None:
    plan = easy_plan
    for traj in (plan.reach, plan.place, plan.grasp_q[None]):
        assert bool(((traj >= robot.lower) & (traj <= robot.upper)).all())
    scene = easy_scene()
    v = TrajectoryValidator(robot, scene)
    reach = torch.cat([plan.reach, plan.grasp_q[None]])
    assert v.validate(reach, grasped="b1", substeps=10).ok
    assert v.validate(plan.place, held=("b1", plan.palm_T_object), substeps=10).ok
    # the planned placement is the forward kinematics of the release
    placed = robot.palm_pose(plan.place[-1]).numpy() @ plan.palm_T_object
    assert np.allclose(placed, plan.placed_pose)
    assert np.linalg.norm(placed[:3, 3] - easy_target()[:3, 3]) < 0.005
    # the grasp: the fingertips close on the object, the palm frame holds it
    sdf = SceneSDF.from_scene(Scene((scene["b1"],)), include_table=False)
    gaps = sdf(robot.fingertips(plan.grasp_q))[:, 0] - robot.fingertip_radii
    assert float(gaps.abs().max()) < 0.005
    held = robot.palm_pose(plan.grasp_q).numpy() @ plan.palm_T_object
    assert np.allclose(held, pose_matrix(scene["b1"]), atol=1e-9)


def test_a_second_pick_starts_from_the_release(robot: Robot, easy_plan: MotionPlan) -> None:
    """After a release the fingers are next to the placed object: the reach backs off first."""
    assert easy_plan.success
    moved = easy_scene()["b1"].moved(easy_plan.placed_pose[:3, 3].copy())
    scene = easy_scene().with_object(moved)
    target = pose_matrix(scene["s1"].moved(np.array([0.2, -0.15, 0.03])))
    plan = plan_pick_place(robot, scene, "s1", target, q_start=easy_plan.place[-1], config=FAST)
    assert plan.success, plan.reason
    assert torch.equal(plan.reach[0], easy_plan.place[-1])


def test_target_out_of_reach_fails_with_a_reason(robot: Robot) -> None:
    target = easy_target()
    target[:3, 3] = [0.0, 1.4, 0.03]  # beyond the far side of the table and the arm's reach
    config = dataclasses.replace(FAST, grasp_attempts=1)
    plan = plan_pick_place(robot, easy_scene(), "b1", target, config=config)
    assert not plan.success
    assert "placement error" in plan.reason


def test_target_inside_another_object_fails_with_a_reason(robot: Robot) -> None:
    target = easy_target()
    target[:3, 3] = [-0.24, 0.2, 0.03]  # into the ball s1
    plan = plan_pick_place(robot, easy_scene(), "b1", target, config=FAST)
    assert not plan.success
    assert "not free" in plan.reason and "s1" in plan.reason


def test_batched_seeds_give_the_plan_of_sequential_seeds(robot: Robot) -> None:
    scene = easy_scene()
    few = dataclasses.replace(FAST, seeds=4, trajectory_seeds=2)  # a batch, one at a time: 4 x
    batched = plan_grasp(robot, scene, "b1", config=few)
    sequential = plan_grasp(robot, scene, "b1", config=dataclasses.replace(few, batched=False))
    assert batched.ok and sequential.ok
    assert batched.seed == sequential.seed
    assert torch.allclose(batched.trajectory, sequential.trajectory, atol=1e-4)
    assert torch.allclose(batched.grasp_q, sequential.grasp_q, atol=1e-4)
    assert batched.costs["total"] == pytest.approx(sequential.costs["total"], rel=1e-3, abs=1e-6)


def test_a_failed_validation_is_never_a_success(
    robot: Robot, monkeypatch: pytest.MonkeyPatch
) -> None:
    original = TrajectoryValidator.validate

    def strict(self: TrajectoryValidator, trajectory: torch.Tensor, **kw: object):
        v = original(self, trajectory, **kw)
        return dataclasses.replace(v, ok=False, limit_violations=1)

    monkeypatch.setattr(TrajectoryValidator, "validate", strict)
    plan = plan_pick_place(robot, easy_scene(), "b1", easy_target(), config=FAST)
    assert not plan.success and "fails validation" in plan.reason


def test_budgets_scale_the_optimisation_and_are_checked() -> None:
    half = PlannerConfig().scaled(0.5)
    assert (half.seeds, half.iterations, half.trajectory_seeds) == (8, 11, 2)
    assert half.trajectory_iterations == 8 and half.budgets == (1.0,)
    assert PlannerConfig(seeds=1).scaled(0.1).seeds == 1  # at least one
    for bad in ((), (0.0, 1.0), (0.5, 1.5)):
        with pytest.raises(ValueError, match="budgets"):
            PlannerConfig(budgets=bad)


def test_a_failed_cheap_attempt_escalates_to_the_whole_budget(
    robot: Robot, monkeypatch: pytest.MonkeyPatch
) -> None:
    import kinematics.planning.pick_place as module

    original, seen = module._plan, []

    def cheap_fails(*args: object) -> MotionPlan:
        config = args[5]
        assert isinstance(config, PlannerConfig)
        seen.append(config.seeds)
        plan = original(*args)
        return dataclasses.replace(plan, success=False) if len(seen) == 1 else plan

    monkeypatch.setattr(module, "_plan", cheap_fails)
    config = dataclasses.replace(FAST, budgets=(0.5, 1.0))
    plan = plan_pick_place(robot, easy_scene(), "b1", easy_target(), config=config)
    assert seen == [4, 8] and plan.success
    seen.clear()
    monkeypatch.setattr(module, "_plan", original)
    cheap = plan_pick_place(robot, easy_scene(), "b1", easy_target(), config=config)
    assert cheap.success and cheap.seconds > 0.0  # the easy query needs no second attempt


def test_bad_arguments(robot: Robot) -> None:
    scene = Scene((SceneObject("t1", Tray((0.3, 0.2, 0.05), 0.01), np.array([0.0, 0.0, 0.025])),))
    with pytest.raises(ValueError, match="tray"):
        plan_grasp(robot, scene, "t1", config=FAST)
    with pytest.raises(KeyError):
        plan_grasp(robot, easy_scene(), "nope", config=FAST)
    with pytest.raises(ValueError, match="q_start"):
        plan_grasp(robot, easy_scene(), "b1", q_start=torch.zeros(3, dtype=F64), config=FAST)
    with pytest.raises(ValueError, match="4 x 4"):
        plan_pick_place(robot, easy_scene(), "b1", np.eye(3), config=FAST)
    with pytest.raises(ValueError, match="waypoints"):
        PlannerConfig(waypoints=2)
    with pytest.raises(ValueError, match="optimizer"):
        PlannerConfig(optimizer="sgd")
    assert robot.dtype == F64  # planning in float32 did not change the caller's robot
