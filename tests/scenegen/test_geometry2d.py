"""Tests of scenegen.geometry2d against brute force, Monte Carlo and closed forms (seeded)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from scenegen.geometry2d import (
    clip_polygon,
    clip_segment,
    convex_hull,
    inside_distance,
    point_in_polygon,
    rectangle,
    regular_polygon,
)

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


def _area(poly: np.ndarray) -> float:
    """Shoelace area (positive for counter-clockwise)."""
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _edge_cross(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Cross products of every edge with every point, shape ``len(pts) x len(poly)``."""
    a = poly
    e = np.roll(poly, -1, axis=0) - a
    d = pts[:, None, :] - a[None, :, :]
    return e[None, :, 0] * d[..., 1] - e[None, :, 1] * d[..., 0]


def _inside_mask(poly: np.ndarray, pts: np.ndarray, eps: float = 0.0) -> np.ndarray:
    return np.all(_edge_cross(poly, pts) >= -eps, axis=1)


def _brute_hull_vertices(pts: np.ndarray) -> set[tuple[float, float]]:
    """Extreme points by brute force: those in no triangle of three other points."""
    uniq = np.unique(pts, axis=0)
    verts = set()
    n = len(uniq)
    for i in range(n):
        p = uniq[i]
        others = np.delete(uniq, i, axis=0)
        covered = False
        for a, b, c in itertools.combinations(range(len(others)), 3):
            tri = others[[a, b, c]]
            if _area(tri) < 0:
                tri = tri[::-1]
            if abs(_area(tri)) < 1e-15:
                continue
            if _inside_mask(tri, p[None], eps=1e-12)[0]:
                covered = True
                break
        if not covered:
            verts.add((float(p[0]), float(p[1])))
    return verts


# ------------------------------------------------------------------------------ convex_hull
@pytest.mark.parametrize("seed", range(6))
def test_convex_hull_contains_all_points_and_uses_input_vertices(seed):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(40, 2))
    hull = convex_hull(pts)
    assert len(hull) >= 3
    assert _area(hull) > 0, "hull must be counter-clockwise"
    # every input point inside or on the hull
    assert _inside_mask(hull, pts, eps=1e-12).all(), "a point lies outside the hull"
    # hull vertices are input points
    for v in hull:
        assert np.any(np.all(pts == v, axis=1)), f"hull vertex {v} is not an input point"
    # strictly convex: every turn is a left turn
    cr = _edge_cross(hull, np.roll(hull, -2, axis=0))
    assert np.all(np.diag(cr) > 0)


@pytest.mark.parametrize("seed", range(4))
def test_convex_hull_vertices_match_brute_force(seed):
    rng = np.random.default_rng(100 + seed)
    pts = rng.uniform(-1, 1, size=(14, 2))
    hull = convex_hull(pts)
    got = {(float(x), float(y)) for x, y in hull}
    assert got == _brute_hull_vertices(pts)


def test_convex_hull_drops_collinear_and_duplicate_points():
    pts = np.array([[0, 0], [0.5, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [1, 1], [0, 0.5]])
    hull = convex_hull(pts.astype(float))
    assert {tuple(v) for v in hull} == {(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)}
    assert_allclose(_area(hull), 1.0)


def test_convex_hull_degenerate_inputs():
    assert convex_hull(np.zeros((0, 2))).shape == (0, 2)
    one = convex_hull(np.array([[0.3, 0.4], [0.3, 0.4]]))
    assert_allclose(one, [[0.3, 0.4]])
    seg = convex_hull(np.array([[0.0, 0.0], [2.0, 2.0], [1.0, 1.0], [0.5, 0.5]]))
    assert len(seg) == 2
    assert {tuple(v) for v in seg} == {(0.0, 0.0), (2.0, 2.0)}


# ------------------------------------------------------------------------------ clip_polygon
@pytest.mark.parametrize(
    ("a", "b", "expected"),
    [
        # (center, half) of two axis-aligned rectangles, expected intersection (lo, hi) or None
        (((0, 0), (1, 1)), ((1, 1), (1, 1)), ((0, 0), (1, 1))),
        (((0, 0), (2, 1)), ((0, 0), (1, 2)), ((-1, -1), (1, 1))),
        (((0, 0), (1, 1)), ((0.5, 0), (0.25, 0.25)), ((0.25, -0.25), (0.75, 0.25))),
        (((0, 0), (1, 1)), ((3, 0), (1, 1)), None),
    ],
)
def test_clip_polygon_rectangles(a, b, expected):
    ra = rectangle(np.array(a[0], float), np.array(a[1], float), np.array([1.0, 0.0]))
    rb = rectangle(np.array(b[0], float), np.array(b[1], float), np.array([1.0, 0.0]))
    out = clip_polygon(ra, rb)
    if expected is None:
        assert len(out) == 0
        return
    lo, hi = np.array(expected[0], float), np.array(expected[1], float)
    assert_allclose(out.min(0), lo, atol=1e-12)
    assert_allclose(out.max(0), hi, atol=1e-12)
    assert_allclose(abs(_area(out)), np.prod(hi - lo), rtol=1e-12)


def test_clip_polygon_shared_edge_gives_degenerate_or_empty():
    # two unit squares sharing the edge x = 1: zero-area intersection
    ra = rectangle(np.array([0.5, 0.5]), np.array([0.5, 0.5]), np.array([1.0, 0.0]))
    rb = rectangle(np.array([1.5, 0.5]), np.array([0.5, 0.5]), np.array([1.0, 0.0]))
    out = clip_polygon(ra, rb)
    assert abs(_area(out)) < 1e-12


@pytest.mark.parametrize("seed", range(5))
def test_clip_polygon_area_matches_monte_carlo(seed):
    rng = np.random.default_rng(seed)
    a = convex_hull(rng.normal(size=(12, 2)))
    b = rectangle(rng.normal(scale=0.5, size=2), rng.uniform(0.4, 1.5, size=2), rng.normal(size=2))
    out = clip_polygon(a, b)
    # Monte-Carlo estimate over the bounding box of a
    lo, hi = a.min(0), a.max(0)
    n = 200_000
    pts = rng.uniform(lo, hi, size=(n, 2))
    frac = np.mean(_inside_mask(a, pts) & _inside_mask(b, pts))
    est = frac * float(np.prod(hi - lo))
    se = float(np.prod(hi - lo)) * math.sqrt(max(frac * (1 - frac), 1e-6) / n)
    assert abs(abs(_area(out)) - est) < 5 * se + 1e-9
    if len(out) >= 3:
        # the intersection lies inside both polygons
        assert _inside_mask(a, out, eps=1e-9).all()
        assert _inside_mask(b, out, eps=1e-9).all()


def test_clip_polygon_is_symmetric_in_area():
    rng = np.random.default_rng(7)
    for _ in range(20):
        a = convex_hull(rng.normal(size=(8, 2)))
        b = convex_hull(rng.normal(size=(8, 2)) + 0.5)
        assert_allclose(_area(clip_polygon(a, b)), _area(clip_polygon(b, a)), atol=1e-12)


def test_clip_polygon_contained():
    outer = regular_polygon(np.zeros(2), 2.0, 16)
    inner = rectangle(np.zeros(2), np.array([0.3, 0.2]), np.array([1.0, 1.0]))
    assert_allclose(_area(clip_polygon(inner, outer)), 4 * 0.3 * 0.2, rtol=1e-12)
    assert_allclose(_area(clip_polygon(outer, inner)), 4 * 0.3 * 0.2, rtol=1e-12)


# ------------------------------------------------------------------------------ clip_segment
@pytest.mark.parametrize(
    ("p0", "p1", "expected"),
    [
        ((-1, 0.5), (2, 0.5), ((0, 0.5), (1, 0.5))),  # crosses both sides
        ((0.2, 0.2), (0.8, 0.7), ((0.2, 0.2), (0.8, 0.7))),  # fully inside
        ((0.5, -1), (0.5, 0.5), ((0.5, 0), (0.5, 0.5))),  # enters from below
        ((-1, -1), (2, 2), ((0, 0), (1, 1))),  # the diagonal through corners
        ((-1, 2), (2, 2), None),  # parallel, outside
        ((2, 0), (3, 1), None),  # misses
        ((-1, 1.5), (1.5, -1), ((0, 0.5), (0.5, 0))),  # cuts a corner
    ],
)
def test_clip_segment_unit_square(p0, p1, expected):
    out = clip_segment(np.array(p0, float), np.array(p1, float), SQUARE)
    if expected is None:
        assert out.shape == (0, 2)
        return
    assert out.shape == (2, 2)
    assert_allclose(out, np.array(expected, float), atol=1e-12)


def test_clip_segment_reversed_direction():
    out = clip_segment(np.array([2.0, 0.5]), np.array([-1.0, 0.5]), SQUARE)
    assert_allclose(out, [[1.0, 0.5], [0.0, 0.5]], atol=1e-12)


def test_clip_segment_degenerate_point():
    inside = clip_segment(np.array([0.5, 0.5]), np.array([0.5, 0.5]), SQUARE)
    assert_allclose(inside, [[0.5, 0.5], [0.5, 0.5]])
    outside = clip_segment(np.array([1.5, 0.5]), np.array([1.5, 0.5]), SQUARE)
    assert outside.shape == (0, 2)


@pytest.mark.parametrize("seed", range(3))
def test_clip_segment_matches_sampling(seed):
    rng = np.random.default_rng(seed)
    poly = convex_hull(rng.normal(size=(10, 2)))
    for _ in range(30):
        p0, p1 = rng.normal(scale=1.5, size=(2, 2))
        out = clip_segment(p0, p1, poly)
        t = np.linspace(0.0, 1.0, 2001)
        pts = p0 + t[:, None] * (p1 - p0)
        mask = _inside_mask(poly, pts)
        if not mask.any():
            assert len(out) == 0 or np.linalg.norm(out[1] - out[0]) < 1e-3 * np.linalg.norm(p1 - p0)
            continue
        assert out.shape == (2, 2)
        assert_allclose(out[0], pts[mask][0], atol=1e-3 * np.linalg.norm(p1 - p0) + 1e-12)
        assert_allclose(out[1], pts[mask][-1], atol=1e-3 * np.linalg.norm(p1 - p0) + 1e-12)


# ------------------------------------------------------------------------------ inside_distance
def _square_distance(p: np.ndarray, half: float) -> float:
    """Closed form: signed distance to the nearest edge *line* of a centred square."""
    return float(min(half - abs(p[0]), half - abs(p[1])))


@pytest.mark.parametrize("seed", range(3))
def test_inside_distance_square_closed_form(seed):
    rng = np.random.default_rng(seed)
    half = 0.3
    sq = rectangle(np.zeros(2), np.array([half, half]), np.array([1.0, 0.0]))
    for p in rng.uniform(-0.6, 0.6, size=(200, 2)):
        assert_allclose(inside_distance(p, sq), _square_distance(p, half), atol=1e-12)


def test_inside_distance_specific_points():
    assert_allclose(inside_distance(np.array([0.5, 0.5]), SQUARE), 0.5)
    assert_allclose(inside_distance(np.array([0.1, 0.5]), SQUARE), 0.1)
    assert_allclose(inside_distance(np.array([1.0, 0.5]), SQUARE), 0.0, atol=1e-15)
    assert_allclose(inside_distance(np.array([1.2, 0.5]), SQUARE), -0.2)
    # rotated square (45°): centre distance is half the side
    rot = rectangle(np.array([1.0, 2.0]), np.array([0.5, 0.5]), np.array([1.0, 1.0]))
    assert_allclose(inside_distance(np.array([1.0, 2.0]), rot), 0.5)


def test_inside_distance_ignores_repeated_vertices():
    dup = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    assert_allclose(inside_distance(np.array([0.25, 0.5]), dup), 0.25)


def test_point_in_polygon_margin():
    assert point_in_polygon(np.array([0.5, 0.5]), SQUARE, 0.4)
    assert not point_in_polygon(np.array([0.5, 0.5]), SQUARE, 0.6)
    assert not point_in_polygon(np.array([0.5, 0.5]), SQUARE[:2])


def test_regular_polygon_and_rectangle_are_ccw():
    assert _area(regular_polygon(np.zeros(2), 1.0, 16)) > 0
    assert_allclose(_area(regular_polygon(np.zeros(2), 1.0, 4)), 2.0)
    r = rectangle(np.zeros(2), np.array([0.2, 0.1]), np.array([0.0, -3.0]))
    assert_allclose(_area(r), 0.08)
