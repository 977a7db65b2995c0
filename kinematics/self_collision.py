"""Self-collision of the robot: which of its links may collide, and how close their spheres are.

Which pairs: the URDF's structure decides, nothing is tuned by hand. Links joined by a fixed
joint form one rigid body (``arm_link7`` + ``palm`` + the thumb's ``finger3_knuckle``,
``fingerK_distal`` + ``fingerK_tip``): they never move against each other. Two rigid bodies joined
directly by a moving joint are adjacent: their geometry meets at the joint by design (a link's
cylinder starts inside its parent's joint ball) and is excluded. Every other pair of links that
both carry collision geometry may collide (:func:`self_collision_pairs`); the validator
(:mod:`kinematics.validate`) checks exactly these pairs on the exact primitives.

The cost: the planner sees the links as sphere proxies
(:attr:`kinematics.robot.Robot.sphere_radii`), conservative, larger than the primitives they
cover, so spheres of two
allowed links that sit close by design, beside a joint shared through one short link between
them, overlap although the exact geometry is free. The sphere pairs of
:func:`self_collision_spheres` are therefore the sphere pairs of the allowed link pairs that are
*disjoint at the rest configuration* (every joint 0, clamped into its limits: the arm straight up,
the fingers straight; free of self-collision on the exact geometry, the nearest links 20 mm
apart): a sphere pair that overlaps there is left out, the others all count, and their distances
at rest come with them (:attr:`SelfCollisionSpheres.rest_distance`). This is a rule, not a list:
it keeps every pair that a joint can bring together except those already touching at rest, which
are the ones that move least against each other, and the exact check still sees those links.

Measured on the shipped robot: 178 link pairs, 1880 sphere pairs, 3 left out: the palm's upper
sphere with the first sphere of ``finger1_proximal`` and of ``finger2_proximal`` (11 mm overlap;
the 2 cm knuckle is between them), and the top sphere of ``arm_link5`` with the sphere of
``arm_link7`` (12 mm overlap; the 6 cm ``arm_link6`` is between them). The nearest kept pair is
1.0 mm apart at rest (the palm and a proximal link), 1.0 mm at the home configuration
(:data:`kinematics.planning.HOME_ARM`, hand zeros) and 0.4 mm in the planner's most closed grasp
hand shape (fingertip span 0) at home: with margin 0 the cost is zero at all of them. A margin
above those clearances makes the cost positive at rest for those pairs; use a per-pair margin
``torch.clamp(pairs.rest_distance, max=margin)`` (no pair is asked to be clearer than at rest) or
a margin of at most 0.4 mm.

The wrist folds into the forearm: at a wrist pitch ``|q[5]|`` beyond ``pi / 2`` (the URDF allows
2.09 rad) ``arm_link7`` overlaps ``arm_link5`` on the exact geometry (``arm_link7`` starts 6 cm
above the wrist joint, the forearm's radius; 2.2 mm apart at the home pitch 1.3 rad). Even
without the left-out pair, the kept spheres of these links meet from 1.50 rad, so the cost sees
it first.

Shapes (letters used in every docstring of this module):

- ``L``: links of :attr:`kinematics.robot.Robot.link_names`; ``S``: sphere proxies of the robot.
- ``P``: allowed link pairs; ``Pp``: sphere pairs of the cost.
- ``...``: any leading batch dimensions (configurations, seeds x waypoints).

Example:
    >>> from kinematics.robot import Robot
    >>> robot = Robot.default()
    >>> pairs = self_collision_spheres(robot)
    >>> q = torch.zeros(2, robot.dof, dtype=torch.float64)
    >>> d = self_collision_distance(robot.sphere_centres(q), robot.sphere_radii, pairs)
    >>> d.shape == (2, len(pairs))
    True
    >>> bool((d > 0).all())
    True
"""

from __future__ import annotations

import dataclasses
import weakref

import torch
from torch import Tensor

from kinematics.robot import Robot
from kinematics.urdf import UrdfTree, parse_urdf

__all__ = [
    "SelfCollisionSpheres",
    "rigid_bodies",
    "self_collision_distance",
    "self_collision_pairs",
    "self_collision_spheres",
    "sphere_gap",
]


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class SelfCollisionSpheres:
    """The sphere pairs of the self-collision cost.

    Attributes:
        first: Index into the robot's spheres (``S``) of the first sphere of each pair, long,
            shape ``Pp``.
        second: Index of the second sphere, long, shape ``Pp``; its link comes after the first's
            in :attr:`kinematics.robot.Robot.link_names`.
        link_pairs: The allowed link pairs, as :func:`self_collision_pairs` gives them (``P``).
        rest_distance: Distance of each pair at the rest configuration (every joint 0, clamped
            into its limits), metres, all positive, shape ``Pp``: a per-pair margin
            ``torch.clamp(rest_distance, max=margin)`` leaves the cost zero at rest.
    """

    first: Tensor
    second: Tensor
    link_pairs: tuple[tuple[int, int], ...]
    rest_distance: Tensor

    def __len__(self) -> int:
        """Number of sphere pairs ``Pp``."""
        return int(self.first.shape[0])


_TABLES: weakref.WeakKeyDictionary[
    Robot, dict[tuple[torch.dtype, torch.device], SelfCollisionSpheres]
] = weakref.WeakKeyDictionary()
_BODIES: weakref.WeakKeyDictionary[Robot, tuple[tuple[int, ...], frozenset[tuple[int, int]]]] = (
    weakref.WeakKeyDictionary()
)


def _tree(robot: Robot, urdf: str | None) -> UrdfTree:
    """The parsed URDF: of ``urdf`` when given, else the one the robot was built from.

    (:attr:`kinematics.robot.Robot.urdf`).
    """
    if urdf is not None:
        return parse_urdf(urdf, "<urdf text>")
    return robot.urdf


def _structure(
    robot: Robot, urdf: str | None
) -> tuple[tuple[int, ...], frozenset[tuple[int, int]]]:
    """Rigid body of each link (``L``) and the adjacent body pairs ``(a, b)``, ``a < b``."""
    if urdf is None and robot in _BODIES:
        return _BODIES[robot]
    tree = _tree(robot, urdf)
    joints = [(j.type, p, child) for child, (j, p) in tree.parent.items()]
    root = {name: name for name in set(tree.links) | set(robot.link_names)}

    def find(name: str) -> str:
        while root[name] != name:
            root[name] = root[root[name]]
            name = root[name]
        return name

    for kind, parent, child in joints:
        if kind == "fixed":
            root[find(child)] = find(parent)
    # number the bodies in the order of their first link in robot.link_names
    number: dict[str, int] = {}
    for link in robot.link_names:
        number.setdefault(find(link), len(number))
    bodies = tuple(number[find(link)] for link in robot.link_names)
    adjacent = set()
    for kind, parent, child in joints:
        a, b = find(parent), find(child)
        if kind != "fixed" and a in number and b in number:
            adjacent.add((min(number[a], number[b]), max(number[a], number[b])))
    out = (bodies, frozenset(adjacent))
    if urdf is None:
        _BODIES[robot] = out
    return out


def rigid_bodies(robot: Robot, urdf: str | None = None) -> tuple[int, ...]:
    """Which rigid body each link belongs to: links joined by fixed joints share a number.

    Args:
        robot: The robot.
        urdf: Its URDF text; by default the one it was loaded from.

    Returns:
        A body number per link of :attr:`Robot.link_names` (``L``), numbered from 0 in the order
        of the bodies' first links.

    Raises:
        RobotDescriptionError: ``urdf`` does not parse.
    """
    return _structure(robot, urdf)[0]


def self_collision_pairs(robot: Robot, urdf: str | None = None) -> tuple[tuple[int, int], ...]:
    """The link pairs that may collide with each other.

    A pair is allowed when both links carry collision geometry, they belong to different rigid
    bodies (fixed joints weld links into one body) and no moving joint joins their two bodies
    directly.

    Args:
        robot: The robot.
        urdf: Its URDF text; by default the one it was loaded from.

    Returns:
        Pairs ``(i, j)``, ``i < j``, of indices into :attr:`Robot.link_names`, sorted (``P``).

    Raises:
        RobotDescriptionError: ``urdf`` does not parse.
    """
    bodies, adjacent = _structure(robot, urdf)
    geometry = robot.collision_geometry()
    solid = [i for i, name in enumerate(robot.link_names) if geometry[name]]
    return tuple(
        (i, j)
        for k, i in enumerate(solid)
        for j in solid[k + 1 :]
        if bodies[i] != bodies[j]
        and (min(bodies[i], bodies[j]), max(bodies[i], bodies[j])) not in adjacent
    )


def self_collision_distance(centres: Tensor, radii: Tensor, pairs: SelfCollisionSpheres) -> Tensor:
    """Signed surface distances of the sphere pairs: ``|c_i - c_j| - r_i - r_j``.

    Differentiable with respect to ``centres`` (and ``radii``); negative where spheres overlap.
    Feed it to the planner's squared-violation cost (``collision_cost(distance, margin)`` of
    :mod:`kinematics.planning`) for a self-collision cost.

    Args:
        centres: Sphere centres, ``... x S x 3`` (e.g. :meth:`Robot.sphere_centres`).
        radii: Sphere radii, ``S`` (:attr:`Robot.sphere_radii`).
        pairs: The sphere pairs (:func:`self_collision_spheres`), on the device of ``centres``.

    Returns:
        Distances in metres, ``... x Pp``.
    """
    return sphere_gap(
        centres[..., pairs.first, :],
        centres[..., pairs.second, :],
        radii[pairs.first],
        radii[pairs.second],
    )


def sphere_gap(c1: Tensor, c2: Tensor, r1: Tensor, r2: Tensor) -> Tensor:
    """Signed surface distance of two spheres, ``|c1 - c2| - r1 - r2``.

    The norm has a finite gradient at coincident centres (a clamp that bites below 1e-12 m^2).

    Args:
        c1: Centres of the first spheres, ``... x 3``.
        c2: Centres of the second spheres, ``... x 3``.
        r1: Radii of the first spheres, broadcastable to ``...``.
        r2: Radii of the second spheres, broadcastable to ``...``.

    Returns:
        Distances, ``...``; negative where the spheres overlap.
    """
    return (c1 - c2).square().sum(-1).clamp_min(1e-24).sqrt() - r1 - r2


def self_collision_spheres(
    robot: Robot, dtype: torch.dtype | None = None, device: torch.device | str | None = None
) -> SelfCollisionSpheres:
    """The sphere pairs of the self-collision cost, cached per robot, dtype and device.

    The sphere pairs of the links of :func:`self_collision_pairs`, less those that overlap at
    the rest configuration (every joint 0, clamped into its limits; see the module docstring).

    Args:
        robot: The robot.
        dtype: Floating dtype of :attr:`SelfCollisionSpheres.rest_distance`; by default the
            robot's.
        device: Device of the tensors; by default the robot's.

    Returns:
        The pairs; indices refer to the robot's ``S`` spheres (:attr:`Robot.sphere_radii`).
    """
    dtype = robot.dtype if dtype is None else dtype
    device = robot.device if device is None else torch.device(device)
    tables = _TABLES.setdefault(robot, {})
    if (dtype, device) not in tables:
        links = robot.sphere_links.cpu()
        pairs = self_collision_pairs(robot)
        first, second = [torch.zeros(0, dtype=torch.long)], [torch.zeros(0, dtype=torch.long)]
        for i, j in pairs:
            a = torch.nonzero(links == i).flatten()
            b = torch.nonzero(links == j).flatten()
            first.append(a.repeat_interleave(len(b)))
            second.append(b.repeat(len(a)))
        a, b = torch.cat(first), torch.cat(second)
        rest = torch.clamp(torch.zeros_like(robot.lower), robot.lower, robot.upper)
        with torch.no_grad():
            centres = robot.sphere_centres(rest).cpu().double()
        radii = robot.sphere_radii.cpu().double()
        every = SelfCollisionSpheres(first=a, second=b, link_pairs=pairs, rest_distance=radii[a])
        d = self_collision_distance(centres, radii, every)
        keep = d > 0.0
        tables[(dtype, device)] = SelfCollisionSpheres(
            first=a[keep].to(device),
            second=b[keep].to(device),
            link_pairs=pairs,
            rest_distance=d[keep].to(dtype=dtype, device=device),
        )
    return tables[(dtype, device)]
