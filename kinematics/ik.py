"""Inverse kinematics of the arm: damped least squares, batched, and the start configuration.

:func:`dls_ik` moves a frame fixed to the palm onto target poses, many configurations at once,
by damped least squares on the arm joints (``dq = J^T (J J^T + lambda^2 I)^-1 e`` with the
residual rows weighted, the step capped and ``q`` clamped into the joint limits after every
iteration); the planner warm-starts its seeds with it from the :func:`arm_guesses`.
:func:`home_configuration` is the default start of a plan (:data:`HOME_ARM` for the shipped arm).

Why not ``pytorch_kinematics.PseudoInverseIK``: on the workspace points of the IK test (18
points x 3 approaches as full palm poses, 60 iterations, float64, one thread) it solved 32 of 54
in 0.22 s from two shared retry configurations where :func:`dls_ik` solved 28 of 54 in 0.48 s
from two warm starts per problem, but it takes one set of retry configurations for all problems,
not a warm start per problem, and no per-problem residual weights (the planner starts every seed
from its own guess, chains solves from earlier ones and frees the rotation of a ball), and
swapping it in would change every plan; so the planner keeps its own.

Shapes: ``B`` configurations solved together, ``dof`` joints (arm then hand), ``K`` guesses.
Metres, radians, world frame; poses are ``4 x 4`` local-to-world matrices.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from kinematics.robot import DEFAULT_ARM_JOINTS, Robot

__all__ = ["HOME_ARM", "arm_guesses", "dls_ik", "home_configuration"]

HOME_ARM = (0.0, 0.2, 0.0, 1.6, 0.0, 1.3, 0.0)
"""Arm joints of the home configuration of the shipped robot: the palm about 0.48 m above the
middle of the table, pointing down (the hand joints are 0, fingers straight)."""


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


_SETTLED = 1e-7
"""Largest joint change (rad) of an iteration after which :func:`dls_ik` stops early."""


def dls_ik(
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
        iterations: Iterations at most; it stops early once no joint of any row moves by
            more than 1e-7 rad in an iteration.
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
    settled = False
    for it in range(iterations + 1):
        jac, palm = robot.jacobian_and_pose(q, robot.palm_name)  # one forward pass
        frame = palm @ offset
        pos = target[:, :3, 3] - frame[:, :3, 3]
        err = torch.cat([pos, _rot_error(frame[:, :3, :3], target[:, :3, :3])], -1) * rows
        if it == iterations or settled:  # the residual at the last configuration
            break
        jac = jac[:, :, :arm]  # B x 6 x arm
        lever = (frame[:, :3, 3] - palm[:, :3, 3])[:, :, None].expand_as(jac[:, 3:])
        lin = jac[:, :3] - torch.linalg.cross(lever, jac[:, 3:], dim=1)  # velocity of the frame
        task = torch.cat([lin, jac[:, 3:]], 1) * rows[:, :, None]
        step = task.transpose(1, 2) @ torch.linalg.solve(
            task @ task.transpose(1, 2) + damping**2 * eye, err[..., None]
        )
        step = step[..., 0]
        scale = (max_step / step.abs().amax(-1, keepdim=True).clamp(min=1e-12)).clamp(max=1.0)
        new = torch.clamp(q[:, :arm] + step * scale, lo, hi)
        # the next steps would move nothing: take the residual and stop
        settled = not len(q) or float((new - q[:, :arm]).abs().max()) < _SETTLED
        q[:, :arm] = new
    return q, err.norm(dim=-1)


def arm_guesses(robot: Robot, q_start: Tensor, xy: NDArray[np.float64]) -> Tensor:
    """Initial arm configurations for IK towards a point of the table.

    The start itself and, for the shipped arm, two elbow poses turned towards the point (for
    another robot: two random configurations, seed 1); the hand joints are those of the start.

    Args:
        robot: The robot.
        q_start: The start configuration, ``dof``.
        xy: The point, world ``x, y`` (m).

    Returns:
        ``K x dof`` configurations within the joint limits (``K = 3``).
    """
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
