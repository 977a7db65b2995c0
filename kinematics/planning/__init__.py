"""Pick-and-place planning by batched gradient-based optimisation of joint-space trajectories.

Paper, section 3.2: "the pregrasp (hand and finger poses before closing fingers) and reaching
trajectory to the pregrasp are jointly optimized; the objective function includes cost terms for
trajectory length and collision and joint limit avoidance during the trajectory as well as cost
terms for the relative wrist-to-object pose, finger tips to surface distances, and opposedness of
finger tips of the final pregrasp. [...] The placing trajectories are similarly optimized, with
cost terms reflecting the desired final placement of the object." The paper uses a banded
Gauss-Newton solver; here every cost is a differentiable torch expression and many initial
guesses (seeds) are optimised together, as one ``B x T x dof`` tensor, by a batched L-BFGS
(:func:`kinematics.optim.lbfgs`; Adam is available as :attr:`PlannerConfig.optimizer`
``= "adam"``).

The modules of the package:

- :mod:`~kinematics.planning.config`: :class:`PlannerConfig` and the :class:`CostWeights`;
- :mod:`~kinematics.planning.records`: the results :class:`GraspResult`, :class:`PlaceResult`
  and :class:`MotionPlan`;
- :mod:`~kinematics.planning.costs`: the cost terms and their maths;
- :mod:`~kinematics.planning.problem`: what the grasp and the place problems share (the
  planner's view of the robot, the layout of configurations and margins, seed picking);
- :mod:`~kinematics.planning.grasp`: grasp frames, hand shapes, the grasp problem,
  :func:`plan_grasp`;
- :mod:`~kinematics.planning.place`: the place problem, :func:`plan_place`;
- :mod:`~kinematics.planning.hint`: what a grasp needs to know about the placement that follows
  (split approaches for a face change);
- :mod:`~kinematics.planning.pick_place`: :func:`plan_pick_place`, a grasp and a placement that
  suits it;
- :mod:`~kinematics.planning.regrasp`: turning an object onto another face through an
  intermediate placement (:func:`~kinematics.planning.regrasp.plan_regrasp`);
- :mod:`~kinematics.planning.goals`: the goals the robot refuses before any motion or does not
  build (:func:`~kinematics.planning.goals.check_goals`,
  :func:`~kinematics.planning.goals.goal_problems`).

The optimisers are in :mod:`kinematics.optim`, the damped-least-squares warm start and the start
configuration (:func:`~kinematics.ik.home_configuration`, re-exported here) in
:mod:`kinematics.ik`. What a planner is to the builder (:func:`kinematics.build.build`) is
:data:`Planner`, and what the execution reads of its plans :class:`PlanLike`.

Shapes (letters of every docstring of the package): ``B`` seeds optimised together, ``T``
waypoints of a trajectory (the first is the fixed start), ``dof`` joints of the robot (arm then
hand), ``S`` sphere proxies of the robot, ``F`` fingertips, ``M`` bodies of a
:class:`~kinematics.sdf.SceneSDF` (objects then the table), ``P`` proxy points of a held object.
Metres, radians, world frame z up; poses are ``4 x 4`` local-to-world matrices.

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

from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from kinematics.ik import HOME_ARM, home_configuration
from kinematics.planning.config import CostWeights, PlannerConfig
from kinematics.planning.costs import (
    collision_cost,
    limit_cost,
    object_proxies,
    opposedness_cost,
    rotation_error,
    smoothness_cost,
    surface_normals,
)
from kinematics.planning.grasp import plan_grasp
from kinematics.planning.pick_place import plan_pick_place
from kinematics.planning.place import plan_place
from kinematics.planning.records import GraspResult, MotionPlan, PlaceResult

__all__ = [
    "HOME_ARM",
    "CostWeights",
    "GraspResult",
    "MotionPlan",
    "PlaceResult",
    "PlanLike",
    "Planner",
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


class PlanLike(Protocol):
    """What :func:`kinematics.execution.execute` reads of a :class:`MotionPlan`."""

    success: bool
    reason: str
    placed_pose: NDArray[np.float64]
    seconds: float


Planner = Callable[..., PlanLike]
"""A pick-and-place planner as :func:`kinematics.build.build` calls it:
``planner(robot, scene, obj, target_pose[, config=...]) -> PlanLike``, such as
:func:`plan_pick_place`."""
