"""Collision and distance queries between scene objects, on exact primitives.

The backend is a small protocol (:class:`CollisionBackend`) so that python-fcl could be swapped
for another library; :class:`FCLBackend` is the default. Balls, boxes and cylinders map to the
FCL primitives of the same name, a tray to its five boxes (:meth:`scenegen.shapes.Tray.boxes`).

Touching is not penetrating: a pair only counts as colliding when the surfaces overlap by more
than :attr:`scenegen.tolerance.Tolerance.contact` (1 mm by default).
"""

from __future__ import annotations

import dataclasses
import itertools
from typing import Protocol

import fcl
import numpy as np

from scenegen.scene import Scene, SceneObject, Table
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.tolerance import tol

__all__ = [
    "CollisionBackend",
    "FCLBackend",
    "Penetration",
    "default_backend",
    "fcl_parts",
    "penetrates",
    "penetrations",
    "signed_distance",
    "table_penetration",
]


class CollisionBackend(Protocol):
    """What the rest of ``scenegen`` needs from a collision library."""

    def signed_distance(self, a: SceneObject, b: SceneObject) -> float:
        """Surface distance in metres; negative is the penetration depth."""
        ...

    def nearest_points(
        self, a: SceneObject, b: SceneObject
    ) -> tuple[float, np.ndarray, np.ndarray]:
        """``(signed distance, point on a, point on b)``, points in world coordinates."""
        ...


def fcl_parts(obj: SceneObject) -> list[fcl.CollisionObject]:
    """python-fcl collision objects of a scene object at its pose (a tray gives five boxes).

    Args:
        obj: The object.

    Returns:
        One ``fcl.CollisionObject`` per part, in world coordinates.
    """
    r = obj.rotation
    s = obj.shape
    if isinstance(s, Ball):
        geoms = [(fcl.Sphere(s.radius), np.zeros(3))]
    elif isinstance(s, Cylinder):
        geoms = [(fcl.Cylinder(s.radius, s.height), np.zeros(3))]
    elif isinstance(s, (Box, Tray)):
        geoms = [(fcl.Box(*(float(v) for v in e)), c) for c, e in s.boxes()]
    else:  # pragma: no cover - every shape kind is handled above
        raise TypeError(f"no collision geometry for shape {s!r}")
    return [fcl.CollisionObject(g, fcl.Transform(r, obj.position + r @ c)) for g, c in geoms]


class FCLBackend:
    """python-fcl on exact primitives (trays as five boxes).

    FCL's *signed* distance aborts the process on exactly touching sphere-box pairs (a C++
    ``std::logic_error`` from its GJK/EPA code), so this backend never asks for it: it asks
    for the unsigned distance, and where that reports a collision it asks FCL's collision
    query (EPA) for the penetration depth.
    """

    def __init__(self) -> None:
        self._dreq = fcl.DistanceRequest(enable_nearest_points=True)
        self._creq = fcl.CollisionRequest(num_max_contacts=8, enable_contact=True)

    def _pair(
        self, pa: fcl.CollisionObject, pb: fcl.CollisionObject
    ) -> tuple[float, np.ndarray, np.ndarray]:
        res = fcl.DistanceResult()
        d = fcl.distance(pa, pb, self._dreq, res)
        if d > 0:
            return float(d), np.array(res.nearest_points[0]), np.array(res.nearest_points[1])
        cres = fcl.CollisionResult()
        fcl.collide(pa, pb, self._creq, cres)
        if not cres.contacts:  # touching exactly: no depth, and no valid nearest points
            return 0.0, *self._touch_point(pa, pb)
        c = max(cres.contacts, key=lambda c: abs(c.penetration_depth))
        p = np.array(c.pos)
        return -abs(float(c.penetration_depth)), p, p

    def _touch_point(
        self, pa: fcl.CollisionObject, pb: fcl.CollisionObject
    ) -> tuple[np.ndarray, np.ndarray]:
        """Contact point of two exactly touching parts: pull them a hair apart and measure."""
        t = np.array(pb.getTranslation())
        u = t - np.array(pa.getTranslation())
        u = u / max(float(np.linalg.norm(u)), 1e-12)
        try:
            for step in (1e-6, 1e-5, 1e-4):
                pb.setTranslation(t + step * u)
                res = fcl.DistanceResult()
                if fcl.distance(pa, pb, self._dreq, res) > 0:
                    p = 0.5 * (np.array(res.nearest_points[0]) + np.array(res.nearest_points[1]))
                    return p, p
        finally:
            pb.setTranslation(t)
        p = 0.5 * (np.array(pa.getTranslation()) + t)
        return p, p

    def nearest_points(
        self, a: SceneObject, b: SceneObject
    ) -> tuple[float, np.ndarray, np.ndarray]:
        """``(signed distance, point on a, point on b)`` over all part pairs.

        When the objects touch or overlap both points are FCL's contact point.
        """
        best = (np.inf, np.zeros(3), np.zeros(3))
        for pa, pb in itertools.product(fcl_parts(a), fcl_parts(b)):
            r = self._pair(pa, pb)
            if r[0] < best[0]:
                best = r
        return best

    def signed_distance(self, a: SceneObject, b: SceneObject) -> float:
        """Surface distance in metres; negative is the penetration depth."""
        return self.nearest_points(a, b)[0]


_DEFAULT = FCLBackend()


def default_backend() -> CollisionBackend:
    """The backend used when none is given (python-fcl)."""
    return _DEFAULT


def signed_distance(
    a: SceneObject, b: SceneObject, backend: CollisionBackend | None = None
) -> float:
    """Signed surface distance between two objects (negative: penetration depth), metres."""
    return (backend or _DEFAULT).signed_distance(a, b)


@dataclasses.dataclass(frozen=True)
class Penetration:
    """Two bodies overlapping by more than the contact tolerance.

    Attributes:
        a: Name of the first object.
        b: Name of the second object, or ``"table"``.
        depth: Penetration depth in metres (positive).
    """

    a: str
    b: str
    depth: float

    def __str__(self) -> str:
        return f"{self.a} penetrates {self.b} by {1000 * self.depth:.1f} mm"


def _aabb_gap(a: SceneObject, b: SceneObject) -> float:
    la, ua = a.aabb()
    lb, ub = b.aabb()
    return float(np.max(np.maximum(lb - ua, la - ub)))


def penetrates(
    a: SceneObject,
    b: SceneObject,
    backend: CollisionBackend | None = None,
    threshold: float | None = None,
) -> bool:
    """Whether two objects overlap by more than ``threshold``.

    The bounding boxes are compared first; the backend is asked only when they overlap.

    Args:
        a: One object.
        b: Another object.
        backend: Collision backend (python-fcl by default).
        threshold: Overlap that still counts as touching, metres (default ``tol.contact``).

    Returns:
        True if the surfaces overlap by more than the threshold.
    """
    thr = tol.contact if threshold is None else threshold
    if _aabb_gap(a, b) > -thr:
        return False
    return (backend or _DEFAULT).signed_distance(a, b) < -thr


def table_penetration(obj: SceneObject, table: Table) -> float:
    """How far (metres, >= 0) an object reaches below the table top where the table is."""
    lo, hi = obj.aabb()
    half = 0.5 * np.asarray(table.extents)
    over_table = bool(np.all(hi[:2] > -half) and np.all(lo[:2] < half))
    return max(0.0, -obj.bottom_z()) if over_table else 0.0


def penetrations(
    scene: Scene,
    backend: CollisionBackend | None = None,
    threshold: float | None = None,
) -> list[Penetration]:
    """Every pair of bodies (objects, table) that overlaps by more than ``threshold``.

    Args:
        scene: The scene.
        backend: Collision backend (python-fcl by default).
        threshold: Overlap that still counts as touching, metres (default ``tol.contact``).

    Returns:
        The penetrating pairs, deepest first.
    """
    backend = backend or _DEFAULT
    thr = tol.contact if threshold is None else threshold
    out = []
    for o in scene.objects:
        depth = table_penetration(o, scene.table)
        if depth > thr:
            out.append(Penetration(o.name, "table", depth))
    for a, b in itertools.combinations(scene.objects, 2):
        if _aabb_gap(a, b) > -thr:
            continue
        d = backend.signed_distance(a, b)
        if -d > thr:
            out.append(Penetration(a.name, b.name, -d))
    return sorted(out, key=lambda p: -p.depth)
