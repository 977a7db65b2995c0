"""Small planar geometry kernels on convex polygons (numpy, float64).

Polygons are ``M x 2`` arrays of vertices in counter-clockwise order.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "clip_polygon",
    "clip_segment",
    "convex_hull",
    "inside_distance",
    "point_in_polygon",
    "rectangle",
    "regular_polygon",
]

Array = NDArray[np.float64]


def _cross(o: Array, a: Array, b: Array) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def convex_hull(points: Array, eps: float = 1e-12) -> Array:
    """Convex hull of planar points (Andrew's monotone chain), counter-clockwise.

    Args:
        points: Points, shape ``N x 2``.
        eps: Cross products below this count as collinear.

    Returns:
        Hull vertices, shape ``M x 2``: ``M = 1`` for a single point, ``M = 2`` for collinear
        points (the segment's ends), ``M >= 3`` otherwise. ``N = 0`` gives ``0 x 2``.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts):
        pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]
        keep = np.ones(len(pts), dtype=bool)
        keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
        pts = pts[keep]
    if len(pts) <= 1:
        return pts
    lower: list[Array] = []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= eps:
            lower.pop()
        lower.append(p)
    upper: list[Array] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= eps:
            upper.pop()
        upper.append(p)
    hull = np.array(lower[:-1] + upper[:-1])
    return hull


def clip_polygon(subject: Array, clip: Array) -> Array:
    """Intersection of a convex polygon with a convex polygon (Sutherland–Hodgman).

    Args:
        subject: Polygon, shape ``M x 2`` (counter-clockwise).
        clip: Convex polygon, shape ``K x 2`` (counter-clockwise).

    Returns:
        The intersection's vertices, shape ``P x 2`` (``P = 0`` if empty).
    """
    out = np.asarray(subject, dtype=np.float64)
    k = len(clip)
    for i in range(k):
        if len(out) == 0:
            break
        a, b = clip[i], clip[(i + 1) % k]
        side = (b[0] - a[0]) * (out[:, 1] - a[1]) - (b[1] - a[1]) * (out[:, 0] - a[0])
        if np.all(side >= 0):
            continue
        if np.all(side < 0):
            return np.zeros((0, 2))
        res: list[Array] = []
        n = len(out)
        for j in range(n):
            p, q = out[j], out[(j + 1) % n]
            sp, sq = side[j], side[(j + 1) % n]
            if sp >= 0:
                res.append(p)
            if (sp >= 0) != (sq >= 0):
                res.append(p + (sp / (sp - sq)) * (q - p))
        out = np.array(res).reshape(-1, 2)
    return out


def clip_segment(p0: Array, p1: Array, clip: Array) -> Array:
    """Part of the segment ``p0 p1`` inside a convex polygon (Cyrus–Beck).

    Args:
        p0: Start, shape ``2``.
        p1: End, shape ``2``.
        clip: Convex polygon, shape ``K x 2`` (counter-clockwise).

    Returns:
        The clipped segment's ends, shape ``2 x 2``, or ``0 x 2`` if it misses the polygon.
    """
    p0 = np.asarray(p0, dtype=np.float64)
    d = np.asarray(p1, dtype=np.float64) - p0
    t0, t1 = 0.0, 1.0
    k = len(clip)
    for i in range(k):
        a, b = clip[i], clip[(i + 1) % k]
        e = b - a
        # inside means cross(e, p - a) >= 0
        num = e[0] * (p0[1] - a[1]) - e[1] * (p0[0] - a[0])
        den = e[0] * d[1] - e[1] * d[0]
        if abs(den) < 1e-15:
            if num < 0:
                return np.zeros((0, 2))
            continue
        t = -num / den
        if den > 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return np.zeros((0, 2))
    return np.stack([p0 + t0 * d, p0 + t1 * d])


def inside_distance(point: Array, polygon: Array) -> float:
    """Signed distance of a point from a convex polygon's boundary, positive inside.

    Args:
        point: Point, shape ``2``.
        polygon: Convex polygon with at least three vertices, shape ``M x 2`` (counter-clockwise).

    Returns:
        The smallest distance to an edge line (positive inside, negative outside).
    """
    poly = np.asarray(polygon, dtype=np.float64)
    a = poly
    b = np.roll(poly, -1, axis=0)
    e = b - a
    length = np.linalg.norm(e, axis=1)
    keep = length > 1e-12
    cr = e[keep, 0] * (point[1] - a[keep, 1]) - e[keep, 1] * (point[0] - a[keep, 0])
    return float(np.min(cr / length[keep]))


def point_in_polygon(point: Array, polygon: Array, margin: float = 0.0) -> bool:
    """Whether a point lies at least ``margin`` inside a convex polygon."""
    return len(polygon) >= 3 and inside_distance(point, polygon) >= margin


def rectangle(center: Array, half: Array, axis_x: Array) -> Array:
    """A rectangle as a counter-clockwise polygon.

    Args:
        center: Centre, shape ``2``.
        half: Half sizes along its own axes, shape ``2``.
        axis_x: Direction of its first axis, shape ``2`` (normalised here).

    Returns:
        Vertices, shape ``4 x 2``.
    """
    u = np.asarray(axis_x, dtype=np.float64)
    u = u / np.linalg.norm(u)
    v = np.array([-u[1], u[0]])
    c = np.asarray(center, dtype=np.float64)
    hx, hy = float(half[0]), float(half[1])
    return np.stack(
        [c - hx * u - hy * v, c + hx * u - hy * v, c + hx * u + hy * v, c - hx * u + hy * v]
    )


def regular_polygon(center: Array, radius: float, sides: int = 32) -> Array:
    """A regular polygon inscribed in a circle (counter-clockwise), shape ``sides x 2``."""
    t = np.arange(sides) * (2.0 * np.pi / sides)
    return np.asarray(center, dtype=np.float64) + radius * np.stack([np.cos(t), np.sin(t)], 1)
