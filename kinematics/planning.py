"""Pick-and-place planning by batched gradient-based optimisation of joint-space trajectories.

Paper, section 3.2: "the pregrasp (hand and finger poses before closing fingers) and reaching
trajectory to the pregrasp are jointly optimized; the objective function includes cost terms for
trajectory length and collision and joint limit avoidance during the trajectory as well as cost
terms for the relative wrist-to-object pose, finger tips to surface distances, and opposedness of
finger tips of the final pregrasp. [...] The placing trajectories are similarly optimized, with
cost terms reflecting the desired final placement of the object." The paper uses a banded
Gauss-Newton solver; here every cost is a differentiable torch expression and many initial
guesses (seeds) are optimised together, as one ``B x T x dof`` tensor, by a batched L-BFGS
(:func:`_lbfgs`; Adam is available as :attr:`PlannerConfig.optimizer` ``= "adam"``).

Shapes (letters of every docstring here): ``B`` seeds optimised together, ``T`` waypoints of a
trajectory (the first is the fixed start), ``dof`` joints of the robot (arm then hand), ``S``
sphere proxies of the robot, ``F`` fingertips, ``M`` bodies of a :class:`~kinematics.sdf.SceneSDF`
(objects then the table), ``P`` proxy points of a held object. Metres, radians, world frame z up;
poses are ``4 x 4`` local-to-world matrices.

Grasp (:func:`plan_grasp`). Variables: waypoints ``q_1 .. q_{T-1}`` (``q_0`` is the start, by
default :func:`home_configuration`) and the closed hand ``h_c`` (the arm of the grasp is that of
the pregrasp ``q_{T-1}``). With ``d_sm(q) = phi_m(c_s(q)) - r_s`` the surface distance of sphere
``s`` to body ``m``, palm pose ``(R, p)`` with approach axis ``a = R e_z``, fingertips ``f_i``:

- length / smoothness ``sum_t |q_{t+1} - q_t|^2`` (plus ``|h_c - h_{T-1}|^2`` for closing);
- collision ``sum relu(mu_{tsm} - d_sm(q_t))^2`` at the waypoints and at the midpoints between
  them, margin ``mu`` (:attr:`PlannerConfig.margin`); near the object the hand only keeps
  :attr:`PlannerConfig.contact_margin` from its neighbours and may touch (not penetrate) the
  target; fingertips at the closed grasp are left to the fingertip term, and the other hand
  proxies may overlap the target there by :attr:`PlannerConfig.grasp_penetration`;
- joint limits ``sum relu(l + delta - q)^2 + relu(q - u + delta)^2``; after every step ``q`` is
  also projected into ``[l, u]``, so limits are never violated;
- wrist-to-object pose ``(1 - a . a*) + |(g - p) - ((g - p) . a) a|^2``: the approach axis near the
  seed's approach ``a*`` (top-down, or tilted where the object is far from or near the robot) and
  pointing through the grasp centre ``g`` of the object;
- fingertip-to-surface ``sum_i (phi_o(f_i) - r_tip - gap)^2`` with the target object's SDF
  ``phi_o``; ``gap`` is :attr:`PlannerConfig.pregrasp_gap` at the pregrasp and
  :attr:`PlannerConfig.grasp_gap` for the closed hand;
- opposedness ``|sum_i w_i n_i|^2 / (sum_i w_i)^2``, ``n_i = grad phi_o(f_i) / |grad phi_o|`` the
  outward unit normals at the fingertips (autograd of the SDF, differentiated again for the
  gradient): zero when the weighted normals cancel, a force-closure-like condition. With the
  default weights ``(0.5, 0.5, 1)`` the thumb (the third fingertip of the shipped hand) opposes the
  two fingers;
- support clearance: at the grasp the hand stays :attr:`PlannerConfig.contact_margin` above the
  plane of the object's bottom, so the object can be set down on a flat support;
- approach: ``q_{T-2}`` is the pregrasp backed off by :attr:`PlannerConfig.approach_height` along
  ``-a``, with the same hand and approach axis.

Place (:func:`plan_place`): the arm joints of ``T - 1`` waypoints from the grasp (the hand is
fixed and the object rigidly attached, ``object = palm(q) @ palm_T_object``): smoothness,
collision of the arm and the hand against the scene without the object, of the held object's
proxy points against the scene (its support may be touched at the end) and of the arm against the
held object, joint limits, the placement ``|x - x*|^2`` and ``|R - R* G|_F^2`` (``G`` a symmetry of
the shape chosen per seed; balls have no orientation cost, cylinders only their axis), a vertical
lift after the grasp and a vertical descent onto the target (both ``approach_height``).

Two stages per phase. First, ``B`` = :attr:`PlannerConfig.seeds` seeds of the final
configurations only (grasp: approach start ``q_{T-2}``, pregrasp ``q_{T-1}`` and closed hand;
place: lift ``q_1``, above the target ``q_{T-2}`` and release ``q_{T-1}``; the waypoints between
them taken on the straight joint-space line for the smoothness term) are optimised with all the
terms at those configurations. Then the :attr:`PlannerConfig.trajectory_seeds` best are expanded
to whole trajectories (straight lines between those configurations) and every waypoint is
optimised jointly with the pregrasp (or release) with all the terms. When the hand starts next
to an object (after a release), the reach first backs the palm off along its approach axis and
opens the fingers (a departure term on ``q_1``).

Seeds: every grasp frame (closing axis, side, tilt) or placement symmetry is combined with
several arm guesses and warm-started by damped-least-squares IK, batched; the ``B`` with the
lowest IK residual are optimised. Seeds are optimised independently (each has its own line
search and stopping test), so a batch gives the result of running the seeds one at a time
(:attr:`PlannerConfig.batched` = ``False`` does that, for comparison). The seeds are ranked by
their final cost and validated in that order on exact geometry with
:class:`~kinematics.validate.TrajectoryValidator` (float64, after a float64 Gauss-Newton polish of
the release onto the target); the first that passes is returned. A plan whose validation fails
is never reported as a success.

Example:
    >>> import numpy as np
    >>> from kinematics.robot import Robot
    >>> from scenegen.scene import Scene, SceneObject
    >>> from scenegen.shapes import Box
    >>> robot = Robot.default()
    >>> scene = Scene((SceneObject("b1", Box((0.05, 0.05, 0.05)), np.array([0.1, 0.0, 0.025])),))
    >>> target = np.eye(4)
    >>> target[:3, 3] = [-0.1, 0.05, 0.025]
    >>> plan = plan_pick_place(robot, scene, "b1", target)  # doctest: +SKIP
    >>> plan.success, plan.reach.shape, plan.placement_error < 0.005  # doctest: +SKIP
    (True, torch.Size([10, 14]), True)
"""

from __future__ import annotations

import contextlib
import copy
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
from kinematics.robot import DEFAULT_ARM_JOINTS, Robot
from kinematics.sdf import SceneSDF
from kinematics.validate import TrajectoryValidator, Validation
from scenegen.collision import penetrations
from scenegen.poses import pose_matrix
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.transforms import quat_from_matrix

__all__ = [
    "HOME_ARM",
    "CostWeights",
    "GraspResult",
    "MotionPlan",
    "PlaceResult",
    "PlannerConfig",
    "collision_cost",
    "home_configuration",
    "limit_cost",
    "object_proxies",
    "opposedness_cost",
    "plan_grasp",
    "plan_pick_place",
    "plan_place",
    "rotation_error",
    "smoothness_cost",
    "surface_normals",
]

logger = logging.getLogger(__name__)

HOME_ARM = (0.0, 0.2, 0.0, 1.6, 0.0, 1.3, 0.0)
"""Arm joints of the home configuration of the shipped robot: the palm about 0.48 m above the
middle of the table, pointing down (the hand joints are 0, fingers straight)."""

_IGNORE = -1.0  # a margin below any signed distance that occurs: the pair is not costed


# ------------------------------------------------------------------------------ configuration
@dataclasses.dataclass(frozen=True, kw_only=True)
class CostWeights:
    """Weights of the cost terms (see the module docstring for the terms).

    Attributes:
        smooth: Squared joint steps between waypoints (rad^-2).
        collision: Squared margin violations of sphere proxies and proxy points (m^-2).
        limits: Squared intrusions into the joint-limit band (rad^-2).
        approach_axis: ``1 - a . a*`` of the pregrasp.
        centre: Squared distance of the grasp centre from the palm's approach axis (m^-2).
        fingertip: Squared fingertip-to-surface errors (m^-2).
        opposedness: Squared norm of the weighted sum of fingertip normals.
        support: Squared intrusions of the hand below the object's bottom plane (m^-2).
        approach: Squared deviations of the approach / lift / descent waypoints (m^-2).
        place_position: Squared placement position error (m^-2).
        place_rotation: Squared Frobenius placement rotation error.
    """

    smooth: float = 0.1
    collision: float = 2.0e4
    limits: float = 100.0
    approach_axis: float = 2.0
    centre: float = 1.0e3
    fingertip: float = 3.0e3
    opposedness: float = 1.0
    support: float = 2.0e4
    approach: float = 1.0e3
    place_position: float = 3.0e4
    place_rotation: float = 30.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class PlannerConfig:
    """Settings of the planner.

    Attributes:
        waypoints: ``T``, waypoints per trajectory including the fixed start (reach and place).
        seeds: ``B`` of the first stage: initial guesses of the final configurations
            (pregrasp, release and the ends of the approaches), optimised together.
        iterations: Adam iterations of the first stage at most (a seed stops when its cost no
            longer improves).
        lr: Initial Adam step size of the first stage (radians).
        trajectory_seeds: ``B`` of the second stage: the best first-stage seeds whose whole
            trajectories are then optimised together.
        trajectory_iterations: Adam iterations of the second stage at most.
        trajectory_lr: Initial Adam step size of the second stage (radians).
        margin: Clearance the robot, and a held object, keep from obstacles while moving (m).
        contact_margin: Clearance of the hand from the neighbours of the object and from the
            support when grasping and releasing (m).
        approach_height: Length of the straight approach to the pregrasp, of the lift after the
            grasp and of the descent onto the target (m).
        pregrasp_gap: Fingertip-to-surface distance of the pregrasp, before closing (m).
        grasp_gap: Fingertip-to-surface distance of the closed hand (m); positive so that the
            fingers do not overlap the object they release.
        grasp_penetration: How deep the hand's sphere proxies other than the fingertips may
            overlap the object when the hand is closed (m): the proxies are larger than the
            fingers, and the validator lets the hand touch what it grasps.
        max_grasp_width: Widest object extent the hand is asked to span (m).
        limit_margin: Width of the joint-limit band that is penalised (rad).
        tilt: Tilt of the approach away from the vertical for far or near objects (rad).
        opposition_weights: Weights ``w_i`` of the fingertip normals in the opposedness term;
            ``None`` or a length other than ``F`` gives equal weights.
        weights: Weights of the cost terms.
        dtype: Dtype of the optimisation (validation is always float64).
        generator: Seed of the random perturbation of the initial guesses.
        batched: Optimise the seeds as one batch (``False``: one at a time, same result).
        ik_iterations: Damped-least-squares iterations of the warm start.
        patience: Iterations without improvement after which a seed is frozen.
        rel_tol: Relative improvement below which an iteration does not count as one.
        substeps: Interpolation steps per waypoint interval of the validation.
        max_validations: Seeds validated per phase at most, best cost first.
        grasp_attempts: Validated grasps tried by :func:`plan_pick_place` if placing fails.
        place_hint_weight: Weight, in the ranking of grasp seeds by :func:`plan_pick_place`, of
            how far the grasp's approach at the target is from a comfortable one (0 to 2).
        placement_tolerance: Largest placement position error of a successful plan (m).
        fingertip_tolerance: Largest fingertip-to-surface error of a successful grasp (m).
        rotation_tolerance: Largest placement rotation error of a successful plan (rad).
        threads: ``torch.set_num_threads`` while planning (``None``: leave it).
        optimizer: ``"lbfgs"`` (batched L-BFGS with a batched line search) or ``"adam"``.
        max_step: Largest joint change of one L-BFGS step (rad).
    """

    waypoints: int = 10
    seeds: int = 16
    iterations: int = 22
    lr: float = 0.02
    trajectory_seeds: int = 4
    trajectory_iterations: int = 15
    trajectory_lr: float = 0.01
    margin: float = 0.015
    contact_margin: float = 0.004
    approach_height: float = 0.08
    pregrasp_gap: float = 0.008
    grasp_gap: float = 0.0005
    grasp_penetration: float = 0.0015
    max_grasp_width: float = 0.095
    limit_margin: float = 0.05
    tilt: float = math.radians(40.0)
    opposition_weights: tuple[float, ...] | None = (0.5, 0.5, 1.0)
    weights: CostWeights = dataclasses.field(default_factory=CostWeights)
    dtype: torch.dtype = torch.float32
    generator: int = 0
    batched: bool = True
    ik_iterations: int = 30
    patience: int = 3
    rel_tol: float = 1e-2
    substeps: int = 4
    max_validations: int = 4
    grasp_attempts: int = 3
    place_hint_weight: float = 3.0
    placement_tolerance: float = 0.005
    fingertip_tolerance: float = 0.0075
    rotation_tolerance: float = 0.05
    threads: int | None = None
    optimizer: str = "lbfgs"
    max_step: float = 0.3

    def __post_init__(self) -> None:
        if self.waypoints < 4:
            raise ValueError(f"PlannerConfig: waypoints must be >= 4, got {self.waypoints}")
        if self.seeds < 1 or self.iterations < 1:
            raise ValueError("PlannerConfig: seeds and iterations must be >= 1")
        if not self.dtype.is_floating_point:
            raise ValueError(f"PlannerConfig: dtype must be floating, got {self.dtype}")
        if self.optimizer not in ("lbfgs", "adam"):
            raise ValueError(
                f"PlannerConfig: optimizer must be 'lbfgs' or 'adam', got {self.optimizer!r}"
            )


# ------------------------------------------------------------------------------------ results
@dataclasses.dataclass(frozen=True, kw_only=True)
class GraspResult:
    """A planned grasp.

    Attributes:
        ok: The reach validated (exact geometry, limits) and the hand closes on the object.
        reason: Why not (empty when ``ok``).
        trajectory: Reach waypoints from the start to the pregrasp, ``T x dof`` (robot dtype).
        grasp_q: The closed grasp (the pregrasp's arm, the closed hand), ``dof``.
        palm_T_object: Pose of the object in the palm frame at the grasp, ``4 x 4``.
        costs: Cost terms of the returned seed (unweighted) and ``"total"`` (weighted).
        seed: Index of the returned seed in the batch.
        validation: Verdict on the reach followed by the closing of the hand.
        seconds: Wall time of the grasp planning.
    """

    ok: bool
    reason: str
    trajectory: Tensor
    grasp_q: Tensor
    palm_T_object: NDArray[np.float64]  # noqa: N815 - the pose convention a_T_b
    costs: dict[str, float]
    seed: int
    validation: Validation | None
    seconds: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class PlaceResult:
    """A planned placement.

    Attributes:
        ok: The trajectory validated and the object ends within the tolerances of the target.
        reason: Why not (empty when ``ok``).
        trajectory: Place waypoints from the grasp to the release, ``T x dof`` (robot dtype).
        placed_pose: World pose of the object at the release, from FK, ``4 x 4``.
        placement_error: Position error of ``placed_pose`` against the target (m).
        rotation_error: Rotation error against the target, up to the shape's symmetries (rad).
        costs: Cost terms of the returned seed (unweighted) and ``"total"`` (weighted).
        seed: Index of the returned seed in the batch.
        validation: Verdict on the trajectory with the object held.
        seconds: Wall time of the place planning.
    """

    ok: bool
    reason: str
    trajectory: Tensor
    placed_pose: NDArray[np.float64]
    placement_error: float
    rotation_error: float
    costs: dict[str, float]
    seed: int
    validation: Validation | None
    seconds: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class MotionPlan:
    """A pick-and-place motion plan (trajectories of the robot, not a symbolic plan).

    Attributes:
        success: Both trajectories validated and the placement is within tolerance.
        reason: Why it failed ("" if it did not).
        reach: Start to pregrasp, ``T x dof`` (the robot's dtype).
        grasp_q: Hand closed on the object, ``dof``.
        place: Grasp to release, carrying the object, ``T x dof``; ``place[0] == grasp_q``.
        palm_T_object: Object pose in the palm frame while held, ``4 x 4``.
        placed_pose: World pose of the object at the release as planned (FK), ``4 x 4``.
        placement_error: Position error of ``placed_pose`` against the target (m).
        rotation_error: Rotation error against the target up to the shape's symmetries (rad).
        costs: ``"grasp/<term>"`` and ``"place/<term>"`` cost terms of the returned seeds.
        seconds: Wall time of the whole planning.
        validation: ``{"reach": ..., "place": ...}``, the verdicts of both phases (a phase that
            was not planned is missing).
    """

    success: bool
    reason: str
    reach: Tensor
    grasp_q: Tensor
    place: Tensor
    palm_T_object: NDArray[np.float64]  # noqa: N815 - the pose convention a_T_b
    placed_pose: NDArray[np.float64]
    placement_error: float
    rotation_error: float
    costs: dict[str, float]
    seconds: float
    validation: dict[str, Validation]


# ----------------------------------------------------------------------------- cost functions
def smoothness_cost(trajectory: Tensor) -> Tensor:
    """Sum of squared joint steps between consecutive waypoints.

    Args:
        trajectory: Waypoints, ``B x T x dof``.

    Returns:
        ``sum_t |q_{t+1} - q_t|^2``, shape ``B``.
    """
    return (trajectory[:, 1:] - trajectory[:, :-1]).square().sum((-1, -2))


def limit_cost(q: Tensor, lower: Tensor, upper: Tensor, band: float) -> Tensor:
    """Squared intrusion into a band of width ``band`` inside the joint limits.

    Infinite limits (continuous joints) cost nothing.

    Args:
        q: Configurations, ``B x ... x dof``.
        lower: Lower limits, ``dof``.
        upper: Upper limits, ``dof``.
        band: Width of the band (rad).

    Returns:
        ``sum relu(lower + band - q)^2 + relu(q - upper + band)^2`` per batch entry, ``B``.
    """
    lo = torch.nan_to_num(lower, neginf=-1e6)
    hi = torch.nan_to_num(upper, posinf=1e6)
    c = torch.relu(lo + band - q).square() + torch.relu(q - hi + band).square()
    return c.reshape(q.shape[0], -1).sum(-1)


def collision_cost(distance: Tensor, margin: Tensor | float) -> Tensor:
    """Squared violation of a clearance margin.

    Args:
        distance: Signed surface distances, ``B x ...`` (negative: penetration).
        margin: Required clearance, broadcastable to ``distance``; a margin of ``-1`` or less
            switches a pair off.

    Returns:
        ``sum relu(margin - distance)^2`` per batch entry, ``B``.
    """
    c = torch.relu(margin - distance).square()
    return c.reshape(distance.shape[0], -1).sum(-1)


def surface_normals(
    sdf: Callable[[Tensor], Tensor], points: Tensor, create_graph: bool = True
) -> tuple[Tensor, Tensor]:
    """Signed distances and outward unit normals ``grad phi / |grad phi|`` at points.

    Args:
        sdf: Signed distance function, ``... x P x 3 -> ... x P``.
        points: Query points, ``... x P x 3`` (need not require grad).
        create_graph: Keep the graph so that costs of the normals can be differentiated.

    Returns:
        ``(phi, n)``: distances ``... x P`` and unit normals ``... x P x 3``.
    """
    with torch.enable_grad():
        p = points if points.requires_grad else points.detach().requires_grad_(True)
        phi = sdf(p)
        (g,) = torch.autograd.grad(phi.sum(), p, create_graph=create_graph)
    n = g / g.norm(dim=-1, keepdim=True).clamp(min=1e-9)
    return phi, n


def opposedness_cost(normals: Tensor, weights: Tensor | None = None) -> Tensor:
    """Squared norm of the weighted mean of the fingertip normals (0: they cancel).

    Args:
        normals: Unit normals at the fingertips, ``B x ... x F x 3``.
        weights: Weights ``w_i``, ``F`` (default equal).

    Returns:
        ``|sum_i w_i n_i|^2 / (sum_i w_i)^2``, summed over ``...``, shape ``B``.
    """
    if weights is None:
        weights = normals.new_ones(normals.shape[-2])
    s = (normals * weights[:, None]).sum(-2) / weights.sum()
    c = s.square().sum(-1)
    return c.reshape(normals.shape[0], -1).sum(-1)


def _placement_turns(obj: SceneObject) -> tuple[str, list[NDArray[np.float64]]]:
    """The rotation mode (``"free"``, ``"axis"``, ``"full"``) and the half turns tried as seeds.

    Not the symmetry group of the shape (:func:`scenegen.poses.symmetries`): the planner seeds
    its placements with the identity and the half turns about the local axes that every box
    (or tray, or cylinder's axis) has, whatever its extents, so a cube's quarter turns are not
    tried, and :func:`rotation_error` judges a placement up to these turns only.
    """
    s = obj.shape
    if isinstance(s, Ball):
        return "free", [np.eye(3)]
    flips = [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0])]
    if isinstance(s, Cylinder):
        return "axis", flips[:2]
    if isinstance(s, Box):
        return "full", [*flips, np.diag([-1.0, -1.0, 1.0])]
    return "full", [np.eye(3), np.diag([-1.0, -1.0, 1.0])]


def rotation_error(
    obj: SceneObject, rotation: NDArray[np.float64], target: NDArray[np.float64]
) -> float:
    """Angle between two orientations of an object up to the symmetries of its shape.

    A ball has none to err in (0), a cylinder is judged by its axis (either way round), a box
    up to its half turns about its local axes.

    Args:
        obj: The object (its shape is used).
        rotation: Orientation, ``3 x 3``.
        target: Target orientation, ``3 x 3``.

    Returns:
        The angle in radians.
    """
    mode, syms = _placement_turns(obj)
    if mode == "free":
        return 0.0
    if mode == "axis":
        c = abs(float(rotation[:, 2] @ target[:, 2]))
        return float(math.acos(min(1.0, c)))
    best = math.pi
    for g in syms:
        rel = rotation.T @ target @ g
        c = 0.5 * (float(np.trace(rel)) - 1.0)
        best = min(best, math.acos(max(-1.0, min(1.0, c))))
    return best


def object_proxies(obj: SceneObject, spacing: float = 0.02) -> tuple[Tensor, Tensor]:
    """Points and radii on or inside an object that represent it when it is carried.

    A ball is its own sphere. Boxes (and trays) get points on a grid over their faces, cylinders
    on rings over their side and caps, at most ``spacing`` apart; their radius is 0 and the
    collision margin covers the gaps between them.

    Args:
        obj: The object.
        spacing: Largest distance between neighbouring points (m).

    Returns:
        ``(points, radii)`` in the object's frame, float64, ``P x 3`` and ``P``.
    """
    s = obj.shape
    if isinstance(s, Ball):
        return torch.zeros(1, 3, dtype=torch.float64), torch.tensor([s.radius], dtype=torch.float64)
    pts: list[NDArray[np.float64]] = []
    if isinstance(s, Cylinder):
        r, h = s.radius, s.height
        n_ring = max(6, math.ceil(2 * math.pi * r / spacing))
        ang = 2 * math.pi * np.arange(n_ring) / n_ring
        ring = np.stack([r * np.cos(ang), r * np.sin(ang)], -1)
        for z in np.linspace(-0.5 * h, 0.5 * h, max(2, math.ceil(h / spacing) + 1)):
            pts.append(np.column_stack([ring, np.full(n_ring, z)]))
        for rho in np.linspace(0.0, r, max(2, math.ceil(r / spacing) + 1))[:-1]:
            n = max(1, math.ceil(2 * math.pi * rho / spacing))
            a = 2 * math.pi * np.arange(n) / n
            disc = np.stack([rho * np.cos(a), rho * np.sin(a)], -1)
            for z in (-0.5 * h, 0.5 * h):
                pts.append(np.column_stack([disc, np.full(n, z)]))
    else:
        boxes = s.boxes() if isinstance(s, Tray) else [(np.zeros(3), 2 * s.half_extents())]
        for centre, ext in boxes:
            half = 0.5 * np.asarray(ext)
            axes = [np.linspace(-h, h, max(2, math.ceil(2 * h / spacing) + 1)) for h in half]
            grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
            on_face = np.any(np.isclose(np.abs(grid), half), axis=-1)
            pts.append(grid[on_face] + centre)
    p = np.unique(np.round(np.concatenate(pts), 9), axis=0)
    return torch.as_tensor(p), torch.zeros(len(p), dtype=torch.float64)


# -------------------------------------------------------------------------------- kinematics
_COPIES: weakref.WeakKeyDictionary[Robot, dict[torch.dtype, Robot]] = weakref.WeakKeyDictionary()


def _robot_as(robot: Robot, dtype: torch.dtype) -> Robot:
    """The robot with another dtype on the CPU (a cached copy; ``robot`` is not changed)."""
    if robot.dtype == dtype and robot.device.type == "cpu":
        return robot
    copies = _COPIES.setdefault(robot, {})
    if dtype not in copies:
        copies[dtype] = copy.deepcopy(robot).to(dtype=dtype, device="cpu")
    return copies[dtype]


class _Kinematics:
    """One FK pass giving the moving sphere proxies, the fingertips and the palm."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        dt = robot.dtype
        # spheres that no joint moves (the pedestal) are left to the validator
        g = torch.Generator().manual_seed(0)
        probe = robot.sample_configurations(4, generator=g)
        with torch.no_grad():
            c = robot.sphere_centres(probe)
        moving = (c - c[:1]).norm(dim=-1).amax(0) > 1e-6
        idx = torch.nonzero(moving).flatten()
        self.local = robot.sphere_local_centres[idx]
        self.links = robot.sphere_links[idx]
        self.radii = robot.sphere_radii[idx]
        self.hand = robot.sphere_is_hand[idx]
        tip_links = [robot.link_index(n) for n in robot.fingertip_names]
        self.tip_links = torch.tensor(tip_links, dtype=torch.long)
        self.tip_sphere = torch.isin(self.links, self.tip_links)
        self.tip_radii = robot.fingertip_radii.to(dt)
        self.palm = robot.link_index(robot.palm_name)
        self.arm = robot.arm_dof
        self.dof = robot.dof
        self.lower = robot.lower
        self.upper = robot.upper

    def __call__(self, q: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Kinematics of a batch of configurations.

        Args:
            q: Configurations, ``N x dof``.

        Returns:
            Moving sphere centres ``N x S x 3``, fingertips ``N x F x 3``, palm ``N x 4 x 4``.
        """
        poses = self.robot.forward(q)  # N x L x 4 x 4
        ps = poses[:, self.links]  # N x S x 4 x 4
        centres = (ps[..., :3, :3] * self.local[None, :, None, :]).sum(-1) + ps[..., :3, 3]
        tips = poses[:, self.tip_links, :3, 3]
        return centres, tips, poses[:, self.palm]


def home_configuration(robot: Robot) -> Tensor:
    """A start configuration above the table: :data:`HOME_ARM` for the shipped arm.

    For another robot: the middle of the joint limits (0 for continuous joints).

    Args:
        robot: The robot.

    Returns:
        ``q``, shape ``dof``, the robot's dtype and device.
    """
    q = torch.zeros(robot.dof, dtype=robot.dtype, device=robot.device)
    if tuple(robot.arm_joint_names) == DEFAULT_ARM_JOINTS:
        q[: robot.arm_dof] = torch.tensor(HOME_ARM, dtype=robot.dtype)
    else:
        lo, hi = robot.lower, robot.upper
        finite = torch.isfinite(lo) & torch.isfinite(hi)
        q = torch.where(finite, 0.5 * (lo + hi), q)
    return torch.clamp(q, robot.lower, robot.upper)


def _rot_error(rot: Tensor, target: Tensor) -> Tensor:
    """Rotation vector (small-angle) taking ``rot`` to ``target``: ``0.5 sum_k r_k x t_k``."""
    return 0.5 * torch.linalg.cross(rot, target, dim=-2).sum(-1)


def _dls_ik(
    robot: Robot,
    q: Tensor,
    target: Tensor,
    offset: Tensor,
    rows: Tensor,
    iterations: int,
    damping: float = 0.03,
    max_step: float = 0.4,
) -> tuple[Tensor, Tensor]:
    """Damped least squares on the arm joints: a point and frame fixed to the palm to a target.

    Args:
        robot: The robot.
        q: Initial configurations, ``B x dof`` (hand joints are kept).
        target: Target poses of the palm-fixed frame, ``B x 4 x 4``.
        offset: Pose of that frame in the palm frame, ``B x 4 x 4``.
        rows: Weights of the 6 residual rows (position, then rotation), ``B x 6``.
        iterations: Iterations.
        damping: Damping ``lambda`` of ``J^T (J J^T + lambda^2 I)^-1``.
        max_step: Largest joint step per iteration (rad).

    Returns:
        ``(q, residual)``: configurations ``B x dof`` within the limits and the weighted
        residual norms ``B`` at them.
    """
    arm = robot.arm_dof
    eye = torch.eye(6, dtype=q.dtype)
    q = q.clone()
    lo, hi = robot.lower[:arm], robot.upper[:arm]

    def residual(q: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        palm = robot.palm_pose(q)
        frame = palm @ offset
        pos = target[:, :3, 3] - frame[:, :3, 3]
        err = torch.cat([pos, _rot_error(frame[:, :3, :3], target[:, :3, :3])], -1) * rows
        return err, palm, frame

    err, palm, frame = residual(q)
    for _ in range(iterations):
        jac = robot.jacobian(q, robot.palm_name)[:, :, :arm]  # B x 6 x arm
        lever = (frame[:, :3, 3] - palm[:, :3, 3])[:, :, None].expand_as(jac[:, 3:])
        lin = jac[:, :3] - torch.linalg.cross(lever, jac[:, 3:], dim=1)  # velocity of the frame
        task = torch.cat([lin, jac[:, 3:]], 1) * rows[:, :, None]
        step = task.transpose(1, 2) @ torch.linalg.solve(
            task @ task.transpose(1, 2) + damping**2 * eye, err[..., None]
        )
        step = step[..., 0]
        scale = (max_step / step.abs().amax(-1, keepdim=True).clamp(min=1e-12)).clamp(max=1.0)
        q[:, :arm] = torch.clamp(q[:, :arm] + step * scale, lo, hi)
        err, palm, frame = residual(q)
    return q, err.norm(dim=-1)


def _arm_guesses(robot: Robot, q_start: Tensor, xy: NDArray[np.float64]) -> Tensor:
    """Initial arm configurations for IK towards a point ``xy``: ``K x dof``."""
    out = [q_start.clone()]
    if tuple(robot.arm_joint_names) == DEFAULT_ARM_JOINTS:
        base = robot.base_pose[:2, 3].double().cpu().numpy()
        turn = math.atan2(xy[1] - base[1], xy[0] - base[0]) - 0.5 * math.pi
        for elbow in (0.8, 1.6):
            q = q_start.clone()
            q[: robot.arm_dof] = torch.tensor([turn, 0.3, 0.0, elbow, 0.0, 1.0, 0.0], dtype=q.dtype)
            out.append(q)
    else:
        g = torch.Generator().manual_seed(1)
        for q in robot.sample_configurations(2, generator=g):
            q = q.clone()
            q[robot.arm_dof :] = q_start[robot.arm_dof :]
            out.append(q)
    return torch.clamp(torch.stack(out), robot.lower, robot.upper)


# ------------------------------------------------------------------------------- optimisation
def _adam(
    params: list[Tensor],
    cost: Callable[[list[Tensor]], Tensor],
    project: Callable[[list[Tensor]], list[Tensor]],
    config: PlannerConfig,
    iterations: int,
    lr: float,
) -> tuple[list[Tensor], Tensor, int]:
    """Adam on batched parameters with per-seed freezing; keeps each seed's best iterate.

    The step size decays from ``lr`` to ``lr / 10`` (cosine). A seed whose cost has not
    improved by ``config.rel_tol`` for ``config.patience`` iterations is frozen, so each seed's
    result does not depend on the others in the batch.

    Args:
        params: Tensors with the seed dimension ``B`` first.
        cost: Parameters -> total cost per seed, ``B``.
        project: Projection onto the feasible set (joint limits), applied after every step.
        config: Patience and tolerance.
        iterations: Iterations at most.
        lr: Initial step size.

    Returns:
        ``(best parameters, best costs B, iterations run)``.
    """
    b1, b2, eps = 0.9, 0.99, 1e-8
    x = project([p.detach().clone() for p in params])
    m = [torch.zeros_like(p) for p in x]
    v = [torch.zeros_like(p) for p in x]
    n = x[0].shape[0]
    best_x = [p.clone() for p in x]
    best = torch.full((n,), math.inf, dtype=x[0].dtype)
    stall = torch.zeros(n, dtype=torch.long)
    active = torch.ones(n, dtype=torch.bool)
    it = 0
    for it in range(1, iterations + 1):
        xs = [p.requires_grad_(True) for p in x]
        c = cost(xs)
        grads = torch.autograd.grad(c.sum(), xs)
        with torch.no_grad():
            c = c.detach()
            better = c < best * (1.0 - config.rel_tol) - 1e-9
            improved = c < best
            stall = torch.where(better, 0, stall + 1)
            best = torch.where(improved, c, best)
            for bx, p in zip(best_x, x, strict=True):
                mask = improved.view(-1, *([1] * (p.dim() - 1)))
                bx.copy_(torch.where(mask, p.detach(), bx))
            active = active & (stall < config.patience)
            if not bool(active.any()):
                break
            new = []
            for k, (p, g) in enumerate(zip(x, grads, strict=True)):
                g = torch.nan_to_num(g)
                m[k] = b1 * m[k] + (1 - b1) * g
                v[k] = b2 * v[k] + (1 - b2) * g * g
                mh = m[k] / (1 - b1**it)
                vh = v[k] / (1 - b2**it)
                rate = lr * (0.55 + 0.45 * math.cos(math.pi * (it - 1) / iterations))
                step = rate * mh / (vh.sqrt() + eps)
                mask = active.view(-1, *([1] * (p.dim() - 1)))
                new.append(p.detach() - torch.where(mask, step, 0.0))
            x = project(new)
    return best_x, best, it


def _flat(xs: list[Tensor]) -> Tensor:
    return torch.cat([x.reshape(x.shape[0], -1) for x in xs], 1)


def _unflat(x: Tensor, like: list[Tensor]) -> list[Tensor]:
    out, i = [], 0
    for t in like:
        n = t[0].numel()
        out.append(x[:, i : i + n].reshape(x.shape[0], *t.shape[1:]))
        i += n
    return out


_STEPS = (0.5, 0.2, 0.05)
"""Backtracking step lengths of the line search of :func:`_lbfgs` (fractions of the
quasi-Newton step, tried after the full step)."""


def _lbfgs(
    params: list[Tensor],
    make_cost: Callable[[Tensor], Callable[[list[Tensor]], Tensor]],
    project: Callable[[list[Tensor]], list[Tensor]],
    config: PlannerConfig,
    iterations: int,
    lr: float,
    memory: int = 8,
) -> tuple[list[Tensor], Tensor, int]:
    """Batched L-BFGS with a batched backtracking (Armijo) line search, one problem per seed.

    Every seed has its own curvature history, step length and stopping test: the two-loop
    recursion runs on ``B x n`` tensors with per-seed dot products; the full quasi-Newton step
    of every seed is evaluated in one batch, with its gradient, and the seeds whose full step
    fails the Armijo test evaluate the shorter steps :data:`_STEPS` together in a second batch
    and take the longest that passes (or the best that decreases the cost). The first step
    of a seed, and the step after a failed one, is steepest descent scaled to a largest joint
    change of ``lr``. A seed stops when its cost has improved by less than ``config.rel_tol``
    (relative) for ``config.patience`` iterations or no trial step decreases it; stopped seeds
    leave the batch. So a seed's result does not depend on the other seeds of the batch.

    Args:
        params: Tensors with the seed dimension ``B`` first.
        make_cost: Seed indices ``I`` (long) -> cost of those seeds, parameters with ``len(I)``
            rows -> ``len(I)`` costs.
        project: Projection onto the feasible set (joint limits), after every step.
        config: Patience, tolerance and the largest joint step ``config.max_step``.
        iterations: Iterations at most.
        lr: Largest joint change of the first (steepest-descent) step of a seed, radians.
        memory: Curvature pairs kept.

    Returns:
        ``(parameters, costs B, iterations run)``.
    """
    like = [p.detach() for p in params]
    x = _flat(project([p.clone() for p in like]))
    B, n = x.shape
    dt = x.dtype
    everyone = torch.arange(B)

    def cost_grad(idx: Tensor, xf: Tensor) -> tuple[Tensor, Tensor]:
        """Cost and projected gradient: components pushing against a bound are zeroed."""
        xf = xf.detach().requires_grad_(True)
        c = make_cost(idx)(_unflat(xf, like))
        (g,) = torch.autograd.grad(c.sum(), xf)
        g = torch.nan_to_num(g)
        with torch.no_grad():
            probe = xf - g * (1e-6 / g.abs().amax(-1, keepdim=True).clamp(min=1e-30))
            blocked = _flat(project(_unflat(probe, like))) != probe
        return c.detach(), torch.where(blocked, 0.0, g)

    f, g = cost_grad(everyone, x)
    S = torch.zeros(memory, B, n, dtype=dt)
    Y = torch.zeros(memory, B, n, dtype=dt)
    rho = torch.zeros(memory, B, dtype=dt)  # 0 marks an empty slot
    head = torch.zeros(B, dtype=torch.long)  # next slot per seed
    stall = torch.zeros(B, dtype=torch.long)
    active = torch.ones(B, dtype=torch.bool)
    steps = torch.tensor(_STEPS, dtype=dt)
    K = len(steps)
    it = 0
    while it < iterations:
        idx = torch.nonzero(active).flatten()
        if len(idx) == 0:
            break
        it += 1
        xa, ga, fa = x[idx], g[idx], f[idx]
        Sa, Ya, ra = S[:, idx], Y[:, idx], rho[:, idx]
        rows = torch.arange(len(idx))
        # two-loop recursion, newest pair first (each seed's pairs are a ring of slots)
        q = ga.clone()
        alphas = []
        hd = head[idx]
        for k in range(memory):
            slot = (hd - 1 - k) % memory
            s_k, y_k, r_k = Sa[slot, rows], Ya[slot, rows], ra[slot, rows]
            a_k = r_k * (s_k * q).sum(-1)  # 0 for an empty slot (rho = 0)
            q = q - a_k[:, None] * y_k
            alphas.append((s_k, y_k, r_k, a_k))
        s0, y0, r0, _ = alphas[0]
        has = r0 > 0
        gamma = torch.where(has, (s0 * y0).sum(-1) / (y0 * y0).sum(-1).clamp(min=1e-20), 1.0)
        r = gamma[:, None] * q
        for s_k, y_k, r_k, a_k in reversed(alphas):
            b_k = r_k * (y_k * r).sum(-1)
            r = r + s_k * (a_k - b_k)[:, None]
        d = -r
        gmax = ga.abs().amax(-1, keepdim=True).clamp(min=1e-12)
        sd = -ga * (lr / gmax)
        gd = (ga * d).sum(-1)
        fresh = ~has | (gd >= 0)
        d = torch.where(fresh[:, None], sd, d)
        big = d.abs().amax(-1, keepdim=True)
        d = d * (config.max_step / big.clamp(min=1e-12)).clamp(max=1.0)
        gd = (ga * d).sum(-1)
        # line search: the full step for every active seed (with its gradient), then the
        # shorter trial steps, in one batch, for the seeds whose full step was not good enough
        x1 = _flat(project(_unflat(xa + d, like)))
        f_new, g_new = cost_grad(idx, x1)
        x_new = x1
        moved = f_new <= fa + 1e-4 * gd
        bad = torch.nonzero(~moved).flatten()
        if len(bad):
            nb = len(bad)
            trial = xa[bad][None] + steps[:, None, None] * d[bad][None]  # K x nb x n
            trial = _flat(project(_unflat(trial.reshape(K * nb, n), like)))
            with torch.no_grad():
                ft = make_cost(idx[bad].repeat(K))(_unflat(trial, like)).reshape(K, nb)
            armijo = ft <= fa[bad][None] + 1e-4 * steps[:, None] * gd[bad][None]
            first_ok = torch.where(armijo.any(0), armijo.float().argmax(0), ft.argmin(0))
            f_pick = ft.gather(0, first_ok[None])[0]
            ok_b = f_pick < fa[bad]
            pick = trial.reshape(K, nb, n)[first_ok, torch.arange(nb)]
            x_b = torch.where(ok_b[:, None], pick, xa[bad])
            f_b, g_b = cost_grad(idx[bad], x_b)
            x_new = x_new.clone()
            x_new[bad], f_new[bad], g_new[bad] = x_b, f_b, g_b
            moved = moved.clone()
            moved[bad] = ok_b
        s_vec, y_vec = x_new - xa, g_new - ga
        sy = (s_vec * y_vec).sum(-1)
        upd = moved & (sy > 1e-10)
        slot = hd % memory
        S[slot[upd], idx[upd]] = s_vec[upd]
        Y[slot[upd], idx[upd]] = y_vec[upd]
        rho[slot[upd], idx[upd]] = 1.0 / sy[upd]
        head[idx[upd]] = hd[upd] + 1
        # a failed step clears that seed's history (the next one is steepest descent)
        reset = idx[~moved]
        rho[:, reset] = 0.0
        gain = (fa - f_new) / fa.abs().clamp(min=1e-12)
        st = torch.where(gain < config.rel_tol, stall[idx] + 1, 0)
        st = torch.where(moved, st, st + config.patience)  # no decrease: done
        st = torch.where(f_new < 1e-9, st + config.patience, st)
        stall[idx] = st
        x[idx], f[idx], g[idx] = x_new, f_new, g_new
        active[idx] = st < config.patience
    return [p.detach() for p in _unflat(x, like)], f, it


def _run_seeds(
    params: list[Tensor],
    make_cost: Callable[[Tensor], Callable[[list[Tensor]], Tensor]],
    project: Callable[[list[Tensor]], list[Tensor]],
    config: PlannerConfig,
    iterations: int | None = None,
    lr: float | None = None,
) -> tuple[list[Tensor], Tensor]:
    """Optimise all seeds in one batch, or one at a time when ``config.batched`` is false."""
    iterations = config.iterations if iterations is None else iterations
    lr = config.lr if lr is None else lr
    B = params[0].shape[0]

    def solve(ps: list[Tensor], idx: Tensor) -> tuple[list[Tensor], Tensor, int]:
        if config.optimizer == "adam":
            return _adam(ps, make_cost(idx), project, config, iterations, lr)
        return _lbfgs(ps, lambda sub: make_cost(idx[sub]), project, config, iterations, lr)

    if config.batched:
        x, c, it = solve(params, torch.arange(B))
        logger.debug("optimised %d seeds in one batch, %d iterations", B, it)
        return x, c
    xs, cs = [], []
    for i in range(B):
        x, c, _ = solve([p[i : i + 1] for p in params], torch.tensor([i]))
        xs.append(x)
        cs.append(c)
    return [torch.cat(parts) for parts in zip(*xs, strict=True)], torch.cat(cs)


@contextlib.contextmanager
def _threads(n: int | None) -> Iterator[None]:
    if n is None:
        yield
        return
    old = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def _validator(robot64: Robot, scene: Scene) -> TrajectoryValidator:
    return TrajectoryValidator(robot64, scene)


# ------------------------------------------------------------------------------------- grasp
def _forward(kin: _Kinematics, allq: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Forward kinematics of configurations ``B x C x dof`` (seeds x waypoints).

    Returns sphere centres ``B x C x S x 3``, fingertips ``B x C x F x 3`` and palm poses
    ``B x C x 4 x 4``.
    """
    B, C = allq.shape[:2]
    centres, tips, palm = kin(allq.reshape(B * C, -1))
    return centres.reshape(B, C, -1, 3), tips.reshape(B, C, -1, 3), palm.reshape(B, C, 4, 4)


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


def _horizontal(v: NDArray[np.float64]) -> NDArray[np.float64] | None:
    h = np.array([v[0], v[1], 0.0])
    n = float(np.linalg.norm(h))
    return None if n < 1e-6 else h / n


def _good_approach(
    xy: NDArray[np.float64], base_xy: NDArray[np.float64], tilt: float
) -> NDArray[np.float64]:
    """An approach direction that the arm reaches comfortably at a point of the table.

    Straight down in the middle of the workspace, tilted by ``tilt`` away from the robot far
    from it and towards it close to it (where a vertical wrist is beyond or inside the reach).
    """
    out = _horizontal(np.append(np.asarray(xy[:2]) - base_xy, 0.0))
    dist = float(np.linalg.norm(np.asarray(xy[:2]) - base_xy))
    t = tilt if dist > 0.72 else (-tilt if dist < 0.4 else 0.0)
    if out is None:
        out, t = np.array([0.0, 1.0, 0.0]), 0.0
    return np.array([0.0, 0.0, -math.cos(t)]) + out * math.sin(t)


@dataclasses.dataclass
class _PlaceHint:
    """What the grasp needs to know about the placement that follows.

    Attributes:
        rotations: Equivalent world orientations of the object at the target, ``K x 3 x 3``.
        approach: A comfortable approach direction at the target, ``3``.
        free: The shape's orientation does not matter (a ball): every grasp suits.
    """

    rotations: NDArray[np.float64]
    approach: NDArray[np.float64]
    free: bool

    def source_approaches(self, obj: SceneObject, limit: int = 4) -> list[NDArray[np.float64]]:
        """Approaches at the object's current pose that are comfortable ones at the target.

        At most ``limit`` of them, all pointing down.
        """
        if self.free:
            return []
        out: list[NDArray[np.float64]] = []
        for r in self.rotations:
            a = obj.rotation @ r.T @ self.approach
            if a[2] < -0.3 and all(float(a @ b) < 0.99 for b in out):
                out.append(a / np.linalg.norm(a))
            if len(out) == limit:
                break
        return out

    def penalty(self, obj: SceneObject, approach: Tensor) -> Tensor:
        """``1 - max_k (R*_k R^T a) . a_good`` for palm approach axes ``B x 3`` (0 for balls)."""
        if self.free:
            return approach.new_zeros(approach.shape[0])
        m = torch.as_tensor(self.rotations @ obj.rotation.T, dtype=approach.dtype)  # K x 3 x 3
        at_target = torch.einsum("kij,bj->bki", m, approach)
        good = torch.as_tensor(self.approach, dtype=approach.dtype)
        return 1.0 - (at_target * good).sum(-1).amax(-1)


def _grasp_frames(
    obj: SceneObject,
    base_xy: NDArray[np.float64],
    config: PlannerConfig,
    tip_radius: float,
    extra: Sequence[NDArray[np.float64]] = (),
) -> list[_GraspFrame]:
    """Candidate grasps chosen by the object's shape: closing axes, both sides, three tilts.

    ``extra`` approach directions (those suiting the placement that follows) come first.
    """
    s = obj.shape
    out_dir = _horizontal(np.append(obj.position[:2] - base_xy, 0.0))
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
            h = _horizontal(np.cross(u, [0.0, 0.0, 1.0]))
            if h is not None:
                axes = [(h, 2 * s.radius)]
    else:
        half = s.half_extents()
        up = int(np.argmax(np.abs(r[2])))
        for k in range(3):
            if k == up:
                continue
            h = _horizontal(r[:, k])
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
                    frames.append(_GraspFrame(a, cc / n, centre, w, k < len(extra)))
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


@dataclasses.dataclass
class _Layout:
    """Where the special configurations are in a batch of configurations, and the margins.

    Attributes:
        pre: Index of the pregrasp (or release).
        back: Index of the approach start (or of the configuration above the release).
        closed: Index of the closed hand (grasp only).
        lift: Index of the configuration after the lift (place only).
        margins: Clearance per configuration, sphere and body, ``C x S x M``.
        held_margins: Clearance per configuration, held point and body, ``C x P x M`` (place).
        arm_margins: Clearance per configuration and arm sphere from the held object (place).
    """

    pre: int
    back: int
    margins: Tensor
    closed: int = -1
    lift: int = -1
    held_margins: Tensor | None = None
    arm_margins: Tensor | None = None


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
        d = self.sdf(centres) - kin.radii[:, None]  # B x C x S x M
        t = {"smooth": smooth}
        t["collision"] = collision_cost(d, lay.margins)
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
    q_dep, _ = _dls_ik(robot, q[None], target, eye, torch.ones(1, 6, dtype=q0.dtype), 10)
    problem.depart = (target[0, :3, 3], q_dep[0, arm:])
    logger.debug("the hand starts next to an object: departing along the approach axis first")
    return q_dep[0]


def _first_occurrence(order: Tensor) -> list[int]:
    """Positions of the first occurrence of each value in ``order``."""
    seen: set[int] = set()
    out = []
    for i, v in enumerate(order.tolist()):
        if v not in seen:
            seen.add(v)
            out.append(i)
    return out


def _pick(order: Tensor, n: int) -> Tensor:
    """The first ``n`` of a ranking, repeated if it is shorter."""
    order = order[:n]
    if len(order) < n:
        order = order.repeat(math.ceil(n / len(order)))[:n]
    return order


def _grasp_seeds(
    kin: _Kinematics,
    obj: SceneObject,
    q_start: Tensor,
    config: PlannerConfig,
    hint: _PlaceHint | None = None,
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
    frames = _grasp_frames(obj, base, config, float(kin.tip_radii.max()), extra)
    n_extra = sum(f.preferred for f in frames)
    guesses = _arm_guesses(robot, q_start, obj.position[:2])  # K x dof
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
    q_pre, res = _dls_ik(robot, torch.stack(inits), tgt_t, eye, rows, config.ik_iterations)
    q_back, _ = _dls_ik(robot, q_pre, torch.as_tensor(np.stack(backs), dtype=dt), eye, rows, 8)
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
    hint: _PlaceHint | None = None,
) -> Iterator[GraspResult]:
    """Optimise the grasp seeds and yield validated results, best first.

    Seeds are ranked by their cost plus, with a placement ``hint``,
    ``config.place_hint_weight`` times :meth:`_PlaceHint.penalty`. Yields failed results too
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

    xs, _ = _run_seeds(xs, problem.cost_fn("final", approach, centre), project, config)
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
    xs, _ = _run_seeds(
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


def _check_q(robot: Robot, q: Tensor, name: str = "q_start") -> Tensor:
    if not isinstance(q, Tensor) or q.shape != (robot.dof,):
        shape = tuple(q.shape) if isinstance(q, Tensor) else type(q).__name__
        raise ValueError(f"{name} must be a tensor of shape ({robot.dof},), got {shape}")
    return q.detach().to(device="cpu", dtype=torch.float64)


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
    with _threads(config.threads):
        first: GraspResult | None = None
        for g in _grasp_candidates(robot, scene, obj, q_start, config):
            if g.ok:
                return g
            first = first or g
    if first is None:
        raise PlanningError(f"plan_grasp: no grasp candidate was produced for {obj!r}")
    return first


# ------------------------------------------------------------------------------------- place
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
        d = self.sdf(centres) - kin.radii[:, None]
        dh = self.sdf(held) - self.pts_r[:, None]
        t = {"smooth": smooth}
        if lay.held_margins is None or lay.arm_margins is None:
            raise PlanningError("place costs: the layout has no margins for the held object")
        t["collision"] = (
            collision_cost(d, lay.margins)
            + collision_cost(dh, lay.held_margins)
            + collision_cost(da, lay.arm_margins)
        )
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
    out, _ = _dls_ik(robot64, q[None], tgt, off, rows, iterations, damping=1e-4, max_step=0.05)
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
    with _threads(config.threads):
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
    guesses = _arm_guesses(kin.robot, q0, target_pose[:2, 3])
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
    q_end, res = _dls_ik(kin.robot, torch.stack(inits), tgt, off, rows, config.ik_iterations)
    above = tgt.clone()
    above[:, 2, 3] += config.approach_height
    q_above, _ = _dls_ik(kin.robot, q_end, above, off, rows, 8)
    lift_t = torch.as_tensor(start_pose, dtype=dt).clone()
    lift_t[2, 3] += config.approach_height
    q_lift, _ = _dls_ik(kin.robot, q0[None], lift_t[None], off[:1], torch.ones(1, 6, dtype=dt), 8)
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
    xs, _ = _run_seeds(xs, problem.cost_fn("final", target_rot), project, config)
    with torch.no_grad():
        total, _ = problem.terms(xs, "final", target_rot)
    keep = _pick(torch.argsort(total, stable=True), config.trajectory_seeds)
    a_lift, a_above, a_end = (x[keep] for x in xs)
    target_rot = target_rot[keep]
    # stage 2: the whole transfer, from the straight line between lift and above the target
    T = config.waypoints
    s = torch.linspace(0.0, 1.0, T - 2, dtype=dt)[:, None]  # waypoints 1 .. T-2
    arm0 = torch.cat([a_lift[:, None] + s[None] * (a_above - a_lift)[:, None], a_end[:, None]], 1)
    (arm_traj,), _ = _run_seeds(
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


# -------------------------------------------------------------------------------- pick-place
def plan_pick_place(
    robot: Robot,
    scene: Scene,
    obj: str,
    target_pose: NDArray[np.float64],
    q_start: Tensor | None = None,
    config: PlannerConfig | None = None,
) -> MotionPlan:
    """Plan picking an object and placing it at a target pose.

    The grasp seeds are validated best first; for each validated grasp (at most
    ``config.grasp_attempts``) the placement is planned, and the first pair that validates is
    returned. Nothing that failed validation is returned as a success.

    Args:
        robot: The robot.
        scene: The scene.
        obj: Name of the object to move (not a tray).
        target_pose: World pose of the object's frame after placing, ``4 x 4``.
        q_start: Start configuration, ``dof`` (default :func:`home_configuration`).
        config: Planner settings.

    Returns:
        The plan; ``success`` false with a ``reason`` if no validated plan was found.

    Raises:
        KeyError: Unknown object.
        ValueError: A tray as ``obj``, or arguments of the wrong shape.
    """
    config = config or PlannerConfig()
    t0 = time.perf_counter()
    target_pose = np.asarray(target_pose, dtype=np.float64)
    if target_pose.shape != (4, 4):
        raise ValueError(f"plan_pick_place: target_pose must be 4 x 4, got {target_pose.shape}")
    clash = _target_clash(scene, obj, target_pose)
    if clash:  # fail before planning the grasp
        empty = torch.empty(0, robot.dof, dtype=robot.dtype, device=robot.device)
        nan = np.full((4, 4), np.nan)
        logger.info("pick-place of %s: %s", obj, clash)
        return MotionPlan(
            success=False,
            reason=clash,
            reach=empty,
            grasp_q=torch.full((robot.dof,), math.nan, dtype=robot.dtype, device=robot.device),
            place=empty,
            palm_T_object=nan,
            placed_pose=nan,
            placement_error=math.inf,
            rotation_error=math.inf,
            costs={},
            seconds=time.perf_counter() - t0,
            validation={},
        )
    with _threads(config.threads):
        grasp: GraspResult | None = None
        place: PlaceResult | None = None
        tried = 0
        base = _robot_as(robot, torch.float64).base_pose[:2, 3].numpy()
        mode, _ = _placement_turns(scene[obj])
        hint = _PlaceHint(
            np.stack(_target_rotations(scene[obj], target_pose)),
            _good_approach(target_pose[:2, 3], base, config.tilt),
            mode == "free",
        )
        for g in _grasp_candidates(robot, scene, obj, q_start, config, hint):
            if grasp is None or (g.ok and not grasp.ok):
                grasp = g
            if not g.ok:
                continue
            grasp = g
            tried += 1
            p = _plan_place(robot, scene, obj, g.grasp_q, g.palm_T_object, target_pose, config)
            if place is None or p.ok or p.placement_error < place.placement_error:
                place = p
            if p.ok or tried >= config.grasp_attempts:
                break
    if grasp is None:
        raise PlanningError(f"plan_pick_place: no grasp candidate was produced for {obj!r}")
    seconds = time.perf_counter() - t0
    costs = {f"grasp/{k}": v for k, v in grasp.costs.items()}
    validation = {"reach": grasp.validation} if grasp.validation is not None else {}
    if place is None:
        logger.info("pick-place of %s failed: %s (%.2f s)", obj, grasp.reason, seconds)
        empty = torch.empty(0, robot.dof, dtype=robot.dtype, device=robot.device)
        return MotionPlan(
            success=False,
            reason=grasp.reason,
            reach=grasp.trajectory,
            grasp_q=grasp.grasp_q,
            place=empty,
            palm_T_object=grasp.palm_T_object,
            placed_pose=np.full((4, 4), np.nan),
            placement_error=math.inf,
            rotation_error=math.inf,
            costs=costs,
            seconds=seconds,
            validation=validation,
        )
    costs.update({f"place/{k}": v for k, v in place.costs.items()})
    if place.validation is not None:
        validation["place"] = place.validation
    reason = "" if place.ok else place.reason
    logger.info(
        "pick-place of %s: %s in %.2f s (placement error %.2f mm)",
        obj,
        "ok" if place.ok else f"failed ({reason})",
        seconds,
        1000 * place.placement_error,
    )
    return MotionPlan(
        success=place.ok and grasp.ok,
        reason=reason,
        reach=grasp.trajectory,
        grasp_q=grasp.grasp_q,
        place=place.trajectory,
        palm_T_object=grasp.palm_T_object,
        placed_pose=place.placed_pose,
        placement_error=place.placement_error,
        rotation_error=place.rotation_error,
        costs=costs,
        seconds=seconds,
        validation=validation,
    )
