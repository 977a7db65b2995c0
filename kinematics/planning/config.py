"""Settings of the planner: :class:`PlannerConfig` and the :class:`CostWeights` of its terms.

The terms themselves are described in :mod:`kinematics.planning.costs` (their maths),
:mod:`kinematics.planning.grasp` and :mod:`kinematics.planning.place` (what each phase costs).
"""

from __future__ import annotations

import dataclasses
import math

import torch

__all__ = ["CostWeights", "PlannerConfig"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class CostWeights:
    """Weights of the cost terms (see :mod:`kinematics.planning.grasp` and ``place``).

    Attributes:
        smooth: Squared joint steps between waypoints (rad^-2).
        collision: Squared margin violations of sphere proxies and proxy points (m^-2).
        self_collision: Squared margin violations between sphere proxies of links that may
            collide with each other (:mod:`kinematics.self_collision`, m^-2).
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
    self_collision: float = 2.0e4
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
        self_margin: Clearance the robot's links keep from each other (m); no sphere pair is
            asked to be clearer than it is at rest (:mod:`kinematics.self_collision`).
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
        ik_iterations: Damped-least-squares iterations of the warm start at most.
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
        budgets: Fractions of the optimisation budget (``seeds``, ``iterations``,
            ``trajectory_seeds``, ``trajectory_iterations``) that
            :func:`~kinematics.planning.plan_pick_place` tries in turn until a plan validates:
            by default half of it first, the whole of it for the queries that half cannot
            plan (``benchmarks/pick_place.py``: the median time falls by about half at the
            same success). ``(1.0,)`` plans with the whole budget at once.
    """

    waypoints: int = 10
    seeds: int = 16
    iterations: int = 22
    lr: float = 0.02
    trajectory_seeds: int = 4
    trajectory_iterations: int = 15
    trajectory_lr: float = 0.01
    margin: float = 0.015
    self_margin: float = 0.005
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
    ik_iterations: int = 15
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
    budgets: tuple[float, ...] = (0.5, 1.0)

    def __post_init__(self) -> None:
        if self.waypoints < 4:
            raise ValueError(f"PlannerConfig: waypoints must be >= 4, got {self.waypoints}")
        if self.seeds < 1 or self.iterations < 1:
            raise ValueError("PlannerConfig: seeds and iterations must be >= 1")
        if not self.dtype.is_floating_point:
            raise ValueError(f"PlannerConfig: dtype must be floating, got {self.dtype}")
        if not self.budgets or not all(0.0 < b <= 1.0 for b in self.budgets):
            raise ValueError(
                f"PlannerConfig: budgets must be fractions in (0, 1], got {self.budgets}"
            )
        if self.optimizer not in ("lbfgs", "adam"):
            raise ValueError(
                f"PlannerConfig: optimizer must be 'lbfgs' or 'adam', got {self.optimizer!r}"
            )

    def scaled(self, fraction: float) -> PlannerConfig:
        """This configuration with a fraction of its optimisation budget (see ``budgets``).

        Args:
            fraction: In ``(0, 1]``; seeds and iterations are rounded, at least 1 each.

        Returns:
            A configuration with ``budgets=(1.0,)``.
        """

        def part(n: int) -> int:
            return max(1, round(n * fraction))

        return dataclasses.replace(
            self,
            seeds=part(self.seeds),
            iterations=part(self.iterations),
            trajectory_seeds=part(self.trajectory_seeds),
            trajectory_iterations=part(self.trajectory_iterations),
            budgets=(1.0,),
        )
