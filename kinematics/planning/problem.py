"""What the grasp and the place problems share: the robot as the planner sees it, layouts.

- :class:`_Kinematics`: one FK pass giving the moving sphere proxies, the fingertips and the
  palm of configurations ``N x dof``; :func:`_forward` for ``B x C x dof`` (seeds x
  configurations); :func:`_robot_as`: the robot in the optimisation's dtype (a cached copy);
- :class:`_Layout`: where the special configurations (pregrasp, approach start, closed hand,
  lift) are in a batch of configurations, and the clearance margins of every configuration,
  sphere and body (``_IGNORE``: a pair that is not costed);
- picking the ``B`` best of a ranking of seeds (:func:`_pick`, :func:`_first_occurrence`), the
  check of a start configuration (:func:`_check_q`) and the validator of a scene.

Nothing here is public: the names are the planning package's own, shared by
:mod:`~kinematics.planning.grasp`, :mod:`~kinematics.planning.place` and
:mod:`~kinematics.planning.pick_place`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import weakref

import torch
from torch import Tensor

from kinematics.robot import Robot
from kinematics.self_collision import (
    SelfCollisionSpheres,
    self_collision_spheres,
    sphere_gap,
)
from kinematics.validate import TrajectoryValidator
from scenegen.scene import Scene

__all__: list[str] = []

_IGNORE = -1.0  # a margin below any signed distance that occurs: the pair is not costed

_COPIES: weakref.WeakKeyDictionary[Robot, dict[torch.dtype, Robot]] = weakref.WeakKeyDictionary()


_BROAD_SLACK = 1e-3
"""Slack (m) of the self-collision broad phase, far above ``cdist``'s float32 rounding."""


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
        # self-collision: the sphere pairs of kinematics.self_collision among the moving spheres
        pairs = self_collision_spheres(robot)
        at = torch.full((len(robot.sphere_radii),), -1, dtype=torch.long)
        at[idx.cpu()] = torch.arange(len(idx))
        first, second = at[pairs.first.cpu()], at[pairs.second.cpu()]
        keep = (first >= 0) & (second >= 0)
        self.self_pairs = SelfCollisionSpheres(
            first=first[keep].to(robot.device),
            second=second[keep].to(robot.device),
            link_pairs=pairs.link_pairs,
            rest_distance=pairs.rest_distance[keep.to(pairs.rest_distance.device)],
        )
        S = len(self.radii)
        self._pair_cells = self.self_pairs.first * S + self.self_pairs.second  # in S x S
        self._pair_reach = self.radii[self.self_pairs.first] + self.radii[self.self_pairs.second]

    def self_collision(self, centres: Tensor, margin: float) -> Tensor:
        """Self-collision cost of moving sphere centres ``B x ... x S x 3``, shape ``B``.

        :func:`~kinematics.planning.costs.collision_cost` of the sphere-pair distances
        (:func:`kinematics.self_collision.self_collision_distance`) with the margin ``margin``,
        but no pair asked to be clearer than it is at rest. Every pair's distance is computed
        without a graph first (``cdist``); only the pairs within their margin (plus
        :data:`_BROAD_SLACK` for its rounding) are evaluated again exactly, with one: the others
        add exactly zero to the cost and its gradient.
        """
        pairs = self.self_pairs
        mg = torch.clamp(pairs.rest_distance, max=margin)
        B, S = centres.shape[0], centres.shape[-2]
        flat = centres.reshape(-1, S, 3)
        with torch.no_grad():  # the pairs that may be closer than their margin, generously
            near = torch.cdist(flat, flat).flatten(1)[:, self._pair_cells] - self._pair_reach
            hit = torch.nonzero(near < mg + _BROAD_SLACK)
        row, k = hit[:, 0], hit[:, 1]
        i, j = pairs.first[k], pairs.second[k]
        gap = sphere_gap(flat[row, i], flat[row, j], self.radii[i], self.radii[j])
        c = torch.relu(mg[k] - gap).square()
        per_entry = flat.shape[0] // B
        return c.new_zeros(B).index_add(0, torch.div(row, per_entry, rounding_mode="floor"), c)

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


def _forward(kin: _Kinematics, allq: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Forward kinematics of configurations ``B x C x dof`` (seeds x waypoints).

    Returns sphere centres ``B x C x S x 3``, fingertips ``B x C x F x 3`` and palm poses
    ``B x C x 4 x 4``.
    """
    B, C = allq.shape[:2]
    centres, tips, palm = kin(allq.reshape(B * C, -1))
    return centres.reshape(B, C, -1, 3), tips.reshape(B, C, -1, 3), palm.reshape(B, C, 4, 4)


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


def _check_q(robot: Robot, q: Tensor, name: str = "q_start") -> Tensor:
    if not isinstance(q, Tensor) or q.shape != (robot.dof,):
        shape = tuple(q.shape) if isinstance(q, Tensor) else type(q).__name__
        raise ValueError(f"{name} must be a tensor of shape ({robot.dof},), got {shape}")
    return q.detach().to(device="cpu", dtype=torch.float64)


def _validator(robot64: Robot, scene: Scene) -> TrajectoryValidator:
    return TrajectoryValidator(robot64, scene)
