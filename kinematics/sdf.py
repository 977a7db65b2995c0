"""Differentiable signed distances of the scene primitives, in torch.

The signed distance ``phi(p)`` of a point ``p`` to a solid is the Euclidean distance from ``p`` to
the solid's surface, negative inside. Every function here is batched over query points ``P`` and
over leading batch dimensions ``...``: the batch dimensions of the points and of the shape
parameters broadcast against each other, so ``points: B x P x 3`` with ``pose: B x 4 x 4`` gives
``B x P``, and ``points: 1 x P x 3`` with ``pose: N x 4 x 4`` gives ``N x P``. Results are
differentiable with respect to the points and to the parameters (poses, sizes). The dtype and
device are those of ``points``; parameters are converted to them.

Formulas, with ``q`` the point in the shape's local frame (``q = R^T (p - t)`` for a pose
``[R t; 0 1]`` mapping local to world coordinates, as in :mod:`scenegen.scene`):

- ball of centre ``c`` and radius ``r``: ``phi = |p - c| - r``;
- box of half extents ``h``: with ``d = |q| - h`` per axis,
  ``phi = |max(d, 0)| + min(max_i d_i, 0)`` (exact inside and outside);
- cylinder of radius ``r`` and half height ``H``, axis local z: the same box formula in the
  ``(radial, axial)`` half plane, ``d = (|q_xy| - r, |q_z| - H)`` (exact);
- tray (:class:`scenegen.shapes.Tray`): the union ``U`` of its five boxes (floor, then walls at
  -x, +x, -y, +y, as :meth:`scenegen.shapes.Tray.boxes`). ``U`` is also the outer box ``A``
  minus the cavity prism ``B`` (``|x| < e_x / 2 - w``, ``|y| < e_y / 2 - w``, above the top of
  the floor, unbounded upwards), which gives the exact SDF in closed form, three cases:
  for ``p`` outside ``A`` and not in ``B`` the nearest point of ``A`` lies on the tray, so
  ``phi = phi_A``; for ``p`` in ``B``, ``phi`` is the smallest of the height above the floor and
  the distances to the inner walls (or, above the rim, to the walls' top edges); for ``p`` in the
  solid the depth is the smaller of the distance to the outside of ``A`` and the distance to
  ``B``, ``phi = max(phi_A, -d(p, B))``. Outside, this equals ``min_k phi_k`` over the five boxes
  (the distance to a union is the minimum of the distances to its parts); inside a wall that
  minimum would only be a bound on the depth (it sees the internal faces where the floor and the
  walls meet, and is 0 on them), whereas this is exact there too;
- table: the top as a slab ``|x| <= e_x / 2``, ``|y| <= e_y / 2``, ``-thickness <= z <= 0``.

Gradients: norms are taken with a safe square root (the value is exact, the gradient at a zero
vector is zero instead of NaN), so gradients are finite everywhere, including at the centre of a
ball, on the axis of a cylinder and on edges and faces. On the medial surfaces inside a shape (and
outside a tray, where two parts are equally near) the SDF has a kink; ties share the gradient.

:class:`SceneSDF` packs a :class:`scenegen.scene.Scene` into tensors grouped by kind and gives the
distances from query points to all bodies (objects and table) in a few batched operations.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor

from scenegen.poses import pose_matrix
from scenegen.scene import Scene
from scenegen.shapes import Ball, Box, Cylinder, Tray

__all__ = [
    "SceneSDF",
    "sdf_ball",
    "sdf_box",
    "sdf_cylinder",
    "sdf_table",
    "sdf_tray",
]

_KINDS = ("ball", "box", "cylinder", "tray", "table")
"""Evaluation order of the kinds inside :class:`SceneSDF` (the table last)."""


# ------------------------------------------------------------------------------------ helpers
def _safe_norm(v: Tensor) -> Tensor:
    """Euclidean norm over the last dimension whose gradient at the zero vector is zero."""
    s = (v * v).sum(-1)
    pos = s > 0
    return torch.where(pos, torch.sqrt(torch.where(pos, s, torch.ones_like(s))), 0.0)


def _check_points(points: Tensor, name: str = "points") -> Tensor:
    """Check ``points: ... x P x 3`` (floating, finite) and return it."""
    if not isinstance(points, Tensor):
        raise ValueError(f"{name} must be a torch.Tensor, got {type(points).__name__}")
    if points.ndim < 2 or points.shape[-1] != 3:
        raise ValueError(f"{name} must have shape ... x P x 3, got {tuple(points.shape)}")
    if not points.is_floating_point():
        raise ValueError(f"{name} must be a floating point tensor, got {points.dtype}")
    if not bool(torch.isfinite(points).all()):
        raise ValueError(f"{name} contains non-finite values")
    return points


def _param(
    value: Tensor | float | Sequence[float], name: str, like: Tensor, trailing: tuple[int, ...]
) -> Tensor:
    """``value`` as a tensor of the dtype and device of ``like``, checking its trailing shape."""
    t = torch.as_tensor(value, dtype=like.dtype, device=like.device)
    n = len(trailing)
    if t.ndim < n or tuple(t.shape[t.ndim - n :]) != trailing:
        want = " x ".join(["..."] + [str(k) for k in trailing]) if n else "... (a scalar per batch)"
        raise ValueError(f"{name} must have shape {want}, got {tuple(t.shape)}")
    return t


def _to_local(points: Tensor, pose: Tensor) -> Tensor:
    """World points ``... x P x 3`` into the frame of ``pose: ... x 4 x 4`` (local -> world)."""
    rot = pose[..., :3, :3]  # ... x 3 x 3
    t = pose[..., :3, 3]  # ... x 3
    d = points - t.unsqueeze(-2)  # ... x P x 3
    # q_j = sum_i d_i R_ij, i.e. R^T d; written out rather than as a matmul, because tiny
    # broadcast batched matmuls are slow on CPU (milliseconds each)
    return (d.unsqueeze(-1) * rot.unsqueeze(-3)).sum(-2)


def _box_local(q: Tensor, half: Tensor) -> Tensor:
    """SDF of origin-centred axis-aligned boxes.

    ``q: ... x P x k`` (local points), ``half: ... x k`` (half extents) -> ``... x P``.
    """
    d = q.abs() - half.unsqueeze(-2)  # ... x P x k
    outside = _safe_norm(d.clamp(min=0.0))
    inside = d.amax(-1).clamp(max=0.0)
    return outside + inside


# ------------------------------------------------------------------ kernels (no input checks)
def _ball(points: Tensor, centre: Tensor, radius: Tensor) -> Tensor:
    return _safe_norm(points - centre.unsqueeze(-2)) - radius.unsqueeze(-1)


def _box(points: Tensor, pose: Tensor, half: Tensor) -> Tensor:
    return _box_local(_to_local(points, pose), half)


def _cylinder(points: Tensor, pose: Tensor, radius: Tensor, half_height: Tensor) -> Tensor:
    q = _to_local(points, pose)
    rz = torch.stack([_safe_norm(q[..., :2]), q[..., 2]], -1)  # ... x P x 2: radial, axial
    d = rz.abs() - torch.stack([radius, half_height + torch.zeros_like(radius)], -1).unsqueeze(-2)
    return _safe_norm(d.clamp(min=0.0)) + d.amax(-1).clamp(max=0.0)


def _tray(points: Tensor, pose: Tensor, extents: Tensor, wall: Tensor) -> Tensor:
    q = _to_local(points, pose)  # ... x P x 3
    half = extents.unsqueeze(-2) * 0.5  # ... x 1 x 3
    w = wall.unsqueeze(-1)  # ... x 1
    outer = _box_local(q, extents * 0.5)  # SDF of the outer box A: ... x P
    # signed margins into the cavity prism B (|x| < ix, |y| < iy, z > floor top, unbounded above)
    a = half[..., 0] - w - q[..., 0].abs()  # ... x P
    b = half[..., 1] - w - q[..., 1].abs()
    c = q[..., 2] + half[..., 2] - w
    e = (q[..., 2] - half[..., 2]).clamp(min=0.0)  # height above the rim
    # in B: the nearest point is on the floor, an inner wall, or (above the rim) a wall top edge
    in_cavity = torch.minimum(
        c, torch.minimum(_safe_norm(torch.stack([a, e], -1)), _safe_norm(torch.stack([b, e], -1)))
    )
    # in the solid (A but not B): depth = min(distance to the outside of A, distance to B)
    to_cavity = _safe_norm(torch.stack([-a, -b, -c], -1).clamp(min=0.0))
    in_solid = torch.maximum(outer, -to_cavity)
    # outside A and not in B: the nearest point of A is on the tray, so outer is exact
    inside_b = (a > 0) & (b > 0) & (c > 0)
    return torch.where(inside_b, in_cavity, torch.where(outer > 0, outer, in_solid))


def _aabox(points: Tensor, centre: Tensor, half: Tensor) -> Tensor:
    return _box_local(points - centre.unsqueeze(-2), half)


# ------------------------------------------------------------------------ public primitives
def sdf_ball(points: Tensor, centre: Tensor, radius: Tensor | float) -> Tensor:
    """Signed distance to balls.

    Args:
        points: Query points, shape ``... x P x 3``.
        centre: Ball centres, shape ``... x 3``.
        radius: Radii, shape ``...`` (or a float).

    Returns:
        Signed distances, shape ``... x P`` (the broadcast batch dimensions).

    Raises:
        ValueError: If a shape is wrong or ``points`` is not finite.

    Example:
        >>> p = torch.tensor([[[0.0, 0.0, 2.0], [0.0, 0.0, 0.5]]], dtype=torch.float64)
        >>> sdf_ball(p, torch.zeros(1, 3, dtype=torch.float64), 1.0)
        tensor([[ 1.0000, -0.5000]], dtype=torch.float64)
    """
    p = _check_points(points)
    return _ball(p, _param(centre, "centre", p, (3,)), _param(radius, "radius", p, ()))


def sdf_box(points: Tensor, pose: Tensor, half_extents: Tensor) -> Tensor:
    """Exact Euclidean signed distance to boxes (negative inside).

    Args:
        points: Query points in world coordinates, shape ``... x P x 3``.
        pose: Local-to-world rigid transforms of the box centres, shape ``... x 4 x 4``.
        half_extents: Half edge lengths along local x, y, z, shape ``... x 3``.

    Returns:
        Signed distances, shape ``... x P``.

    Raises:
        ValueError: If a shape is wrong or ``points`` is not finite.
    """
    p = _check_points(points)
    return _box(p, _param(pose, "pose", p, (4, 4)), _param(half_extents, "half_extents", p, (3,)))


def sdf_cylinder(
    points: Tensor, pose: Tensor, radius: Tensor | float, half_height: Tensor | float
) -> Tensor:
    """Exact signed distance to solid cylinders whose axis is local z.

    Args:
        points: Query points in world coordinates, shape ``... x P x 3``.
        pose: Local-to-world rigid transforms of the cylinder centres, shape ``... x 4 x 4``.
        radius: Radii, shape ``...`` (or a float).
        half_height: Half lengths along the axis, shape ``...`` (or a float).

    Returns:
        Signed distances, shape ``... x P``.

    Raises:
        ValueError: If a shape is wrong or ``points`` is not finite.
    """
    p = _check_points(points)
    pose_t = _param(pose, "pose", p, (4, 4))
    r = _param(radius, "radius", p, ())
    hh = _param(half_height, "half_height", p, ())
    r, hh = torch.broadcast_tensors(r, hh)
    return _cylinder(p, pose_t, r, hh)


def sdf_tray(points: Tensor, pose: Tensor, extents: Tensor, wall: Tensor | float) -> Tensor:
    """Signed distance to open trays (a floor and four walls, open at local +z).

    The tray is the union of the five boxes of :meth:`scenegen.shapes.Tray.boxes`. Outside, the
    result equals the minimum of the five box distances, which is exact there. Inside a wall or
    the floor that minimum would only be a bound on the depth (it sees the internal faces where
    the boxes meet); this function is exact there as well. It is evaluated in closed form as the
    outer box minus the cavity (see the module docstring), about as cheap as two boxes.

    Args:
        points: Query points in world coordinates, shape ``... x P x 3``.
        pose: Local-to-world rigid transforms of the trays' bounding-box centres,
            shape ``... x 4 x 4``.
        extents: Outer edge lengths along local x, y, z, shape ``... x 3``.
        wall: Thickness of the walls and of the floor, shape ``...`` (or a float).

    Returns:
        Signed distances, shape ``... x P``.

    Raises:
        ValueError: If a shape is wrong or ``points`` is not finite.
    """
    p = _check_points(points)
    return _tray(
        p,
        _param(pose, "pose", p, (4, 4)),
        _param(extents, "extents", p, (3,)),
        _param(wall, "wall", p, ()),
    )


def sdf_table(points: Tensor, extents: Tensor | Sequence[float], thickness: float = 0.05) -> Tensor:
    """Signed distance to the table top, a slab below the plane ``z = 0`` centred at the origin.

    Args:
        points: Query points in world coordinates, shape ``... x P x 3``.
        extents: Size of the top along x and y, shape ``2`` (or ``... x 2``).
        thickness: Thickness of the slab below ``z = 0``, metres.

    Returns:
        Signed distances, shape ``... x P``.

    Raises:
        ValueError: If a shape is wrong, ``thickness`` is not positive or ``points`` is not
            finite.
    """
    p = _check_points(points)
    if not thickness > 0:
        raise ValueError(f"thickness must be positive, got {thickness!r}")
    e = _param(extents, "extents", p, (2,))
    centre, half = _table_box(e, thickness)
    return _aabox(p, centre, half)


def _table_box(extents: Tensor, thickness: float) -> tuple[Tensor, Tensor]:
    """Centre and half extents (each ``... x 3``) of the table slab."""
    t = torch.full_like(extents[..., 0], 0.5 * thickness)
    zero = torch.zeros_like(t)
    centre = torch.stack([zero, zero, -t], -1)
    half = torch.stack([0.5 * extents[..., 0], 0.5 * extents[..., 1], t], -1)
    return centre, half


# ---------------------------------------------------------------------------------- SceneSDF
_KERNELS = {"ball": _ball, "box": _box, "cylinder": _cylinder, "tray": _tray, "table": _aabox}


class SceneSDF:
    """Signed distances from query points to every body of a scene, batched.

    The objects are packed into tensors grouped by kind (balls, boxes, cylinders, trays) plus
    the table, so one evaluation is one batched kernel per kind present. Build it with
    :meth:`from_scene`; move an object (e.g. the held one while placing) with :meth:`with_pose`,
    which returns a new instance and leaves this one unchanged.

    Bodies are indexed ``M``: the scene's objects in scene order, then ``"table"`` if included
    (:attr:`names`). Poses given to :meth:`with_pose` may carry batch dimensions; those broadcast
    with the batch dimensions of the query points.

    Example:
        >>> from scenegen.scene import Scene, SceneObject
        >>> from scenegen.shapes import Ball
        >>> scene = Scene((SceneObject("s1", Ball(0.05), np.array([0.0, 0.0, 0.05])),))
        >>> sdf = SceneSDF.from_scene(scene)
        >>> sdf.names
        ('s1', 'table')
        >>> sdf(torch.tensor([[0.0, 0.0, 0.2]], dtype=torch.float64))
        tensor([[0.1000, 0.2000]], dtype=torch.float64)
    """

    def __init__(
        self,
        names: Sequence[str],
        location: dict[str, tuple[str, int]],
        params: dict[str, dict[str, Tensor]],
        perm: Tensor,
        dtype: torch.dtype,
        device: torch.device,
    ) -> None:
        """Use :meth:`from_scene`; this constructor takes the packed tensors as they are."""
        self._names = tuple(names)
        self._loc = dict(location)
        self._params = {k: dict(v) for k, v in params.items()}
        self._perm = perm
        self._dtype = dtype
        self._device = device

    @classmethod
    def from_scene(
        cls,
        scene: Scene,
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
        include_table: bool = True,
        table_thickness: float = 0.05,
    ) -> SceneSDF:
        """Pack a scene into tensors.

        Args:
            scene: The scene.
            dtype: Floating dtype of the tensors (the query points must match it).
            device: Device of the tensors (default: CPU).
            include_table: Whether the table top is a body (the last one, named ``"table"``).
            table_thickness: Thickness of the table slab below ``z = 0``, metres.

        Returns:
            The packed scene.

        Raises:
            ValueError: If ``dtype`` is not floating, ``table_thickness`` is not positive, or
                an object is named ``"table"`` while the table is included.
        """
        if not dtype.is_floating_point:
            raise ValueError(f"dtype must be a floating dtype, got {dtype}")
        if include_table and not table_thickness > 0:
            raise ValueError(f"table_thickness must be positive, got {table_thickness!r}")
        groups: dict[str, list[int]] = {k: [] for k in _KINDS}
        for i, o in enumerate(scene.objects):
            groups[o.kind].append(i)
        if include_table and "table" in scene:
            raise ValueError("an object is named 'table', which clashes with the table body")

        def tensor(rows: list) -> Tensor:
            return torch.as_tensor(np.asarray(rows, dtype=np.float64), dtype=dtype, device=device)

        objs = scene.objects
        params: dict[str, dict[str, Tensor]] = {}
        if groups["ball"]:
            b = [objs[i] for i in groups["ball"]]
            params["ball"] = {
                "centre": tensor([o.position for o in b]),
                "radius": tensor([o.shape.radius for o in b if isinstance(o.shape, Ball)]),
            }
        if groups["box"]:
            b = [objs[i] for i in groups["box"]]
            params["box"] = {
                "pose": tensor([pose_matrix(o) for o in b]),
                "half": tensor([o.shape.half_extents() for o in b if isinstance(o.shape, Box)]),
            }
        if groups["cylinder"]:
            c = [objs[i] for i in groups["cylinder"]]
            cyl = [o.shape for o in c if isinstance(o.shape, Cylinder)]
            params["cylinder"] = {
                "pose": tensor([pose_matrix(o) for o in c]),
                "radius": tensor([s.radius for s in cyl]),
                "half_height": tensor([0.5 * s.height for s in cyl]),
            }
        if groups["tray"]:
            t = [objs[i] for i in groups["tray"]]
            trays = [o.shape for o in t if isinstance(o.shape, Tray)]
            params["tray"] = {
                "pose": tensor([pose_matrix(o) for o in t]),
                "extents": tensor([list(s.extents) for s in trays]),
                "wall": tensor([s.wall for s in trays]),
            }
        names = list(scene.names)
        if include_table:
            e = tensor([list(scene.table.extents)])  # 1 x 2
            centre, half = _table_box(e, table_thickness)
            params["table"] = {"centre": centre, "half": half}
            groups["table"] = [len(names)]
            names.append("table")
        order = [i for k in _KINDS for i in groups[k]]  # column -> body
        perm = torch.empty(len(order), dtype=torch.long)
        perm[torch.as_tensor(order, dtype=torch.long)] = torch.arange(len(order))
        location = {names[i]: (k, j) for k in _KINDS for j, i in enumerate(groups[k])}
        dev = torch.empty(0, device=device).device
        return cls(names, location, params, perm.to(dev), dtype, dev)

    # --------------------------------------------------------------------------- properties
    @property
    def names(self) -> tuple[str, ...]:
        """Body names, shape ``M``: the objects in scene order, then ``"table"`` if included."""
        return self._names

    @property
    def dtype(self) -> torch.dtype:
        """Dtype of the packed tensors (and of the query points)."""
        return self._dtype

    @property
    def device(self) -> torch.device:
        """Device of the packed tensors (and of the query points)."""
        return self._device

    def __len__(self) -> int:
        return len(self._names)

    def __repr__(self) -> str:
        return f"SceneSDF(names={list(self._names)}, dtype={self._dtype}, device={self._device})"

    def to(
        self, device: torch.device | str | None = None, dtype: torch.dtype | None = None
    ) -> SceneSDF:
        """A copy on another device and/or with another floating dtype."""
        dev = self._device if device is None else torch.empty(0, device=device).device
        dt = self._dtype if dtype is None else dtype
        if not dt.is_floating_point:
            raise ValueError(f"dtype must be a floating dtype, got {dt}")
        params = {
            k: {n: v.to(device=dev, dtype=dt) for n, v in p.items()}
            for k, p in self._params.items()
        }
        return SceneSDF(self._names, self._loc, params, self._perm.to(dev), dt, dev)

    def index(self, name: str) -> int:
        """Position of a body in :attr:`names` (the column of :meth:`__call__`).

        Raises:
            KeyError: For an unknown name.
        """
        self._locate(name, "name")
        return self._names.index(name)

    def _locate(self, name: str, arg: str) -> tuple[str, int]:
        try:
            return self._loc[name]
        except (KeyError, TypeError):
            raise KeyError(f"{arg}: no body named {name!r} (names: {list(self._names)})") from None

    def _check(self, points: Tensor) -> Tensor:
        p = _check_points(points)
        if p.dtype != self._dtype or p.device != self._device:
            raise ValueError(
                f"points must be {self._dtype} on {self._device} like the SceneSDF, "
                f"got {p.dtype} on {p.device} (use SceneSDF.to)"
            )
        return p

    # ---------------------------------------------------------------------------- queries
    def __call__(self, points: Tensor) -> Tensor:
        """Signed distance from every point to every body.

        Args:
            points: Query points in world coordinates, shape ``... x P x 3``, of this
                instance's dtype and device.

        Returns:
            Signed distances, shape ``... x P x M`` (``...`` broadcast with the batch
            dimensions of any batched pose set by :meth:`with_pose`); column ``m`` is body
            ``names[m]``.

        Raises:
            ValueError: If ``points`` has the wrong shape, dtype or device, or is not finite.
        """
        p = self._check(points)
        if not self._params:
            return p.new_zeros(*p.shape[:-1], 0)
        x = p.unsqueeze(-3)  # ... x 1 x P x 3
        parts = [_KERNELS[k](x, **prm) for k, prm in self._params.items()]  # ... x M_k x P
        if any(d.shape[:-2] != parts[0].shape[:-2] for d in parts):  # a batched pose
            batch = torch.broadcast_shapes(*(d.shape[:-2] for d in parts))
            parts = [d.expand(*batch, *d.shape[-2:]) for d in parts]
        d = torch.cat(parts, dim=-2)  # ... x M x P
        return d.index_select(-2, self._perm).transpose(-1, -2)

    def min(self, points: Tensor, exclude: Sequence[str] = ()) -> Tensor:
        """Signed distance from every point to the nearest body, leaving some bodies out.

        Args:
            points: Query points, shape ``... x P x 3`` (as for :meth:`__call__`).
            exclude: Names of bodies to ignore, e.g. the grasped object.

        Returns:
            Signed distances, shape ``... x P``.

        Raises:
            KeyError: If ``exclude`` names an unknown body.
            ValueError: If ``exclude`` is a single string or leaves no body, or for bad
                ``points``.
        """
        if isinstance(exclude, str):
            raise ValueError(f"exclude must be a sequence of names, not the string {exclude!r}")
        for n in exclude:
            self._locate(n, "exclude")
        drop = set(exclude)
        keep = [m for m, n in enumerate(self._names) if n not in drop]
        if not keep:
            raise ValueError(f"exclude={list(exclude)} leaves no body to measure against")
        d = self(points)
        if len(keep) < len(self._names):
            d = d.index_select(-1, torch.as_tensor(keep, dtype=torch.long, device=d.device))
        return d.amin(-1)

    def pose(self, name: str) -> Tensor:
        """Current local-to-world pose of an object, shape ``4 x 4`` (or ``... x 4 x 4``).

        A ball's pose has the identity rotation.

        Raises:
            KeyError: For an unknown name.
            ValueError: For the table, which has no pose.
        """
        kind, j = self._locate(name, "name")
        if kind == "table":
            raise ValueError("name: the table has no pose")
        prm = self._params[kind]
        if kind == "ball":
            c = prm["centre"][..., j, :]
            m = torch.eye(4, dtype=c.dtype, device=c.device).expand(*c.shape[:-1], 4, 4).clone()
            m[..., :3, 3] = c
            return m
        return prm["pose"][..., j, :, :]

    def with_pose(self, name: str, pose: Tensor) -> SceneSDF:
        """A copy in which one object has been moved to a new pose.

        Args:
            name: The object.
            pose: Its new local-to-world pose (of the centre of its local bounding box), shape
                ``4 x 4`` or ``... x 4 x 4``, of this instance's dtype and device. Batch
                dimensions broadcast with those of the query points (and of other batched
                poses) in :meth:`__call__`. A ball only uses the translation.

        Returns:
            The new instance (this one is unchanged); gradients flow back to ``pose``.

        Raises:
            KeyError: For an unknown name.
            ValueError: For the table, or for a ``pose`` of the wrong shape, dtype or device,
                or not finite.
        """
        kind, j = self._locate(name, "name")
        if kind == "table":
            raise ValueError("name: the table cannot be moved")
        if not isinstance(pose, Tensor):
            raise ValueError(f"pose must be a torch.Tensor, got {type(pose).__name__}")
        if pose.ndim < 2 or tuple(pose.shape[-2:]) != (4, 4):
            raise ValueError(f"pose must have shape 4 x 4 or ... x 4 x 4, got {tuple(pose.shape)}")
        if pose.dtype != self._dtype or pose.device != self._device:
            raise ValueError(
                f"pose must be {self._dtype} on {self._device} like the SceneSDF, "
                f"got {pose.dtype} on {pose.device}"
            )
        if not bool(torch.isfinite(pose).all()):
            raise ValueError("pose contains non-finite values")
        prm = dict(self._params[kind])
        if kind == "ball":
            old = prm["centre"]  # ... x N x 3
            mask = (torch.arange(old.shape[-2], device=old.device) == j).unsqueeze(-1)
            prm["centre"] = torch.where(mask, pose[..., :3, 3].unsqueeze(-2), old)
        else:
            old = prm["pose"]  # ... x N x 4 x 4
            mask = (torch.arange(old.shape[-3], device=old.device) == j)[:, None, None]
            prm["pose"] = torch.where(mask, pose.unsqueeze(-3), old)
        new = copy.copy(self)
        new._params = {**self._params, kind: prm}
        return new
