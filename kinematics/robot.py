"""The robot: a URDF description with batched, differentiable forward kinematics.

:class:`Robot` wraps the full kinematic tree of a URDF (an arm followed by a hand with several
fingers) built by pytorch-kinematics. Its joint vector is the arm joints followed by the hand
joints, in the order given when it was loaded; URDF ``<mimic>`` joints (the shared knuckle of the
shipped hand) are not part of it but follow their master joint, ``q_mimic = m * q_master + c``.
The URDF is read and checked by :mod:`kinematics.urdf`.

Shapes (letters used in every docstring of this module):

- ``B``: joint configurations evaluated together (the batch; always the first dimension).
- ``dof``: independent joints, arm then hand (``dof = arm_dof + hand_dof``).
- ``L``: links whose poses :meth:`Robot.forward` returns (:attr:`Robot.link_names`).
- ``F``: fingertip links; ``S``: sphere proxies.

Conventions: metres and radians, world frame z up (the table top of :mod:`scenegen` is the plane
``z = 0``), poses are homogeneous ``4 x 4`` matrices mapping link to world coordinates, Jacobians
are geometric, ``6 x dof`` with the linear velocity of the link origin first and the angular
velocity second, both in world coordinates.

Sphere proxies: every collision primitive of a link is covered by spheres. A ball is its own
proxy. A cylinder of radius ``r`` and length ``l`` gets ``n = ceil(l / r)`` (at most 8) spheres
centred on its axis at the middles of ``n`` equal sections, each of radius
``sqrt(r**2 + (l / (2 n))**2)``: a sphere through the rims of its section, so the union contains
the cylinder. A box is cut into near-cubic cells (``round(s_i / s_min)`` cells along side ``s_i``,
at most 8) and each cell gets its circumscribed sphere. Proxies are therefore conservative: every
point of a primitive lies in some sphere of its link.

Precision: pytorch-kinematics parses the URDF origins in float32 and converts them, so the fixed
transforms of a float64 robot carry float32 rounding (about ``1e-8`` m); its kinematics are then
exactly those of that model, in float64 arithmetic.

Example:
    >>> import torch
    >>> from kinematics.robot import Robot
    >>> robot = Robot.default()
    >>> robot.dof, robot.arm_dof, robot.hand_dof
    (14, 7, 7)
    >>> q = torch.zeros(5, robot.dof, dtype=torch.float64)
    >>> robot.forward(q).shape == (5, len(robot.link_names), 4, 4)
    True
    >>> robot.fingertips(q).shape
    torch.Size([5, 3, 3])
    >>> robot.jacobian(q, "palm").shape
    torch.Size([5, 6, 14])
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytorch_kinematics as pk
import torch
from torch import Tensor

from kinematics.errors import RobotDescriptionError
from kinematics.urdf import (
    CollisionPrimitive,
    UrdfTree,
    descendants,
    find_base,
    link_primitives,
    parse_urdf,
    resolve_mimic,
    sphere_cover,
    urdf_warnings_to_log,
)

__all__ = [
    "DEFAULT_ARM_JOINTS",
    "DEFAULT_FINGERTIPS",
    "DEFAULT_HAND_JOINTS",
    "DEFAULT_PALM",
    "DEFAULT_URDF",
    "Robot",
]

logger = logging.getLogger(__name__)

DEFAULT_URDF = "arm_hand.urdf"
"""File name of the shipped description inside the package :mod:`kinematics.assets`."""

DEFAULT_ARM_JOINTS = tuple(f"arm_joint_{i}" for i in range(1, 8))
"""The 7 arm joints of the shipped robot, shoulder to wrist (roll, pitch, roll, ...)."""

DEFAULT_HAND_JOINTS = (
    "finger1_knuckle",
    "finger1_proximal",
    "finger1_distal",
    "finger2_proximal",
    "finger2_distal",
    "finger3_proximal",
    "finger3_distal",
)
"""The 7 hand joints of the shipped robot (``finger2_knuckle`` mimics ``finger1_knuckle``)."""

DEFAULT_FINGERTIPS = ("finger1_tip", "finger2_tip", "finger3_tip")
"""Fingertip links of the shipped robot; finger3 is the thumb."""

DEFAULT_PALM = "palm"
"""Palm link of the shipped robot: centre of the palm face, z axis the approach direction."""


class Robot:
    """A robot arm with a multi-finger hand, with batched differentiable forward kinematics.

    Build one with :meth:`default` (the shipped 7-DoF arm with a 7-DoF three-finger hand) or
    :meth:`from_urdf`. All methods take joint configurations ``q`` of shape ``B x dof`` (or
    ``dof``, then the batch dimension is dropped from the result) with the robot's dtype and
    device, and are differentiable with respect to ``q``.

    Attributes:
        name: Robot name from the URDF.
        source: The URDF file it was loaded from, or ``"<urdf text>"``.
        joint_names: The ``dof`` independent joints: arm joints, then hand joints.
        arm_joint_names: The arm joints.
        hand_joint_names: The hand joints.
        link_names: The ``L`` links whose poses :meth:`forward` returns: the base and every link
            below it, in the breadth-first order of pytorch-kinematics.
        base_name: The base link: the URDF root, or its first link with collision geometry when
            the root is a bare frame such as ``world``.
        fingertip_names: The ``F`` fingertip links.
        palm_name: The palm link.
        urdf: The parsed description it was built from (links, joints, parents).
    """

    def __init__(
        self,
        tree: UrdfTree,
        arm_joints: Sequence[str],
        hand_joints: Sequence[str],
        fingertips: Sequence[str],
        palm: str,
        dtype: torch.dtype,
        device: torch.device | str,
    ) -> None:
        """Use :meth:`default` or :meth:`from_urdf` instead."""
        self.name = tree.name
        self.source = tree.source
        self.urdf = tree
        self.arm_joint_names = tuple(arm_joints)
        self.hand_joint_names = tuple(hand_joints)
        self.joint_names = self.arm_joint_names + self.hand_joint_names
        self.fingertip_names = tuple(fingertips)
        self.palm_name = palm

        with urdf_warnings_to_log():
            try:
                chain = pk.build_chain_from_urdf(tree.text)
            except Exception as err:
                raise RobotDescriptionError(
                    f"pytorch-kinematics cannot build the chain: {err}", tree.source
                ) from err
        self._chain = chain
        self._pk_joint_names = tuple(chain.get_joint_parameter_names())
        self._check_joints(tree)

        # links below the base, in the frame order of pytorch-kinematics
        self.base_name = find_base(tree)
        below = set(descendants(tree, self.base_name)) | {self.base_name}
        frames = sorted(chain.frame_to_idx.items(), key=lambda item: item[1])
        self.link_names = tuple(name for name, _ in frames if name in below)
        self._link_index = {name: i for i, name in enumerate(self.link_names)}
        self._link_frames = [chain.frame_to_idx[name] for name in self.link_names]
        for what, names in (("fingertips", self.fingertip_names), ("palm", (palm,))):
            for link in names:
                if link not in self._link_index:
                    raise RobotDescriptionError(
                        f"unknown link '{link}' in {what}; links: {', '.join(self.link_names)}",
                        tree.source,
                    )
        hand_links = set(descendants(tree, palm)) | {palm}
        self._link_is_hand = [name in hand_links for name in self.link_names]

        # q (dof) -> pytorch-kinematics' joint vector: q_pk[j] = mult[j] * q[src[j]] + off[j]
        src, mult, off = [], [], []
        for name in self._pk_joint_names:
            master, m, c = resolve_mimic(tree, name)
            src.append(self.joint_names.index(master))
            mult.append(m)
            off.append(c)
        self._src_list = src
        self._mult_list = mult
        self._off_list = off

        lower, upper, velocity, effort = [], [], [], []
        for name in self.joint_names:
            limit = tree.joints[name].limit
            continuous = tree.joints[name].type == "continuous"
            lo = getattr(limit, "lower", None)
            hi = getattr(limit, "upper", None)
            lower.append(-math.inf if continuous or lo is None else float(lo))
            upper.append(math.inf if continuous or hi is None else float(hi))
            velocity.append(_float_or(getattr(limit, "velocity", None), math.inf))
            effort.append(_float_or(getattr(limit, "effort", None), math.inf))
        self._limits64 = np.array([lower, upper, velocity, effort], dtype=np.float64)

        self._geometry = {name: link_primitives(tree, name) for name in self.link_names}
        centres, radii, links = [], [], []
        for i, name in enumerate(self.link_names):
            for prim in self._geometry[name]:
                c, r = sphere_cover(prim)
                centres.append(c)
                radii.append(np.full(len(c), r))
                links.append(np.full(len(c), i))
        self._sphere_centres64 = np.concatenate(centres) if centres else np.zeros((0, 3))
        self._sphere_radii64 = np.concatenate(radii) if radii else np.zeros(0)
        self._sphere_links_np = (
            np.concatenate(links).astype(np.int64) if links else np.zeros(0, int)
        )

        self._serial: dict[str, tuple[pk.SerialChain, Tensor, Tensor, Tensor]] = {}
        self.to(dtype=dtype, device=device)
        logger.debug(
            "loaded robot %s from %s: %d joints (%d arm, %d hand), %d links, %d spheres",
            self.name,
            self.source,
            self.dof,
            self.arm_dof,
            self.hand_dof,
            len(self.link_names),
            len(self._sphere_radii64),
        )

    # ---------------------------------------------------------------- construction

    @classmethod
    def default(
        cls, dtype: torch.dtype = torch.float64, device: torch.device | str = "cpu"
    ) -> Robot:
        """The shipped robot: a 7-DoF arm beside the table with an SDH-like three-finger hand.

        The arm stands at ``(0, -0.55, 0)``, beside the middle of the long side of the default
        table of :mod:`scenegen`; ``dof = 14`` (7 arm joints :data:`DEFAULT_ARM_JOINTS`, 7 hand
        joints :data:`DEFAULT_HAND_JOINTS`).

        Args:
            dtype: Floating dtype of all tensors.
            device: Device of all tensors.

        Returns:
            The robot.
        """
        ref = resources.files("kinematics.assets").joinpath(DEFAULT_URDF)
        tree = parse_urdf(ref.read_text(encoding="utf-8"), f"kinematics/assets/{DEFAULT_URDF}")
        return cls(
            tree,
            DEFAULT_ARM_JOINTS,
            DEFAULT_HAND_JOINTS,
            DEFAULT_FINGERTIPS,
            DEFAULT_PALM,
            dtype,
            device,
        )

    @classmethod
    def from_urdf(
        cls,
        path_or_text: str | os.PathLike[str],
        arm_joints: Sequence[str],
        hand_joints: Sequence[str],
        fingertips: Sequence[str],
        palm: str,
        dtype: torch.dtype = torch.float64,
        device: torch.device | str = "cpu",
    ) -> Robot:
        """Load a robot from a URDF file or URDF text.

        Every movable joint of the URDF must be listed once in ``arm_joints`` or ``hand_joints``,
        except ``<mimic>`` joints, which follow their master. Collision geometry must be boxes,
        cylinders and spheres.

        Args:
            path_or_text: A path, or the URDF itself as a string starting with ``<``.
            arm_joints: The arm joints, in the order of the joint vector.
            hand_joints: The hand joints, following the arm joints in the joint vector.
            fingertips: The fingertip links.
            palm: The palm link; it and every link below it belong to the hand.
            dtype: Floating dtype of all tensors.
            device: Device of all tensors.

        Returns:
            The robot.

        Raises:
            FileNotFoundError: The file does not exist.
            RobotDescriptionError: The URDF does not parse, uses unsupported joints or geometry,
                or does not have the joints and links named.
        """
        if isinstance(path_or_text, str) and path_or_text.lstrip().startswith("<"):
            tree = parse_urdf(path_or_text, "<urdf text>")
        else:
            path = Path(path_or_text)
            if not path.is_file():
                raise FileNotFoundError(f"URDF file not found: {path}")
            tree = parse_urdf(path.read_text(encoding="utf-8"), str(path))
        return cls(tree, arm_joints, hand_joints, fingertips, palm, dtype, device)

    def to(
        self, dtype: torch.dtype | None = None, device: torch.device | str | None = None
    ) -> Robot:
        """Move the robot's tensors to another dtype and/or device, in place.

        Like :meth:`torch.nn.Module.to`, this changes the robot and returns it.

        Args:
            dtype: New floating dtype, or ``None`` to keep it.
            device: New device, or ``None`` to keep it.

        Returns:
            The robot itself.
        """
        dtype = self._lower.dtype if dtype is None else dtype
        device = self._lower.device if device is None else torch.device(device)
        if not dtype.is_floating_point:
            raise ValueError(f"dtype must be a floating dtype, got {dtype}")
        self._chain.to(dtype=dtype, device=device)
        limits = torch.as_tensor(self._limits64, dtype=dtype, device=device)
        self._lower, self._upper, self._velocity, self._effort = limits.unbind(0)
        device = self._lower.device  # 'cuda' -> 'cuda:0', to compare with tensors' devices
        self._src = torch.tensor(self._src_list, dtype=torch.long, device=device)
        self._mult = torch.tensor(self._mult_list, dtype=dtype, device=device)
        self._off = torch.tensor(self._off_list, dtype=dtype, device=device)
        frames = torch.tensor(self._link_frames, dtype=torch.long, device=device)
        self._frame_idx = frames
        self._tip_frames = frames[[self._link_index[n] for n in self.fingertip_names]]
        self._sph_centres = torch.as_tensor(self._sphere_centres64, dtype=dtype, device=device)
        self._sph_radii = torch.as_tensor(self._sphere_radii64, dtype=dtype, device=device)
        self._sph_links = torch.as_tensor(self._sphere_links_np, device=device)
        self._sph_frames = frames[self._sph_links]
        self._link_hand = torch.tensor(self._link_is_hand, dtype=torch.bool, device=device)
        tip_radii = []
        for name in self.fingertip_names:
            balls = [p for p in self._geometry[name] if p.kind == "sphere"]
            tip_radii.append(balls[0].size[0] if balls else 0.0)
        self._tip_radii = torch.tensor(tip_radii, dtype=dtype, device=device)
        self._serial = {}
        zero = torch.zeros(1, self.dof, dtype=dtype, device=device)
        self._base_pose = self._poses(zero)[0, self._link_index[self.base_name]]
        return self

    # ---------------------------------------------------------------- description

    @property
    def dtype(self) -> torch.dtype:
        """Floating dtype of the robot's tensors."""
        return self._lower.dtype

    @property
    def device(self) -> torch.device:
        """Device of the robot's tensors."""
        return self._lower.device

    @property
    def dof(self) -> int:
        """Number of independent joints, ``arm_dof + hand_dof``."""
        return len(self.joint_names)

    @property
    def arm_dof(self) -> int:
        """Number of arm joints (the first ``arm_dof`` entries of ``q``)."""
        return len(self.arm_joint_names)

    @property
    def hand_dof(self) -> int:
        """Number of hand joints (the last ``hand_dof`` entries of ``q``)."""
        return len(self.hand_joint_names)

    @property
    def lower(self) -> Tensor:
        """Lower joint limits (``-inf`` for continuous joints), shape ``dof``."""
        return self._lower

    @property
    def upper(self) -> Tensor:
        """Upper joint limits (``inf`` for continuous joints), shape ``dof``."""
        return self._upper

    @property
    def velocity_limits(self) -> Tensor:
        """Joint speed limits (rad/s or m/s) from the URDF, shape ``dof``."""
        return self._velocity

    @property
    def effort_limits(self) -> Tensor:
        """Joint effort limits (N m or N) from the URDF, shape ``dof``."""
        return self._effort

    @property
    def base_pose(self) -> Tensor:
        """World pose of the base link, shape ``4 x 4``."""
        return self._base_pose

    @property
    def link_is_hand(self) -> Tensor:
        """Whether each link is the palm or below it, bool, shape ``L``."""
        return self._link_hand

    @property
    def sphere_local_centres(self) -> Tensor:
        """Sphere proxy centres in the frames of their links, shape ``S x 3``."""
        return self._sph_centres

    @property
    def sphere_radii(self) -> Tensor:
        """Sphere proxy radii, shape ``S``."""
        return self._sph_radii

    @property
    def sphere_links(self) -> Tensor:
        """Index into :attr:`link_names` of the link carrying each sphere, long, shape ``S``."""
        return self._sph_links

    @property
    def sphere_is_hand(self) -> Tensor:
        """Whether each sphere belongs to the hand (palm or fingers), bool, shape ``S``."""
        return self._link_hand[self._sph_links]

    @property
    def fingertip_radii(self) -> Tensor:
        """Radius of the sphere proxy of each fingertip link (0 if it has none), shape ``F``.

        :meth:`fingertips` returns the fingertip link origins; with the shipped hand these are the
        centres of the fingertip balls, so a fingertip touches a surface at this distance.
        """
        return self._tip_radii

    def link_index(self, link: str) -> int:
        """Position of a link in :attr:`link_names` (the ``L`` dimension of :meth:`forward`).

        Raises:
            ValueError: Unknown link.
        """
        try:
            return self._link_index[link]
        except KeyError:
            raise ValueError(
                f"unknown link '{link}'; links: {', '.join(self.link_names)}"
            ) from None

    def collision_geometry(self) -> dict[str, tuple[CollisionPrimitive, ...]]:
        """The collision primitives of every link, e.g. to build python-fcl objects.

        Returns:
            For each name of :attr:`link_names` (in that order), its primitives with their poses
            in the link frame (an empty tuple for a link without collision geometry). World
            poses are ``forward(q)[..., link_index(name), :, :] @ primitive.pose``.
        """
        return dict(self._geometry)

    def sample_configurations(self, n: int, generator: torch.Generator | None = None) -> Tensor:
        """Joint configurations drawn uniformly within the joint limits.

        Continuous joints are drawn in ``[-pi, pi]``.

        Args:
            n: Number of configurations ``B``.
            generator: Random generator (on the robot's device), for reproducible draws.

        Returns:
            Configurations, shape ``B x dof``.
        """
        lo = torch.clamp(self._lower, min=-math.pi)
        hi = torch.clamp(self._upper, max=math.pi)
        u = torch.rand(n, self.dof, generator=generator, dtype=self.dtype, device=self.device)
        return lo + (hi - lo) * u

    # ---------------------------------------------------------------- kinematics

    def forward(self, q: Tensor, *, analytical_grad: bool = True) -> Tensor:
        """World poses of all links.

        Args:
            q: Joint configurations, shape ``B x dof`` (or ``dof``).
            analytical_grad: Backpropagate through pytorch-kinematics' analytical Jacobian
                (fast); ``False`` records the whole computation for autograd instead (slower,
                but supports second derivatives).

        Returns:
            Link-to-world transforms of :attr:`link_names`, shape ``B x L x 4 x 4`` (or
            ``L x 4 x 4``).
        """
        q2, single = self._batch(q)
        poses = self._poses(q2, analytical_grad)
        return poses[0] if single else poses

    def fingertips(self, q: Tensor) -> Tensor:
        """World positions of the fingertip links.

        Args:
            q: Joint configurations, shape ``B x dof`` (or ``dof``).

        Returns:
            Positions, shape ``B x F x 3`` (or ``F x 3``).
        """
        q2, single = self._batch(q)
        tips = self._frames(q2)[self._tip_frames, :, :3, 3].transpose(0, 1)  # B x F x 3
        return tips[0] if single else tips.contiguous()

    def palm_pose(self, q: Tensor) -> Tensor:
        """World pose of the palm link.

        Args:
            q: Joint configurations, shape ``B x dof`` (or ``dof``).

        Returns:
            Transforms, shape ``B x 4 x 4`` (or ``4 x 4``).
        """
        return self.link_pose(q, self.palm_name)

    def link_pose(self, q: Tensor, link: str) -> Tensor:
        """World pose of one link.

        Args:
            q: Joint configurations, shape ``B x dof`` (or ``dof``).
            link: A name of :attr:`link_names`.

        Returns:
            Transforms, shape ``B x 4 x 4`` (or ``4 x 4``).
        """
        i = self.link_index(link)
        q2, single = self._batch(q)
        pose = self._frames(q2)[self._link_frames[i]]
        return pose[0] if single else pose

    def sphere_centres(self, q: Tensor) -> Tensor:
        """World centres of the sphere proxies (radii: :attr:`sphere_radii`).

        Args:
            q: Joint configurations, shape ``B x dof`` (or ``dof``).

        Returns:
            Centres, shape ``B x S x 3`` (or ``S x 3``).
        """
        q2, single = self._batch(q)
        poses = self._frames(q2)[self._sph_frames]  # S x B x 4 x 4
        centres = torch.einsum("sbij,sj->bsi", poses[..., :3, :3], self._sph_centres)
        centres = centres + poses[..., :3, 3].transpose(0, 1)
        return centres[0] if single else centres

    def jacobian(self, q: Tensor, link: str) -> Tensor:
        """Geometric Jacobian of a link origin, through pytorch-kinematics' serial Jacobian.

        Args:
            q: Joint configurations, shape ``B x dof`` (or ``dof``).
            link: A name of :attr:`link_names`.

        Returns:
            ``J`` with ``[v; w] = J @ dq/dt``: linear velocity of the link origin then angular
            velocity of the link, world frame, shape ``B x 6 x dof`` (or ``6 x dof``). Columns
            of joints that do not move the link are zero.
        """
        return self.jacobian_and_pose(q, link)[0]

    def jacobian_and_pose(self, q: Tensor, link: str) -> tuple[Tensor, Tensor]:
        """:meth:`jacobian` and :meth:`link_pose` of a link from one forward pass.

        Args:
            q: Joint configurations, shape ``B x dof`` (or ``dof``).
            link: A name of :attr:`link_names`.

        Returns:
            ``(J, pose)``: ``B x 6 x dof`` and ``B x 4 x 4`` (or ``6 x dof`` and ``4 x 4``).
        """
        i = self.link_index(link)
        q2, single = self._batch(q)
        out = q2.new_zeros(q2.shape[0], 6, self.dof)
        serial, cols, src, mult = self._serial_chain(link)
        if len(cols):
            jac, pose = serial.jacobian_tensor(self._expand(q2)[:, cols], ret_eef_pose=True)
            out = out.index_add(2, src, jac * mult)  # mimic joints add to their masters
        else:  # a link that no joint moves
            pose = self._frames(q2)[self._link_frames[i]]
        return (out[0], pose[0]) if single else (out, pose)

    # ---------------------------------------------------------------- internals

    def _batch(self, q: Tensor) -> tuple[Tensor, bool]:
        """Check ``q`` and give it a batch dimension; also say whether it had none."""
        if not isinstance(q, Tensor):
            raise TypeError(f"q must be a torch.Tensor of shape B x {self.dof}, got {type(q)}")
        if q.ndim not in (1, 2) or q.shape[-1] != self.dof:
            raise ValueError(
                f"q must have shape B x {self.dof} or {self.dof} (joints "
                f"{', '.join(self.joint_names)}), got shape {tuple(q.shape)}"
            )
        if q.dtype != self.dtype:
            raise ValueError(
                f"q has dtype {q.dtype} but the robot uses {self.dtype}; cast q or call "
                "robot.to(dtype=...)"
            )
        if q.device != self.device:
            raise ValueError(
                f"q is on {q.device} but the robot is on {self.device}; move q or call "
                "robot.to(device=...)"
            )
        return (q.unsqueeze(0), True) if q.ndim == 1 else (q, False)

    def _expand(self, q: Tensor) -> Tensor:
        """The joint vector of pytorch-kinematics (mimic joints included), ``B x n_pk``."""
        return q[:, self._src] * self._mult + self._off

    def _frames(self, q: Tensor, analytical_grad: bool = True) -> Tensor:
        """pytorch-kinematics' poses of all its frames, ``n_frames x B x 4 x 4``."""
        return self._chain.forward_kinematics_tensor(self._expand(q), analytical_grad)

    def _poses(self, q: Tensor, analytical_grad: bool = True) -> Tensor:
        """Link poses ``B x L x 4 x 4`` for a checked ``B x dof`` batch."""
        frames = self._frames(q, analytical_grad)[self._frame_idx]
        return frames.transpose(0, 1).contiguous()

    def _serial_chain(self, link: str) -> tuple[pk.SerialChain, Tensor, Tensor, Tensor]:
        """The serial chain from the root to ``link``, with data on its joints.

        Returns:
            The chain, then for its joints: their columns in pytorch-kinematics' joint vector,
            the columns of their masters in ``q`` and their mimic multipliers.
        """
        if link not in self._serial:
            serial = pk.SerialChain(self._chain, link, dtype=self.dtype, device=self.device)
            names = serial.get_joint_parameter_names()
            cols = torch.tensor(
                [self._pk_joint_names.index(n) for n in names], dtype=torch.long, device=self.device
            )
            self._serial[link] = (serial, cols, self._src[cols], self._mult[cols])
        return self._serial[link]

    def _check_joints(self, tree: UrdfTree) -> None:
        """Validate the joint lists against the URDF."""
        movable = [n for n, j in tree.joints.items() if j.type != "fixed"]
        mimics = {n for n in movable if tree.joints[n].mimic is not None}
        lists = (("arm_joints", self.arm_joint_names), ("hand_joints", self.hand_joint_names))
        for what, names in lists:
            for name in names:
                if name not in tree.joints:
                    raise RobotDescriptionError(
                        f"unknown joint '{name}' in {what}; movable joints: {', '.join(movable)}",
                        tree.source,
                    )
                if name not in movable:
                    raise RobotDescriptionError(f"joint '{name}' in {what} is fixed", tree.source)
                if name in mimics:
                    raise RobotDescriptionError(
                        f"joint '{name}' in {what} mimics '{tree.joints[name].mimic.joint}'; "
                        "list the master joint instead",
                        tree.source,
                    )
        seen = set()
        for name in self.joint_names:
            if name in seen:
                raise RobotDescriptionError(f"joint '{name}' is listed twice", tree.source)
            seen.add(name)
        missing = [n for n in movable if n not in seen and n not in mimics]
        if missing:
            raise RobotDescriptionError(
                f"movable joints not listed in arm_joints or hand_joints: {', '.join(missing)}",
                tree.source,
            )
        if not self.joint_names:
            raise RobotDescriptionError("the robot has no joints", tree.source)
        if set(self._pk_joint_names) != set(movable):
            raise RobotDescriptionError(
                "pytorch-kinematics and the URDF disagree on the movable joints", tree.source
            )

    def __repr__(self) -> str:
        return (
            f"Robot({self.name!r}, dof={self.dof} (arm {self.arm_dof}, hand {self.hand_dof}), "
            f"links={len(self.link_names)}, spheres={len(self._sphere_radii64)}, "
            f"dtype={self.dtype}, device={self.device})"
        )


# -------------------------------------------------------------------- sphere proxies
def _float_or(value: Any, default: float) -> float:
    """``float(value)``, or ``default`` if it is ``None``."""
    return default if value is None else float(value)
