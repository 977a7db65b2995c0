"""Place planning: the transfer of a held object to a target pose and its release.

:func:`plan_place` optimises the arm joints of ``T - 1`` waypoints from the grasp (the hand is
fixed and the object rigidly attached, ``object = palm(q) @ palm_T_object``) with the terms of
:mod:`kinematics.planning.costs`: smoothness, collision of the arm and the hand against the scene
without the object, of the held object's proxy points against the scene (its support may be
touched at the end) and of the arm against the held object, joint limits, the placement
``|x - x*|^2`` and ``|R - R* G|_F^2`` (``G`` a symmetry of the shape chosen per seed; balls have
no orientation cost, cylinders only their axis), a vertical lift after the grasp and a vertical
descent onto the target (both :attr:`~kinematics.planning.PlannerConfig.approach_height`).

The seeds are every equivalent target orientation with several arm guesses, warm-started by
:func:`~kinematics.ik.dls_ik`; the validated release is first polished onto the target by a
float64 Gauss-Newton step. A target pose that overlaps the table or another object fails before
anything is planned.

Shapes: as in :mod:`kinematics.planning` (``B`` seeds, ``T`` waypoints, ``dof`` joints, ``S``
spheres, ``M`` bodies, ``P`` proxy points of the held object).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from kinematics.errors import PlanningError
from kinematics.ik import arm_guesses, dls_ik
from kinematics.optim import limited_threads, run_seeds
from kinematics.planning.config import PlannerConfig
from kinematics.planning.costs import (
    _placement_turns,
    collision_cost,
    limit_cost,
    object_proxies,
    rotation_error,
    smoothness_cost,
    sparse_collision_cost,
)
from kinematics.planning.problem import (
    _IGNORE,
    _check_q,
    _first_occurrence,
    _forward,
    _Kinematics,
    _Layout,
    _pick,
    _robot_as,
    _validator,
)
from kinematics.planning.records import PlaceResult
from kinematics.robot import Robot
from kinematics.sdf import SceneSDF
from scenegen.collision import penetrations
from scenegen.scene import Scene, SceneObject
from scenegen.transforms import quat_from_matrix

__all__ = ["plan_place"]

logger = logging.getLogger(__name__)


class _PlaceProblem:
    """Tensors of one place problem and its costs, in two stages, sliceable by seed.

    Stage ``"final"``: variables ``[a_lift, a_above, a_release]`` (arm joints, ``B x arm``
    each), the transfer being the straight line from ``a_lift`` to ``a_above``. Stage
    ``"trajectory"``: ``[arm waypoints B x (T-1) x arm]``. The hand keeps its grasp.
    """

    def __init__(
        self,
        kin: _Kinematics,
        config: PlannerConfig,
        sdf: SceneSDF,
        held_sdf: SceneSDF,
        held_name: str,
        q0: Tensor,
        palm_T_object: Tensor,
        proxies: tuple[Tensor, Tensor],
        supports: list[int],
        target_pos: Tensor,
        mode: str,
        lift_pos: Tensor,
    ) -> None:
        self.kin, self.config, self.sdf, self.held_sdf = kin, config, sdf, held_sdf
        self.held_name = held_name
        self.q0, self.pto = q0, palm_T_object
        self.pts, self.pts_r = proxies
        self.target_pos, self.mode, self.lift_pos = target_pos, mode, lift_pos
        dt = q0.dtype
        T, S, M, P = config.waypoints, len(kin.radii), len(sdf), len(self.pts)
        hand, arm_s = kin.hand, ~kin.hand
        self.arm_spheres = arm_s
        n_arm = int(arm_s.sum())

        def layout(
            C: int,
            start: int | None,
            first_mid: int | None,
            release: int,
            last_mid: int | None,
            lift: int,
            above: int,
        ) -> _Layout:
            mg = torch.full((C, S, M), config.margin, dtype=dt)
            mh = torch.full((C, P, M), config.margin, dtype=dt)
            ma = torch.full((C, n_arm, 1), config.margin, dtype=dt)
            for c in (first_mid, release, last_mid):
                if c is not None:
                    mg[c, hand] = config.contact_margin
                    mh[c] = config.contact_margin
            for m in supports:
                mh[release, :, m] = _IGNORE
            if start is not None:
                mg[start], mh[start], ma[start] = _IGNORE, _IGNORE, _IGNORE
            return _Layout(
                pre=release, back=above, lift=lift, margins=mg, held_margins=mh, arm_margins=ma
            )

        self.final = layout(3, None, None, 2, None, 0, 1)
        self.full = layout(2 * T - 1, 0, T, T - 1, 2 * T - 2, 1, T - 2)

    def configurations(self, xs: list[Tensor], stage: str) -> tuple[Tensor, Tensor, _Layout]:
        """Variables -> configurations ``B x C x dof``, smoothness ``B`` and their layout."""
        q0 = self.q0
        if stage == "final":
            lift, above, release = xs
            arm = torch.stack([lift, above, release], 1)
            a0 = q0[: self.kin.arm]
            steps = self.config.waypoints - 3
            smooth = (
                (lift - a0).square().sum(-1)
                + (above - lift).square().sum(-1) / steps
                + (release - above).square().sum(-1)
            )
            return self._with_hand(arm), smooth, self.final
        q = self.trajectory(xs[0])
        mid = 0.5 * (q[:, 1:] + q[:, :-1])
        return torch.cat([q, mid], 1), smoothness_cost(q), self.full

    def _with_hand(self, arm: Tensor) -> Tensor:
        hand = self.q0[self.kin.arm :].expand(*arm.shape[:-1], -1)
        return torch.cat([arm, hand], -1)

    def trajectory(self, arm: Tensor) -> Tensor:
        """Arm waypoints ``B x (T-1) x arm`` -> full trajectory ``B x T x dof``."""
        B = arm.shape[0]
        return torch.cat([self.q0.expand(B, 1, -1), self._with_hand(arm)], 1)

    def cost_fn(
        self, stage: str, target_rot: Tensor
    ) -> Callable[[Tensor], Callable[[list[Tensor]], Tensor]]:
        def make(idx: Tensor) -> Callable[[list[Tensor]], Tensor]:
            rot = target_rot[idx]
            return lambda xs: self.terms(xs, stage, rot)[0]

        return make

    def terms(
        self, xs: list[Tensor], stage: str, target_rot: Tensor
    ) -> tuple[Tensor, dict[str, Tensor]]:
        """Total cost ``B`` and the unweighted terms (each ``B``)."""
        cfg, kin, w = self.config, self.kin, self.config.weights
        allq, smooth, lay = self.configurations(xs, stage)
        B, C = allq.shape[:2]
        centres, _, palm = _forward(kin, allq)
        obj = palm.reshape(B * C, 4, 4) @ self.pto  # (B C) x 4 x 4
        held = (obj[:, None, :3, :3] * self.pts[None, :, None, :]).sum(-1) + obj[:, None, :3, 3]
        held = held.reshape(B, C, -1, 3)
        held_sdf = self.held_sdf.with_pose(self.held_name, obj)
        arm_c = centres[:, :, self.arm_spheres].reshape(B * C, -1, 3)
        da = held_sdf(arm_c).reshape(B, C, -1, 1) - kin.radii[self.arm_spheres][:, None]
        obj = obj.reshape(B, C, 4, 4)
        t = {"smooth": smooth}
        if lay.held_margins is None or lay.arm_margins is None:
            raise PlanningError("place costs: the layout has no margins for the held object")
        t["collision"] = (
            sparse_collision_cost(self.sdf, centres, kin.radii, lay.margins)
            + sparse_collision_cost(self.sdf, held, self.pts_r, lay.held_margins)
            + collision_cost(da, lay.arm_margins)
        )
        t["self_collision"] = kin.self_collision(centres, cfg.self_margin)
        arm = kin.arm
        t["limits"] = limit_cost(
            allq[:, :, :arm], kin.lower[:arm], kin.upper[:arm], cfg.limit_margin
        )
        end = obj[:, lay.pre]
        t["place_position"] = (end[:, :3, 3] - self.target_pos).square().sum(-1)
        if self.mode == "free":
            t["place_rotation"] = torch.zeros(B, dtype=allq.dtype)
        elif self.mode == "axis":
            t["place_rotation"] = (end[:, :3, 2] - target_rot[:, :, 2]).square().sum(-1)
        else:
            t["place_rotation"] = (end[:, :3, :3] - target_rot).square().sum((-1, -2))
        up = torch.tensor([0.0, 0.0, cfg.approach_height], dtype=allq.dtype)
        above = obj[:, lay.back]
        t["approach"] = (
            (obj[:, lay.lift, :3, 3] - self.lift_pos).square().sum(-1)
            + (above[:, :3, 3] - (self.target_pos + up)).square().sum(-1)
            + 0.01 * (above[:, :3, :3] - end[:, :3, :3]).square().sum((-1, -2))
        )
        total = sum(getattr(w, k) * v for k, v in t.items())
        return total, t


def _target_rotations(obj: SceneObject, target: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """Equivalent target orientations of the object (symmetries, free yaws)."""
    mode, syms = _placement_turns(obj)
    base = [target[:3, :3] @ g for g in syms]
    if mode == "full":
        return base
    out = []
    yaws = 6 if mode == "free" or abs(target[2, 2]) > 0.7 else 1
    for k in range(yaws):
        a = 2 * math.pi * k / yaws
        rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
        out.extend(rz @ r for r in base)
    return out


def _supports(sdf: SceneSDF, pts: Tensor, radii: Tensor, pose: NDArray[np.float64]) -> list[int]:
    """Bodies that the held object touches (within 1 cm) at its target pose."""
    p = torch.as_tensor(pose, dtype=sdf.dtype)
    world = pts.to(sdf.dtype) @ p[:3, :3].T + p[:3, 3]
    d = sdf(world) - radii.to(sdf.dtype)[:, None]  # P x M
    return [int(m) for m in torch.nonzero(d.amin(0) < 0.01).flatten()]


def _refine_place(
    robot64: Robot,
    q: Tensor,
    pto: NDArray[np.float64],
    target: NDArray[np.float64],
    mode: str,
    iterations: int = 8,
) -> Tensor:
    """Gauss-Newton polish (float64) of the release configuration onto the target pose.

    What the shape leaves free stays as optimised: a ball keeps its orientation, a cylinder its
    turn about its axis (the target orientation is replaced by the nearest equivalent one).
    """
    rows = torch.ones(1, 6, dtype=torch.float64)
    tgt = torch.as_tensor(target, dtype=torch.float64)[None].clone()
    off = torch.as_tensor(pto, dtype=torch.float64)[None]
    cur = (robot64.palm_pose(q) @ off[0])[:3, :3]
    if mode == "free":
        tgt[0, :3, :3] = cur
    elif mode == "axis":  # rotate the current orientation onto the target axis
        u, v = cur[:, 2], tgt[0, :3, 2]
        if float(u @ v) < 0:
            v = -v
        tgt[0, :3, :3] = _align(u, v) @ cur
    out, _ = dls_ik(robot64, q[None], tgt, off, rows, iterations, damping=1e-4, max_step=0.05)
    return out[0]


def _align(u: Tensor, v: Tensor) -> Tensor:
    """Smallest rotation taking unit vector ``u`` to unit vector ``v``, ``3 x 3``."""
    c = float(u @ v)
    k = torch.linalg.cross(u, v)
    s = float(k.norm())
    if s < 1e-12:
        return torch.eye(3, dtype=u.dtype)
    k = k / s
    kx = torch.tensor([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]], dtype=u.dtype)
    return torch.eye(3, dtype=u.dtype) + s * kx + (1 - c) * kx @ kx


def _target_clash(scene: Scene, obj: str, target_pose: NDArray[np.float64]) -> str:
    """Why the target pose is not free, or ``""``.

    It is not free where the object would overlap the table or another object by more than the
    contact tolerance.
    """
    held = scene[obj]
    placed = held.moved(target_pose[:3, 3].copy(), quat_from_matrix(target_pose[:3, :3]))
    others = tuple(o for o in scene.objects if o.name != obj)
    clash = [p for p in penetrations(scene.replace(objects=(*others, placed))) if obj in (p.a, p.b)]
    return f"target pose of {obj} is not free: {clash[0]}" if clash else ""


def plan_place(
    robot: Robot,
    scene: Scene,
    obj: str,
    grasp_q: Tensor,
    palm_T_object: NDArray[np.float64],
    target_pose: NDArray[np.float64],
    config: PlannerConfig | None = None,
) -> PlaceResult:
    """Plan the transfer of a held object from its grasp to a target pose and its release.

    Args:
        robot: The robot.
        scene: The scene, with the object still at its place before the grasp.
        obj: Name of the held object.
        grasp_q: The grasp configuration, ``dof`` (the start of the trajectory).
        palm_T_object: Object pose in the palm frame, ``4 x 4``.
        target_pose: World pose of the object's frame after placing, ``4 x 4``.
        config: Planner settings.

    Returns:
        The best validated placement, or the best failed one (``ok`` false, with a reason).
    """
    config = config or PlannerConfig()
    with limited_threads(config.threads):
        return _plan_place(robot, scene, obj, grasp_q, palm_T_object, target_pose, config)


def _plan_place(
    robot: Robot,
    scene: Scene,
    obj: str,
    grasp_q: Tensor,
    palm_T_object: NDArray[np.float64],
    target_pose: NDArray[np.float64],
    config: PlannerConfig,
) -> PlaceResult:
    t0 = time.perf_counter()
    held = scene[obj]
    target_pose = np.asarray(target_pose, dtype=np.float64)
    pto = np.asarray(palm_T_object, dtype=np.float64)
    if target_pose.shape != (4, 4) or pto.shape != (4, 4):
        raise ValueError("plan_place: target_pose and palm_T_object must be 4 x 4")
    robot64 = _robot_as(robot, torch.float64)
    q0_64 = torch.clamp(_check_q(robot, grasp_q, "grasp_q"), robot64.lower, robot64.upper)
    dt = config.dtype
    kin = _Kinematics(_robot_as(robot, dt))
    rest = Scene(tuple(o for o in scene.objects if o.name != obj), table=scene.table)

    def failed(reason: str, traj: Tensor | None = None) -> PlaceResult:
        traj = q0_64[None] if traj is None else traj
        return PlaceResult(
            ok=False,
            reason=reason,
            trajectory=traj.to(device=robot.device, dtype=robot.dtype),
            placed_pose=np.full((4, 4), np.nan),
            placement_error=math.inf,
            rotation_error=math.inf,
            costs={},
            seed=-1,
            validation=None,
            seconds=time.perf_counter() - t0,
        )

    clash = _target_clash(scene, obj, target_pose)
    if clash:
        return failed(clash)
    sdf = SceneSDF.from_scene(rest, dtype=dt)
    held_sdf = SceneSDF.from_scene(Scene((held,)), dtype=dt, include_table=False)
    pts, radii = object_proxies(held)
    supports = _supports(sdf, pts, radii, target_pose)
    q0 = q0_64.to(dt)
    arm = kin.arm
    mode, _ = _placement_turns(held)
    rots = _target_rotations(held, target_pose)
    # seeds: each equivalent target orientation x arm guesses, warm-started by IK
    start_pose = robot64.palm_pose(q0_64).numpy() @ pto
    lift = start_pose[:3, 3] + np.array([0.0, 0.0, config.approach_height])
    guesses = arm_guesses(kin.robot, q0, target_pose[:2, 3])
    targets, inits, rot_t = [], [], []
    for r in rots:
        m = np.eye(4)
        m[:3, :3] = r
        m[:3, 3] = target_pose[:3, 3]
        for g in guesses:
            q = g.clone()
            q[arm:] = q0[arm:]
            inits.append(q)
            targets.append(m)
            rot_t.append(r)
    n = len(inits)
    off = torch.as_tensor(pto, dtype=dt).expand(n, 4, 4)
    rows = torch.ones(n, 6, dtype=dt)
    rows[:, 3:] = 0.0 if mode == "free" else 0.2
    tgt = torch.as_tensor(np.stack(targets), dtype=dt)
    q_end, res = dls_ik(kin.robot, torch.stack(inits), tgt, off, rows, config.ik_iterations)
    above = tgt.clone()
    above[:, 2, 3] += config.approach_height
    q_above, _ = dls_ik(kin.robot, q_end, above, off, rows, 8)
    lift_t = torch.as_tensor(start_pose, dtype=dt).clone()
    lift_t[2, 3] += config.approach_height
    q_lift, _ = dls_ik(kin.robot, q0[None], lift_t[None], off[:1], torch.ones(1, 6, dtype=dt), 8)
    order = _pick(torch.argsort(res, stable=True), config.seeds)
    B = config.seeds
    gen = torch.Generator().manual_seed(config.generator + 1)
    noise = 0.03 * torch.randn(B, arm, generator=gen, dtype=dt)
    noise[_first_occurrence(order)] = 0.0
    lo, hi = kin.lower[:arm], kin.upper[:arm]
    xs = [
        q_lift[0, :arm].expand(B, -1).clone(),
        torch.clamp(q_above[order, :arm] + noise, lo, hi),
        torch.clamp(q_end[order, :arm] + noise, lo, hi),
    ]
    target_rot = torch.as_tensor(np.stack(rot_t), dtype=dt)[order]
    problem = _PlaceProblem(
        kin,
        config,
        sdf,
        held_sdf,
        obj,
        q0,
        torch.as_tensor(pto, dtype=dt),
        (pts.to(dt), radii.to(dt)),
        supports,
        torch.as_tensor(target_pose[:3, 3], dtype=dt),
        mode,
        torch.as_tensor(lift, dtype=dt),
    )

    def project(xs: list[Tensor]) -> list[Tensor]:
        return [torch.clamp(x, lo, hi) for x in xs]

    # stage 1: lift, above the target and release, many seeds
    xs, _ = run_seeds(xs, problem.cost_fn("final", target_rot), project, config)
    with torch.no_grad():
        total, _ = problem.terms(xs, "final", target_rot)
    keep = _pick(torch.argsort(total, stable=True), config.trajectory_seeds)
    a_lift, a_above, a_end = (x[keep] for x in xs)
    target_rot = target_rot[keep]
    # stage 2: the whole transfer, from the straight line between lift and above the target
    T = config.waypoints
    s = torch.linspace(0.0, 1.0, T - 2, dtype=dt)[:, None]  # waypoints 1 .. T-2
    arm0 = torch.cat([a_lift[:, None] + s[None] * (a_above - a_lift)[:, None], a_end[:, None]], 1)
    (arm_traj,), _ = run_seeds(
        [arm0],
        problem.cost_fn("trajectory", target_rot),
        project,
        config,
        config.trajectory_iterations,
        config.trajectory_lr,
    )
    with torch.no_grad():
        total, terms = problem.terms([arm_traj], "trajectory", target_rot)
    ranking = torch.argsort(total, stable=True).tolist()
    logger.debug(
        "place of %s optimised in %.3f s, best cost %.4g",
        obj,
        time.perf_counter() - t0,
        float(total.min()),
    )
    validator = _validator(robot64, scene)
    best: PlaceResult | None = None
    for i in ranking[: config.max_validations]:
        traj = problem.trajectory(arm_traj[i : i + 1])[0].double()
        traj = torch.clamp(traj, robot64.lower, robot64.upper)
        traj[0] = q0_64
        traj[-1] = _refine_place(robot64, traj[-1], pto, target_pose, mode)
        with torch.no_grad():
            placed_pose = (robot64.palm_pose(traj[-1]) @ torch.as_tensor(pto)).numpy()
        err = float(np.linalg.norm(placed_pose[:3, 3] - target_pose[:3, 3]))
        rerr = rotation_error(held, placed_pose[:3, :3], target_pose[:3, :3])
        val = validator.validate(traj, held=(obj, pto), substeps=config.substeps)
        costs = {k: float(v[i]) for k, v in terms.items()}
        costs["total"] = float(total[i])
        reason = ""
        if err > config.placement_tolerance:
            reason = f"placement error {1000 * err:.1f} mm (target out of reach?)"
        elif rerr > config.rotation_tolerance:
            reason = f"placement rotation error {math.degrees(rerr):.1f} deg"
        elif not val.ok:
            reason = f"place trajectory fails validation: {val.reason}"
        result = PlaceResult(
            ok=not reason,
            reason=reason,
            trajectory=traj.to(device=robot.device, dtype=robot.dtype),
            placed_pose=placed_pose,
            placement_error=err,
            rotation_error=rerr,
            costs=costs,
            seed=i,
            validation=val,
            seconds=time.perf_counter() - t0,
        )
        if result.ok:
            return result
        best = best or result
        logger.debug("place seed %d: %s", i, reason)
    if best is None:
        raise PlanningError(f"plan_place: no placement candidate was produced for {obj!r}")
    return best
