"""The cost terms of the planner and their maths, each a differentiable torch expression.

With ``d_sm(q) = phi_m(c_s(q)) - r_s`` the surface distance of sphere ``s`` of the robot at
configuration ``q`` to body ``m`` of a :class:`~kinematics.sdf.SceneSDF`:

- length / smoothness (:func:`smoothness_cost`) ``sum_t |q_{t+1} - q_t|^2``;
- collision (:func:`collision_cost`) ``sum relu(mu_{tsm} - d_sm(q_t))^2``, margin ``mu`` per
  configuration, sphere and body (:attr:`~kinematics.planning.PlannerConfig.margin`, less near
  what is grasped or released; a margin of ``-1`` switches a pair off);
- joint limits (:func:`limit_cost`) ``sum relu(l + delta - q)^2 + relu(q - u + delta)^2``; after
  every step ``q`` is also projected into ``[l, u]``, so limits are never violated;
- opposedness (:func:`opposedness_cost`) ``|sum_i w_i n_i|^2 / (sum_i w_i)^2``,
  ``n_i = grad phi_o(f_i) / |grad phi_o|`` the outward unit normals at the fingertips
  (:func:`surface_normals`: autograd of the SDF, differentiated again for the gradient): zero
  when the weighted normals cancel, a force-closure-like condition. With the default weights
  ``(0.5, 0.5, 1)`` the thumb (the third fingertip of the shipped hand) opposes the two fingers;
- placement rotation up to the shape's symmetries (:func:`rotation_error`, the half turns of
  :func:`_placement_turns`); a carried object is represented by the points of
  :func:`object_proxies`.

Shapes: ``B`` seeds (always the first dimension), ``T`` waypoints, ``dof`` joints, ``F``
fingertips, ``P`` points.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from scenegen.scene import SceneObject
from scenegen.shapes import Ball, Box, Cylinder, Tray

__all__ = [
    "collision_cost",
    "limit_cost",
    "object_proxies",
    "opposedness_cost",
    "rotation_error",
    "smoothness_cost",
    "sparse_collision_cost",
    "surface_normals",
]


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


def sparse_collision_cost(
    distance: Callable[[Tensor], Tensor], points: Tensor, radii: Tensor, margin: Tensor
) -> Tensor:
    """:func:`collision_cost` of sphere-to-body distances, differentiated only where it bites.

    The same value and gradient as
    ``collision_cost(distance(points) - radii[..., None], margin)``: the distances of every
    sphere are computed once without a graph, and only the spheres with a margin violation
    against some body are evaluated again with one. A sphere clear of every body by its margin
    adds exactly zero to the cost and to its gradient, and in a plan most are (the robot keeps
    ``margin`` from everything it does not touch), so the backward pass shrinks with them.

    Args:
        distance: Signed distances of points to the ``M`` bodies, ``... x P x 3 -> ... x P x M``
            (a :class:`~kinematics.sdf.SceneSDF` with unbatched poses).
        points: Sphere centres, ``B x ... x P x 3``.
        radii: Sphere radii, broadcastable to ``B x ... x P``.
        margin: Required clearance, broadcastable to ``B x ... x P x M``; ``-1`` or less
            switches a pair off.

    Returns:
        ``sum relu(margin - (distance - radius))^2`` per batch entry, ``B``.
    """
    B = points.shape[0]
    with torch.no_grad():
        d0 = distance(points) - radii[..., None]
        mg = margin.expand(d0.shape)
        hit = torch.nonzero((d0 < mg).any(-1).reshape(-1)).flatten()  # rows of B ... P
    per_entry = hit.new_tensor(d0[0, ..., 0].numel())
    flat = points.reshape(-1, 3)[hit]
    r = radii.expand(d0.shape[:-1]).reshape(-1)[hit]
    d = distance(flat[None])[0] - r[:, None]  # hits x M
    c = torch.relu(mg.reshape(-1, mg.shape[-1])[hit] - d).square().sum(-1)
    return c.new_zeros(B).index_add(0, torch.div(hit, per_entry, rounding_mode="floor"), c)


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
