"""Independent validation of planned trajectories on exact geometry (python-fcl).

The planner (:mod:`kinematics.planning`) optimises against sphere proxies and torch signed
distances; whatever it returns is checked here again on the robot's exact collision primitives
and the scene's exact shapes, on a dense interpolation of the trajectory, and a plan that fails
is reported as failed. The rules:

- every joint of every swept configuration lies within its limits;
- no robot primitive overlaps the table or a scene object, except the hand's links and the
  object being grasped (its fingers close on it) or held;
- a held object, carried rigidly by the palm, does not penetrate the table or another object by
  more than :attr:`scenegen.tolerance.Tolerance.contact` (it touches its support when placed);
- no two links of the robot overlap, for the link pairs that may collide
  (:func:`kinematics.self_collision.self_collision_pairs`: not welded by fixed joints, not joined
  directly by a moving joint).

Every primitive pair is first compared by bounding spheres (vectorised over the swept
configurations); python-fcl sees only the pairs whose bounding spheres meet.

Shapes: ``T`` waypoints, ``dof`` joints; poses are ``4 x 4`` homogeneous matrices (world frame).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import fcl
import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

from kinematics.robot import Robot
from kinematics.self_collision import self_collision_pairs
from scenegen.collision import fcl_parts
from scenegen.scene import Scene, SceneObject
from scenegen.tolerance import tol

__all__ = ["Collision", "SelfCollision", "TrajectoryValidator", "Validation", "interpolate"]

_TABLE = "table"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Collision:
    """One overlap found on a swept configuration.

    Attributes:
        step: Index of the configuration in the interpolated trajectory.
        part: The robot link, or ``"held:NAME"`` for the held object.
        other: The scene object or ``"table"``.
        depth: Penetration depth in metres where FCL reports one (0 if it does not).
    """

    step: int
    part: str
    other: str
    depth: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class SelfCollision:
    """Two links of the robot overlapping on a swept configuration.

    Attributes:
        step: Index of the configuration in the interpolated trajectory (the first one where the
            two links overlap).
        first: One link (the earlier of the two in :attr:`kinematics.robot.Robot.link_names`).
        second: The other link.
        depth: Penetration depth in metres where FCL reports one (0 if it does not).
    """

    step: int
    first: str
    second: str
    depth: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class Validation:
    """The verdict on a trajectory.

    Attributes:
        ok: No collision, no self-collision and no joint beyond its limits.
        collisions: The overlaps with the scene found (at most one per part and obstacle).
        limit_violations: Swept configurations with a joint beyond its limits.
        steps: Swept configurations checked.
        self_collisions: The overlaps of two robot links found (at most one per link pair),
            ordered by step.
    """

    ok: bool
    collisions: tuple[Collision, ...]
    limit_violations: int
    steps: int
    self_collisions: tuple[SelfCollision, ...] = ()

    @property
    def reason(self) -> str:
        """Why the trajectory failed, in words (empty when it is fine)."""
        if self.ok:
            return ""
        out = []
        if self.limit_violations:
            out.append(f"{self.limit_violations} configurations beyond the joint limits")
        if self.collisions:
            c = self.collisions[0]
            out.append(
                f"{len(self.collisions)} collisions, first {c.part} with {c.other} at step "
                f"{c.step} (depth {c.depth * 1000:.1f} mm)"
            )
        if self.self_collisions:
            s = self.self_collisions[0]
            out.append(
                f"{len(self.self_collisions)} self-collisions, first {s.first} with {s.second} at "
                f"step {s.step} (depth {s.depth * 1000:.1f} mm)"
            )
        return "; ".join(out)


def interpolate(trajectory: Tensor, substeps: int) -> Tensor:
    """Linear interpolation in joint space between consecutive waypoints.

    Args:
        trajectory: Waypoints, ``T x dof``.
        substeps: Segments per waypoint interval (1 returns the waypoints).

    Returns:
        ``((T - 1) * substeps + 1) x dof`` configurations, the waypoints included.

    Raises:
        ValueError: For ``substeps < 1`` or a trajectory that is not ``T x dof``.
    """
    if substeps < 1:
        raise ValueError(f"interpolate(): substeps must be >= 1, got {substeps}")
    if trajectory.dim() != 2 or trajectory.shape[0] < 1:
        raise ValueError(
            f"interpolate(): trajectory must be T x dof, got {tuple(trajectory.shape)}"
        )
    if trajectory.shape[0] == 1:
        return trajectory
    a, b = trajectory[:-1], trajectory[1:]
    s = torch.arange(substeps, dtype=trajectory.dtype, device=trajectory.device) / substeps
    mid = a[:, None] + s[None, :, None] * (b - a)[:, None]  # (T-1) x substeps x dof
    return torch.cat([mid.reshape(-1, trajectory.shape[1]), trajectory[-1:]], 0)


def _fcl_geometry(kind: str, size: Sequence[float]) -> fcl.CollisionGeometry:
    if kind == "box":
        return fcl.Box(*size)
    if kind == "cylinder":
        return fcl.Cylinder(size[0], size[1])
    return fcl.Sphere(size[0])


def _bounding_radius(kind: str, size: Sequence[float]) -> float:
    if kind == "box":
        return 0.5 * float(np.linalg.norm(size))
    if kind == "cylinder":
        return float(np.hypot(size[0], 0.5 * size[1]))
    return float(size[0])


class TrajectoryValidator:
    """Checks trajectories of one robot in one scene on exact geometry.

    Args:
        robot: The robot.
        scene: The scene (its table is a slab ``table_thickness`` deep below ``z = 0``).
        table_thickness: Depth of the table slab in metres.
    """

    def __init__(self, robot: Robot, scene: Scene, table_thickness: float = 0.05) -> None:
        self.robot = robot
        self.scene = scene
        self._prims = []  # (link index, link name, is hand, local pose, fcl object, radius)
        hand = robot.link_is_hand.cpu().numpy()
        for i, (link, prims) in enumerate(robot.collision_geometry().items()):
            for p in prims:
                obj = fcl.CollisionObject(_fcl_geometry(p.kind, p.size), fcl.Transform())
                r = _bounding_radius(p.kind, p.size)
                self._prims.append((i, link, bool(hand[i]), np.asarray(p.pose), obj, r))
        # primitive pairs of the link pairs that may collide: indices into self._prims
        index: dict[int, list[int]] = {}
        for k, prim in enumerate(self._prims):
            index.setdefault(prim[0], []).append(k)
        pairs = [
            (a, b)
            for i, j in self_collision_pairs(robot)
            for a in index.get(i, ())
            for b in index.get(j, ())
        ]
        self._self_pairs = np.array(pairs, dtype=np.int64).reshape(-1, 2)  # Q x 2
        self._prim_radius = np.array([p[5] for p in self._prims])  # N bounding radii
        self._self_reach = self._prim_radius[self._self_pairs].sum(-1)  # Q
        self._prim_links = np.array([p[0] for p in self._prims], dtype=np.int64)  # N
        self._prim_local = np.stack([p[3] for p in self._prims]).reshape(-1, 4, 4)  # N x 4 x 4
        ex, ey = scene.table.extents
        slab = fcl.CollisionObject(
            fcl.Box(float(ex), float(ey), table_thickness),
            fcl.Transform(np.eye(3), np.array([0.0, 0.0, -0.5 * table_thickness])),
        )
        self._obstacles: dict[str, list[fcl.CollisionObject]] = {_TABLE: [slab]}
        self._centres: dict[str, tuple[NDArray[np.float64], float]] = {
            _TABLE: (np.array([0.0, 0.0, -0.5 * table_thickness]), 0.5 * float(np.hypot(ex, ey)))
        }
        for o in scene.objects:
            self._obstacles[o.name] = fcl_parts(o)
            self._centres[o.name] = (np.asarray(o.position), _object_radius(o))
        self._creq = fcl.CollisionRequest(num_max_contacts=4, enable_contact=True)

    def validate(
        self,
        trajectory: Tensor,
        grasped: str | None = None,
        held: tuple[str, NDArray[np.float64]] | None = None,
        substeps: int = 4,
    ) -> Validation:
        """Check a trajectory.

        Args:
            trajectory: Waypoints, ``T x dof`` (any floating dtype; converted to the robot's).
            grasped: An object the hand may touch (the one being grasped).
            held: ``(name, palm_T_object)``: an object carried by the palm (its pose is
                ``palm_pose(q) @ palm_T_object``); its place in the scene is left empty.
            substeps: Interpolation segments per waypoint interval.

        Returns:
            The verdict.
        """
        if trajectory.dim() != 2 or trajectory.shape[-1] != self.robot.dof:
            raise ValueError(
                f"validate(): trajectory must be T x {self.robot.dof}, got "
                f"{tuple(trajectory.shape)}"
            )
        # checked in the robot's dtype and on its device (a float32 plan is fine)
        q = interpolate(
            trajectory.detach().to(dtype=self.robot.dtype, device=self.robot.device), substeps
        )
        lo, hi = self.robot.lower.to(q), self.robot.upper.to(q)
        eps = 1e-9
        limit_violations = int(((q < lo - eps) | (q > hi + eps)).any(-1).sum())
        with torch.no_grad():
            poses = self.robot.forward(q).double().cpu().numpy()  # S x L x 4 x 4
        held_name = held[0] if held is not None else None
        if held is not None:
            palm = self.robot.link_index(self.robot.palm_name)
            held_obj = self.scene[held[0]]
            held_local = _local_parts(held_obj)
            held_radius = _object_radius(held_obj)
        found: dict[tuple[str, str], Collision] = {}
        world_prims = poses[:, self._prim_links] @ self._prim_local  # steps x N x 4 x 4
        names = list(self._obstacles)
        # broad phase for every step, primitive and obstacle at once; exact tests where near
        for step, k, o in zip(*np.nonzero(self._near_all(world_prims[..., :3, 3])), strict=True):
            _, link, is_hand, _, obj, _ = self._prims[k]
            name = names[o]
            if name == held_name or (is_hand and name == grasped) or (link, name) in found:
                continue
            world = world_prims[step, k]
            obj.setTransform(fcl.Transform(world[:3, :3], world[:3, 3]))
            if any(self._overlap(obj, p)[0] for p in self._obstacles[name]):
                found[(link, name)] = Collision(step=int(step), part=link, other=name, depth=0.0)
        for step in range(q.shape[0]):
            if held is None:
                continue
            T = poses[step, palm] @ held[1]
            for name, parts in self._obstacles.items():
                key = (f"held:{held_name}", name)
                if name == held_name or key in found:
                    continue
                if not self._near(T[:3, 3], held_radius, name):
                    continue
                depth = 0.0
                for moving, local_pose in held_local:
                    w = T @ local_pose
                    moving.setTransform(fcl.Transform(w[:3, :3], w[:3, 3]))
                    for p in parts:
                        hit, d = self._overlap(moving, p)
                        if hit:
                            depth = max(depth, d)
                if depth > tol.contact:
                    found[key] = Collision(step=step, part=key[0], other=name, depth=depth)
            # the robot's arm must not touch the held object either
            for k, (_, link, is_hand, _, obj, r) in enumerate(self._prims):
                if is_hand:
                    continue
                world = world_prims[step, k]
                key = (link, f"held:{held_name}")
                if key in found or np.linalg.norm(world[:3, 3] - T[:3, 3]) > r + held_radius:
                    continue
                obj.setTransform(fcl.Transform(world[:3, :3], world[:3, 3]))
                for moving, local_pose in held_local:
                    w = T @ local_pose
                    moving.setTransform(fcl.Transform(w[:3, :3], w[:3, 3]))
                    if self._overlap(obj, moving)[0]:
                        found[key] = Collision(step=step, part=link, other=key[1], depth=0.0)
                        break
        # by step; within a step the robot's, the held object's, then the arm's on the held one
        collisions = tuple(sorted(found.values(), key=_found_order))
        self_collisions = self._self_collisions(poses)
        return Validation(
            ok=not collisions and not self_collisions and limit_violations == 0,
            collisions=collisions,
            limit_violations=limit_violations,
            steps=int(q.shape[0]),
            self_collisions=self_collisions,
        )

    def _self_collisions(self, poses: NDArray[np.float64]) -> tuple[SelfCollision, ...]:
        """Overlapping link pairs on link poses ``steps x L x 4 x 4``, first step of each."""
        if not len(self._self_pairs):
            return ()
        world = poses[:, self._prim_links] @ self._prim_local  # steps x N x 4 x 4
        centres = world[..., :3, 3]
        a, b = self._self_pairs[:, 0], self._self_pairs[:, 1]
        near = np.linalg.norm(centres[:, a] - centres[:, b], axis=-1) <= self._self_reach
        found: dict[tuple[int, int], SelfCollision] = {}
        for step, k in zip(*np.nonzero(near), strict=True):
            pa, pb = self._prims[a[k]], self._prims[b[k]]
            key = (pa[0], pb[0])
            if key in found:
                continue
            for prim, w in ((pa, world[step, a[k]]), (pb, world[step, b[k]])):
                prim[4].setTransform(fcl.Transform(w[:3, :3], w[:3, 3]))
            hit, depth = self._overlap(pa[4], pb[4])
            if hit:
                found[key] = SelfCollision(
                    step=int(step), first=pa[1], second=pb[1], depth=float(depth)
                )
        return tuple(sorted(found.values(), key=lambda c: (c.step, c.first, c.second)))

    def _near_all(self, centres: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Broad phase of the robot's primitives, ``steps x N x 3`` centres -> ``steps x N x O``.

        Bounding spheres against the obstacles' (heights against the table slab), in the
        order of ``self._obstacles``.
        """
        r = self._prim_radius
        out = []
        for name in self._obstacles:
            c, rad = self._centres[name]
            if name == _TABLE:
                out.append(centres[..., 2] - r < 0.0)
            else:
                out.append(np.linalg.norm(centres - c, axis=-1) <= r + rad)
        return np.stack(out, -1)

    def _near(self, centre: NDArray[np.float64], radius: float, name: str) -> bool:
        c, r = self._centres[name]
        if name == _TABLE:  # a slab: compare heights, not a bounding sphere
            return bool(centre[2] - radius < 0.0)
        return bool(np.linalg.norm(centre - c) <= radius + r)

    def _overlap(self, a: fcl.CollisionObject, b: fcl.CollisionObject) -> tuple[bool, float]:
        res = fcl.CollisionResult()
        if fcl.collide(a, b, self._creq, res) == 0:
            return False, 0.0
        depth = max((abs(float(c.penetration_depth)) for c in res.contacts), default=0.0)
        return True, depth


def _found_order(c: Collision) -> tuple[int, int]:
    """Sort key of collisions: step, then robot-obstacle, held-obstacle, arm-held."""
    return c.step, 1 if c.part.startswith("held:") else 2 if c.other.startswith("held:") else 0


def _object_radius(obj: SceneObject) -> float:
    return float(np.linalg.norm(obj.shape.half_extents()))


def _local_parts(obj: SceneObject) -> list[tuple[fcl.CollisionObject, NDArray[np.float64]]]:
    """FCL parts of the object placed at the origin, with their poses in the object's frame."""
    at_origin = dataclasses.replace(obj, position=np.zeros(3), quaternion=np.array([1.0, 0, 0, 0]))
    out = []
    for part in fcl_parts(at_origin):
        t = part.getTransform()
        local = np.eye(4)
        local[:3, :3] = np.asarray(t.getRotation())
        local[:3, 3] = np.asarray(t.getTranslation())
        out.append((part, local))
    return out
