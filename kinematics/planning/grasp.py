"""Grasp planning: the reach to a pregrasp and the closing of the hand (:func:`plan_grasp`).

Variables: waypoints ``q_1 .. q_{T-1}`` (``q_0`` is the start, by default
:func:`~kinematics.ik.home_configuration`) and the closed hand ``h_c`` (the arm of the grasp is
that of the pregrasp ``q_{T-1}``). With the terms of :mod:`kinematics.planning.costs`, palm pose
``(R, p)`` with approach axis ``a = R e_z`` and fingertips ``f_i``:

- smoothness of the reach, plus ``|h_c - h_{T-1}|^2`` for closing;
- collision at the waypoints and at the midpoints between them, margin
  :attr:`~kinematics.planning.PlannerConfig.margin`; near the object the hand only keeps
  :attr:`~kinematics.planning.PlannerConfig.contact_margin` from its neighbours and may touch
  (not penetrate) the target; fingertips at the closed grasp are left to the fingertip term, and
  the other hand proxies may overlap the target there by
  :attr:`~kinematics.planning.PlannerConfig.grasp_penetration`;
- joint limits;
- wrist-to-object pose ``(1 - a . a*) + |(g - p) - ((g - p) . a) a|^2``: the approach axis near the
  seed's approach ``a*`` (top-down, or tilted where the object is far from or near the robot) and
  pointing through the grasp centre ``g`` of the object;
- fingertip-to-surface ``sum_i (phi_o(f_i) - r_tip - gap)^2`` with the target object's SDF
  ``phi_o``; ``gap`` is :attr:`~kinematics.planning.PlannerConfig.pregrasp_gap` at the pregrasp
  and :attr:`~kinematics.planning.PlannerConfig.grasp_gap` for the closed hand;
- opposedness of the fingertip normals at the pregrasp and the closed hand;
- support clearance: at the grasp the hand stays ``contact_margin`` above the plane of the
  object's bottom, so the object can be set down on a flat support;
- approach: ``q_{T-2}`` is the pregrasp backed off by
  :attr:`~kinematics.planning.PlannerConfig.approach_height` along ``-a``, with the same hand and
  approach axis.

The seeds: grasp frames chosen by the object's shape (closing axes, both sides, three tilts;
with a placement hint from :func:`~kinematics.planning.plan_pick_place`, first the approaches
that suit the placement), each with the hand shape that spans the object (a table of hand
joints per fingertip span, computed once per robot) and several arm guesses, warm-started by
:func:`~kinematics.ik.dls_ik`.

Shapes: as in :mod:`kinematics.planning` (``B`` seeds, ``T`` waypoints, ``dof`` joints, ``S``
spheres, ``F`` fingertips, ``M`` bodies).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
import weakref
from collections.abc import Callable, Iterator, Sequence

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from kinematics.errors import PlanningError
from kinematics.ik import arm_guesses, dls_ik, home_configuration
from kinematics.optim import limited_threads, run_seeds
from kinematics.planning.config import PlannerConfig
from kinematics.planning.costs import (
    limit_cost,
    opposedness_cost,
    smoothness_cost,
    sparse_collision_cost,
    surface_normals,
)
from kinematics.planning.hint import PlaceHint, horizontal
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
from kinematics.planning.records import GraspResult
from kinematics.robot import Robot
from kinematics.sdf import SceneSDF
from kinematics.validate import TrajectoryValidator
from scenegen.poses import pose_matrix
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball, Cylinder, Tray

__all__ = ["plan_grasp"]

logger = logging.getLogger(__name__)


@dataclasses.dataclass
class _GraspFrame:
    """A grasp of the object: approach axis, closing axis (palm x), grasp centre, width.

    ``preferred``: its approach suits the placement that follows.
    """

    approach: NDArray[np.float64]
    closing: NDArray[np.float64]
    centre: NDArray[np.float64]
    width: float
    preferred: bool = False


def _grasp_frames(
    obj: SceneObject,
    base_xy: NDArray[np.float64],
    config: PlannerConfig,
    tip_radius: float,
    extra: Sequence[NDArray[np.float64]] = (),
    hint: PlaceHint | None = None,
) -> list[_GraspFrame]:
    """Candidate grasps chosen by the object's shape: closing axes, both sides, three tilts.

    ``extra`` approach directions (those suiting the placement that follows) come first; with
    a ``hint``, their grasp centre is :meth:`PlaceHint.grasp_centre`.
    """
    s = obj.shape
    out_dir = horizontal(np.append(obj.position[:2] - base_xy, 0.0))
    if out_dir is None:
        out_dir = np.array([0.0, 1.0, 0.0])
    perp = np.array([-out_dir[1], out_dir[0], 0.0])
    axes: list[tuple[NDArray[np.float64], float]] = []
    r = obj.rotation
    if isinstance(s, Ball):
        axes = [(perp, 2 * s.radius), (out_dir, 2 * s.radius)]
    elif isinstance(s, Cylinder):
        u = r[:, 2]
        if abs(u[2]) > 0.7:  # standing: any horizontal closing axis
            axes = [(perp, 2 * s.radius), (out_dir, 2 * s.radius)]
        else:
            h = horizontal(np.cross(u, [0.0, 0.0, 1.0]))
            if h is not None:
                axes = [(h, 2 * s.radius)]
    else:
        half = s.half_extents()
        up = int(np.argmax(np.abs(r[2])))
        for k in range(3):
            if k == up:
                continue
            h = horizontal(r[:, k])
            if h is not None:
                axes.append((h, float(2 * half[k])))
    fits = [(c, w) for c, w in axes if w <= config.max_grasp_width]
    if not fits and axes:
        fits = [min(axes, key=lambda cw: cw[1])]
    bottom, top = obj.bottom_z(), obj.top_z()
    if isinstance(s, Ball):
        z = float(obj.position[2])
    else:
        z = max(top - min(0.5 * (top - bottom), 0.03), bottom + tip_radius + 0.01)
        z = min(z, top - 0.005)
    centre = np.array([obj.position[0], obj.position[1], z])
    preferred_centre = centre if hint is None else hint.grasp_centre(obj, centre, tip_radius)
    dist = float(np.linalg.norm(obj.position[:2] - base_xy))
    tilts = [0.0, config.tilt if dist > 0.45 else -config.tilt]
    if 0.3 < dist < 0.8:
        tilts.append(-tilts[1])
    approaches = [np.asarray(a, dtype=np.float64) for a in extra]
    approaches += [np.array([0.0, 0.0, -math.cos(t)]) + out_dir * math.sin(t) for t in tilts]
    frames = []
    for k, a in enumerate(approaches):
        for c, w in fits:
            for sign in (1.0, -1.0):
                cc = sign * c - (sign * c @ a) * a
                n = float(np.linalg.norm(cc))
                if n > 0.3:  # a closing axis across the approach
                    mine = k < len(extra)
                    c0 = preferred_centre if mine else centre
                    frames.append(_GraspFrame(a, cc / n, c0, w, mine))
    return frames


_HAND_TABLES: weakref.WeakKeyDictionary[Robot, tuple[Tensor, Tensor, Tensor]] = (
    weakref.WeakKeyDictionary()
)
_SPAN_STEP = 0.0025
_SPAN_MAX = 0.16


def _hand_table(robot: Robot) -> tuple[Tensor, Tensor, Tensor]:
    """Hand shapes that open the fingertips to span given widths along the palm x axis.

    Computed once per robot by batched damped least squares on the hand joints: fingertip
    ``i`` goes to palm-frame ``x = x_c +- span / 2 +- r_i``, on its own side of ``x_c`` (the
    middle of the fingertips at the zero hand configuration).

    Returns:
        ``(spans K, hand joints K x hand_dof, grasp points K x 3)``: the grasp point is in the
        palm frame, midway between the fingertips at their mean depth.
    """
    if robot in _HAND_TABLES:
        return _HAND_TABLES[robot]
    dt, arm = robot.dtype, robot.arm_dof
    spans = torch.arange(0.0, _SPAN_MAX + 1e-9, _SPAN_STEP, dtype=dt)
    K = len(spans)
    q = torch.clamp(torch.zeros(K, robot.dof, dtype=dt), robot.lower, robot.upper)

    def palm_tips(q: Tensor) -> tuple[Tensor, Tensor]:
        palm = robot.palm_pose(q)
        tips = robot.fingertips(q)  # K x F x 3
        local = ((tips - palm[:, None, :3, 3])[..., None] * palm[:, None, :3, :3]).sum(-2)
        return local, palm

    tips0, _ = palm_tips(q)
    xc = 0.5 * (tips0[0, :, 0].max() + tips0[0, :, 0].min())
    side = torch.where(tips0[0, :, 0] >= xc, 1.0, -1.0).to(dt)  # F
    want = xc + side * (0.5 * spans[:, None] + robot.fingertip_radii)  # K x F
    eye = torch.eye(len(side), dtype=dt)
    for _ in range(25):
        cur, palm = palm_tips(q)
        err = want - cur[..., 0]  # K x F
        rows = [
            (palm[:, :3, 0, None] * robot.jacobian(q, name)[:, :3, arm:]).sum(1)
            for name in robot.fingertip_names
        ]
        jx = torch.stack(rows, 1)  # K x F x hand_dof: palm-frame x velocity of each tip
        lhs = jx @ jx.transpose(1, 2) + 1e-4 * eye
        step = (jx.transpose(1, 2) @ torch.linalg.solve(lhs, err[..., None]))[..., 0]
        q = q.clone()
        q[:, arm:] = torch.clamp(q[:, arm:] + step, robot.lower[arm:], robot.upper[arm:])
    tips, _ = palm_tips(q)
    point = torch.stack([xc.expand(K), torch.zeros(K, dtype=dt), tips[..., 2].mean(-1)], -1)
    out = (spans, q[:, arm:].clone(), point)
    _HAND_TABLES[robot] = out
    return out


def _hand_shape(robot: Robot, span: float) -> tuple[Tensor, NDArray[np.float64]]:
    """Hand joints (``hand_dof``) and palm-frame grasp point (``3``) for a fingertip span."""
    spans, hands, points = _hand_table(robot)
    x = min(max(span, 0.0), _SPAN_MAX) / _SPAN_STEP
    i = min(int(x), len(spans) - 2)
    f = x - i
    hand = (1 - f) * hands[i] + f * hands[i + 1]
    point = (1 - f) * points[i] + f * points[i + 1]
    return hand, point.double().numpy()


def _frame_target(frame: _GraspFrame, point: NDArray[np.float64]) -> NDArray[np.float64]:
    """Palm pose with x = closing axis, z = approach, the palm-frame ``point`` on the centre."""
    rot = np.column_stack([frame.closing, np.cross(frame.approach, frame.closing), frame.approach])
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = frame.centre - rot @ point
    return m


class _GraspProblem:
    """Tensors of one grasp problem and its costs, in two stages, sliceable by seed.

    Stage ``"final"``: variables ``[q_back, q_pre, h_closed]`` (``B x dof``, ``B x dof``,
    ``B x hand_dof``), the reach being the straight line from the start to ``q_back``. Stage
    ``"trajectory"``: ``[waypoints B x (T-1) x dof, h_closed]``.
    """

    def __init__(
        self,
        kin: _Kinematics,
        config: PlannerConfig,
        sdf: SceneSDF,
        obj_sdf: SceneSDF,
        target: int,
        q0: Tensor,
        bottom: float,
    ) -> None:
        self.kin, self.config, self.sdf, self.obj_sdf = kin, config, sdf, obj_sdf
        self.q0, self.bottom = q0, bottom
        dt = q0.dtype
        T, S, M = config.waypoints, len(kin.radii), len(sdf)
        hand, tips = kin.hand, kin.tip_sphere

        def near(mg: Tensor, c: int) -> None:  # the hand at the object
            mg[c, hand] = config.contact_margin
            mg[c, hand, target] = 0.0

        fin = torch.full((3, S, M), config.margin, dtype=dt)  # back, pre, closed
        near(fin, 1)
        near(fin, 2)
        fin[2, hand, target] = -config.grasp_penetration
        fin[2, tips, target] = _IGNORE
        self.final = _Layout(pre=1, back=0, closed=2, margins=fin)
        C = 2 * T  # waypoints 0..T-1, midpoints T..2T-2, closed hand 2T-1
        mg = torch.full((C, S, M), config.margin, dtype=dt)
        mg[0] = _IGNORE  # the fixed start
        mg[T, hand] = config.contact_margin  # leaving the start
        for c in (T - 1, 2 * T - 2, 2 * T - 1):  # pregrasp, last midpoint, closed
            near(mg, c)
        mg[2 * T - 1, hand, target] = -config.grasp_penetration
        mg[2 * T - 1, tips, target] = _IGNORE
        self.full = _Layout(pre=T - 1, back=T - 2, closed=2 * T - 1, margins=mg)
        self.depart: tuple[Tensor, Tensor] | None = None  # set by _departure
        point = _hand_table(kin.robot)[2][0]
        self.axis_offset = torch.stack([point[0], point[1], point.new_zeros(())]).to(dt)
        w = config.opposition_weights
        F = len(kin.tip_links)
        self.opp_w = (
            torch.tensor(w, dtype=dt) if w is not None and len(w) == F else torch.ones(F, dtype=dt)
        )

    def configurations(self, xs: list[Tensor], stage: str) -> tuple[Tensor, Tensor, _Layout]:
        """Variables -> configurations ``B x C x dof``, smoothness ``B`` and their layout."""
        arm = self.kin.arm
        if stage == "final":
            back, pre, closed = xs
            qc = torch.cat([pre[:, :arm], closed], -1)
            allq = torch.stack([back, pre, qc], 1)
            steps = self.config.waypoints - 2
            smooth = (
                (back - self.q0).square().sum(-1) / steps
                + (pre - back).square().sum(-1)
                + (closed - pre[:, arm:]).square().sum(-1)
            )
            return allq, smooth, self.final
        traj, closed = xs
        B = traj.shape[0]
        q = torch.cat([self.q0.expand(B, 1, -1), traj], 1)  # B x T x dof
        mid = 0.5 * (q[:, 1:] + q[:, :-1])
        qc = torch.cat([traj[:, -1, :arm], closed], -1)[:, None]
        smooth = smoothness_cost(q) + (closed - traj[:, -1, arm:]).square().sum(-1)
        return torch.cat([q, mid, qc], 1), smooth, self.full

    def cost_fn(
        self, stage: str, approach: Tensor, centre: Tensor
    ) -> Callable[[Tensor], Callable[[list[Tensor]], Tensor]]:
        def make(idx: Tensor) -> Callable[[list[Tensor]], Tensor]:
            a, c = approach[idx], centre[idx]
            return lambda xs: self.terms(xs, stage, a, c)[0]

        return make

    def terms(
        self, xs: list[Tensor], stage: str, approach: Tensor, centre: Tensor
    ) -> tuple[Tensor, dict[str, Tensor]]:
        """Total cost ``B`` and the unweighted terms (each ``B``)."""
        cfg, kin, w = self.config, self.kin, self.config.weights
        allq, smooth, lay = self.configurations(xs, stage)
        centres, tips, palm = _forward(kin, allq)
        t = {"smooth": smooth}
        t["collision"] = sparse_collision_cost(self.sdf, centres, kin.radii, lay.margins)
        t["self_collision"] = kin.self_collision(centres, cfg.self_margin)
        t["limits"] = limit_cost(allq[:, 1:], kin.lower, kin.upper, cfg.limit_margin)
        pre, cl = lay.pre, lay.closed
        a = palm[:, pre, :3, 2]
        p = palm[:, pre, :3, 3]
        t["approach_axis"] = 1.0 - (a * approach).sum(-1)
        # the axis through the middle of the fingertips (palm-frame offset ``axis_offset``)
        v = centre - p - (palm[:, pre, :3, :3] * self.axis_offset).sum(-1)
        t["centre"] = (v - (v * a).sum(-1, keepdim=True) * a).square().sum(-1)
        ft = tips[:, [pre, cl]]  # B x 2 x F x 3
        phi, n = surface_normals(lambda x: self.obj_sdf(x)[..., 0], ft)
        gaps = torch.tensor([cfg.pregrasp_gap, cfg.grasp_gap], dtype=phi.dtype)
        t["fingertip"] = (phi - kin.tip_radii - gaps[:, None]).square().sum((-1, -2))
        t["opposedness"] = opposedness_cost(n, self.opp_w)
        hz = centres[:, [pre, cl]][..., kin.hand, 2] - kin.radii[kin.hand]
        t["support"] = torch.relu(self.bottom + cfg.contact_margin - hz).square().sum((-1, -2))
        back = p - cfg.approach_height * a
        t["approach"] = (
            (palm[:, lay.back, :3, 3] - back).square().sum(-1)
            + 0.01 * (1.0 - (palm[:, lay.back, :3, 2] * a).sum(-1))
            + 0.01 * (allq[:, lay.back, kin.arm :] - allq[:, pre, kin.arm :]).square().sum(-1)
        )
        if stage == "trajectory" and self.depart is not None:  # leave the start backwards
            pos, hand = self.depart
            t["approach"] = t["approach"] + (
                (palm[:, 1, :3, 3] - pos).square().sum(-1)
                + 0.01 * (allq[:, 1, kin.arm :] - hand).square().sum(-1)
            )
        total = sum(getattr(w, k) * v for k, v in t.items())
        return total, t


def _departure(
    kin: _Kinematics, problem: _GraspProblem, sdf: SceneSDF, q0: Tensor, config: PlannerConfig
) -> Tensor | None:
    """Where the reach goes first when the hand starts next to an object.

    That is the case after a release: the palm backs off along its approach axis by
    ``approach_height`` and the fingers open by twice ``pregrasp_gap``. Sets the departure
    terms of ``problem`` and returns the configuration (``dof``), or ``None`` when the start
    is clear of everything by ``config.margin``.
    """
    with torch.no_grad():
        centres, tips, palm = kin(q0[None])
        d = sdf(centres) - kin.radii[:, None]  # 1 x S x M
    if float(d[0, kin.hand].min()) >= config.margin:
        problem.depart = None
        return None
    robot, arm = kin.robot, kin.arm
    local = ((tips[0] - palm[0, :3, 3])[..., None] * palm[0, :3, :3]).sum(-2)  # F x 3
    span = float(local[:, 0].max() - local[:, 0].min()) - 2 * float(kin.tip_radii.max())
    hand, _ = _hand_shape(robot, span + 2 * config.pregrasp_gap)
    target = palm.clone()
    target[0, :3, 3] -= config.approach_height * palm[0, :3, 2]
    q = q0.clone()
    q[arm:] = torch.maximum(torch.minimum(hand, kin.upper[arm:]), kin.lower[arm:])
    eye = torch.eye(4, dtype=q0.dtype)[None]
    q_dep, _ = dls_ik(robot, q[None], target, eye, torch.ones(1, 6, dtype=q0.dtype), 10)
    problem.depart = (target[0, :3, 3], q_dep[0, arm:])
    logger.debug("the hand starts next to an object: departing along the approach axis first")
    return q_dep[0]


def _grasp_seeds(
    kin: _Kinematics,
    obj: SceneObject,
    q_start: Tensor,
    config: PlannerConfig,
    hint: PlaceHint | None = None,
) -> tuple[list[Tensor], Tensor, Tensor]:
    """IK-warm-started seeds of the first grasp stage.

    With a placement ``hint``, half of the seeds (where there are enough) come from the grasp
    frames whose approach suits the placement.

    Returns:
        ``[q_back, q_pre, h_closed]`` (each with ``B`` rows), approach axes ``B x 3`` and grasp
        centres ``B x 3``.
    """
    robot = kin.robot
    dt = robot.dtype
    base = robot.base_pose[:2, 3].double().cpu().numpy()
    extra = hint.source_approaches(obj) if hint is not None else []
    frames = _grasp_frames(obj, base, config, float(kin.tip_radii.max()), extra, hint)
    n_extra = sum(f.preferred for f in frames)
    guesses = arm_guesses(robot, q_start, obj.position[:2])  # K x dof
    targets, backs, inits, closes, appr, cent = [], [], [], [], [], []
    for f in frames:
        open_hand, point = _hand_shape(robot, f.width + 2 * config.pregrasp_gap)
        closed_hand, _ = _hand_shape(robot, f.width + 2 * config.grasp_gap)
        tgt = _frame_target(f, point)
        back = tgt.copy()
        back[:3, 3] -= config.approach_height * f.approach
        for g in guesses:
            q = g.clone()
            q[kin.arm :] = open_hand
            inits.append(q)
            targets.append(tgt)
            backs.append(back)
            closes.append(closed_hand)
            appr.append(f.approach)
            cent.append(f.centre)
    n = len(inits)
    eye = torch.eye(4, dtype=dt).expand(n, 4, 4)
    rows = torch.ones(n, 6, dtype=dt)
    rows[:, 3:] = 0.2
    tgt_t = torch.as_tensor(np.stack(targets), dtype=dt)
    q_pre, res = dls_ik(robot, torch.stack(inits), tgt_t, eye, rows, config.ik_iterations)
    q_back, _ = dls_ik(robot, q_pre, torch.as_tensor(np.stack(backs), dtype=dt), eye, rows, 8)
    ranked = torch.argsort(res, stable=True)
    if n_extra:  # the frames suiting the placement come first in the pool
        first = n_extra * len(guesses)
        mine = ranked[ranked < first][: config.seeds // 2]
        rest = ranked[~torch.isin(ranked, mine)]
        ranked = torch.cat([mine, rest])
    order = _pick(ranked, config.seeds)
    gen = torch.Generator().manual_seed(config.generator)
    noise = 0.03 * torch.randn(config.seeds, kin.dof, generator=gen, dtype=dt)
    noise[_first_occurrence(order)] = 0.0  # repeated pool entries are perturbed
    lo, hi = kin.lower, kin.upper
    xs = [
        torch.clamp(q_back[order] + noise, lo, hi),
        torch.clamp(q_pre[order] + noise, lo, hi),
        torch.stack(closes)[order],
    ]
    approach = torch.as_tensor(np.stack(appr), dtype=dt)[order]
    centre = torch.as_tensor(np.stack(cent), dtype=dt)[order]
    logger.debug(
        "grasp of %s: %d frames x %d arm guesses, IK residual best %.4f, worst seed %.4f",
        obj.name,
        len(frames),
        len(guesses),
        float(res[order[0]]),
        float(res[order].max()),
    )
    return xs, approach, centre


def _grasp_candidates(
    robot: Robot,
    scene: Scene,
    obj: str,
    q_start: Tensor | None,
    config: PlannerConfig,
    hint: PlaceHint | None = None,
) -> Iterator[GraspResult]:
    """Optimise the grasp seeds and yield validated results, best first.

    Seeds are ranked by their cost plus, with a placement ``hint``,
    ``config.place_hint_weight`` times :meth:`PlaceHint.penalty`. Yields failed results too
    (``ok`` false), at most ``config.max_validations`` in all.
    """
    t0 = time.perf_counter()
    target = scene[obj]
    if isinstance(target.shape, Tray):
        raise ValueError(f"plan_grasp: {obj!r} is a tray, which the hand cannot grasp")
    robot64 = _robot_as(robot, torch.float64)
    kin = _Kinematics(_robot_as(robot, config.dtype))
    dt, arm, T = config.dtype, kin.arm, config.waypoints
    q_start64 = home_configuration(robot64) if q_start is None else _check_q(robot, q_start)
    q_start64 = torch.clamp(q_start64, robot64.lower, robot64.upper)
    q0 = q_start64.to(dt)
    sdf = SceneSDF.from_scene(scene, dtype=dt)
    obj_sdf = SceneSDF.from_scene(Scene((target,)), dtype=dt, include_table=False)
    problem = _GraspProblem(kin, config, sdf, obj_sdf, sdf.index(obj), q0, target.bottom_z())
    lo, hi = kin.lower, kin.upper

    def project(xs: list[Tensor]) -> list[Tensor]:
        out = [torch.clamp(x, lo, hi) for x in xs[:-1]]
        return [*out, torch.clamp(xs[-1], lo[arm:], hi[arm:])]

    # stage 1: the pregrasp, the approach start and the closed hand, many seeds
    xs, approach, centre = _grasp_seeds(kin, target, q0, config, hint)

    def score(pre: Tensor, total: Tensor) -> Tensor:
        if hint is None:
            return total
        with torch.no_grad():
            palm = kin(pre)[2]
        return total + config.place_hint_weight * hint.penalty(target, palm[:, :3, 2])

    xs, _ = run_seeds(xs, problem.cost_fn("final", approach, centre), project, config)
    with torch.no_grad():
        total, _ = problem.terms(xs, "final", approach, centre)
    keep = _pick(torch.argsort(score(xs[1], total), stable=True), config.trajectory_seeds)
    back, pre, closed = (x[keep] for x in xs)
    approach, centre = approach[keep], centre[keep]
    # stage 2: the whole reach, the straight line to the approach start as the initial guess
    # (after a departure from the start when the hand starts next to an object)
    q_dep = _departure(kin, problem, sdf, q0, config)
    if q_dep is None:
        s = torch.linspace(0.0, 1.0, T - 1, dtype=dt)[1:, None]  # waypoints 1 .. T-2
        traj = torch.cat([q0 + s[None] * (back - q0)[:, None], pre[:, None]], 1)
    else:
        s = torch.linspace(0.0, 1.0, T - 2, dtype=dt)[1:, None]  # waypoints 2 .. T-2
        line = q_dep + s[None] * (back - q_dep)[:, None]
        traj = torch.cat([q_dep.expand(len(keep), 1, -1), line, pre[:, None]], 1)
    xs, _ = run_seeds(
        [traj, closed],
        problem.cost_fn("trajectory", approach, centre),
        project,
        config,
        config.trajectory_iterations,
        config.trajectory_lr,
    )
    traj, closed = xs
    with torch.no_grad():
        total, terms = problem.terms(xs, "trajectory", approach, centre)
    order = torch.argsort(score(traj[:, -1], total), stable=True).tolist()
    validator = _validator(robot64, scene)
    obj_pose = pose_matrix(target)
    tip_sdf = SceneSDF.from_scene(Scene((target,)), include_table=False)
    logger.debug(
        "grasp of %s optimised in %.3f s, best cost %.4g",
        obj,
        time.perf_counter() - t0,
        float(total.min()),
    )
    for rank, i in enumerate(order[: config.max_validations]):
        q_traj = torch.cat([q_start64[None], traj[i].double()], 0)
        q_traj = torch.clamp(q_traj, robot64.lower, robot64.upper)
        q_traj[0] = q_start64
        grasp_q = torch.cat([q_traj[-1, :arm], closed[i].double()])
        grasp_q = _clear_of(
            validator, torch.clamp(grasp_q, robot64.lower, robot64.upper), q_traj[-1], obj
        )
        val = validator.validate(
            torch.cat([q_traj, grasp_q[None]]), grasped=obj, substeps=config.substeps
        )
        costs = {k: float(v[i]) for k, v in terms.items()}
        costs["total"] = float(total[i])
        with torch.no_grad():
            palm = robot64.palm_pose(grasp_q).numpy()
            gap = tip_sdf(robot64.fingertips(grasp_q))[:, 0] - robot64.fingertip_radii
        reason = ""
        if not val.ok:
            reason = f"reach of seed {i} fails validation: {val.reason}"
        elif float(gap.abs().max()) > config.fingertip_tolerance:
            reason = (
                f"grasp of seed {i}: a fingertip is {1000 * float(gap.abs().max()):.1f} mm from "
                f"the surface of {obj}"
            )
        logger.debug("grasp seed %d (rank %d): %s", i, rank, reason or "ok")
        yield GraspResult(
            ok=not reason,
            reason=reason,
            trajectory=q_traj.to(device=robot.device, dtype=robot.dtype),
            grasp_q=grasp_q.to(device=robot.device, dtype=robot.dtype),
            palm_T_object=np.linalg.solve(palm, obj_pose),
            costs=costs,
            seed=i,
            validation=val,
            seconds=time.perf_counter() - t0,
        )


_OPENING = (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6, 1.0)
"""Fractions of the way back from the closed hand to the pregrasp tried by :func:`_clear_of`."""


def _clear_of(validator: TrajectoryValidator, closed: Tensor, pregrasp: Tensor, obj: str) -> Tensor:
    """The closed grasp, its fingers opened just enough not to overlap the object exactly.

    The optimisation sees conservative sphere proxies, which may overlap the object a little
    (:attr:`PlannerConfig.grasp_penetration`); the fingers are moved back towards the
    pregrasp (at most all the way) until python-fcl finds no overlap of the hand with the
    object, so the hand that releases the object does not start the next motion inside it.
    """
    q = closed
    for f in _OPENING:
        q = closed + f * (pregrasp - closed)
        q[: validator.robot.arm_dof] = closed[: validator.robot.arm_dof]
        if all(c.other != obj for c in validator.validate(q[None], substeps=1).collisions):
            return q
    return q


def plan_grasp(
    robot: Robot,
    scene: Scene,
    obj: str,
    q_start: Tensor | None = None,
    config: PlannerConfig | None = None,
) -> GraspResult:
    """Plan the reach to a pregrasp of an object and the closing of the hand.

    The reach trajectory and the pregrasp (arm and hand) are optimised jointly, many seeds in
    one batch (see the module docstring for the costs); the seeds are validated best first and
    the first that passes is returned.

    Args:
        robot: The robot (any dtype; the optimisation runs on a copy in ``config.dtype``).
        scene: The scene.
        obj: Name of the object to grasp (not a tray).
        q_start: Start configuration, ``dof`` (default :func:`home_configuration`).
        config: Planner settings.

    Returns:
        The best validated grasp, or the best failed one (``ok`` false, with a reason).

    Raises:
        KeyError: Unknown object.
        ValueError: ``obj`` is a tray, or ``q_start`` has the wrong shape.
    """
    config = config or PlannerConfig()
    with limited_threads(config.threads):
        first: GraspResult | None = None
        for g in _grasp_candidates(robot, scene, obj, q_start, config):
            if g.ok:
                return g
            first = first or g
    if first is None:
        raise PlanningError(f"plan_grasp: no grasp candidate was produced for {obj!r}")
    return first
