"""Tests of scenegen.collision on hand-made poses, against closed forms."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from numpy.testing import assert_allclose

from scenegen.collision import (
    FCLBackend,
    Penetration,
    default_backend,
    penetrations,
    signed_distance,
    table_penetration,
)
from scenegen.scene import Scene, SceneObject, Table
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.tolerance import tolerances
from scenegen.transforms import quat_from_axis_angle

Z = np.array([0.0, 0.0, 1.0])


def box(name, extents, pos, q=(1.0, 0.0, 0.0, 0.0)):
    return SceneObject(name, Box(tuple(extents)), np.asarray(pos, float), np.asarray(q, float))


def ball(name, r, pos):
    return SceneObject(name, Ball(r), np.asarray(pos, float))


@pytest.fixture(scope="module")
def be():
    return FCLBackend()


# ------------------------------------------------------------------------------ closed forms
@pytest.mark.parametrize(
    ("ra", "rb", "offset"),
    [(0.05, 0.03, (0.1, 0.0, 0.0)), (0.02, 0.02, (0.03, 0.04, 0.05)), (0.1, 0.01, (0, 0, 0.3))],
)
def test_ball_ball_distance(be, ra, rb, offset):
    a = ball("a", ra, (0.0, 0.0, 0.2))
    b = ball("b", rb, np.array([0.0, 0.0, 0.2]) + offset)
    expected = float(np.linalg.norm(offset)) - ra - rb
    assert_allclose(be.signed_distance(a, b), expected, atol=1e-9)
    assert_allclose(be.signed_distance(b, a), expected, atol=1e-9)


def test_ball_ball_overlap(be):
    a = ball("a", 0.05, (0.0, 0.0, 0.1))
    b = ball("b", 0.05, (0.097, 0.0, 0.1))
    assert_allclose(be.signed_distance(a, b), -0.003, atol=1e-6)


@pytest.mark.parametrize("gap", [0.001, 0.01, 0.1])
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_ball_box_face_distance(be, gap, axis):
    bx = box("bx", (0.1, 0.2, 0.3), (0.0, 0.0, 0.5))
    half = np.array([0.05, 0.1, 0.15])
    p = np.array([0.0, 0.0, 0.5])
    p[axis] += half[axis] + 0.02 + gap
    s = ball("s", 0.02, p)
    assert_allclose(be.signed_distance(s, bx), gap, atol=1e-9)
    d, pa, pb = be.nearest_points(s, bx)
    assert_allclose(d, gap, atol=1e-9)
    assert_allclose(np.linalg.norm(pa - pb), gap, atol=1e-9)


def test_ball_box_corner_distance(be):
    bx = box("bx", (0.1, 0.1, 0.1), (0.0, 0.0, 0.05))
    corner = np.array([0.05, 0.05, 0.1])
    s = ball("s", 0.02, corner + 0.05 * np.ones(3) / math.sqrt(3))
    assert_allclose(be.signed_distance(s, bx), 0.03, atol=1e-9)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("gap", [0.003, 0.03])
def test_box_box_separated_along_axis(be, axis, gap):
    a = box("a", (0.1, 0.2, 0.3), (0.0, 0.0, 0.5))
    e = np.array([0.1, 0.2, 0.3])
    p = np.array([0.0, 0.0, 0.5])
    p[axis] += e[axis] + gap  # same size: centres one edge plus the gap apart
    b = box("b", e, p)
    assert_allclose(be.signed_distance(a, b), gap, atol=1e-9)
    assert_allclose(signed_distance(a, b), gap, atol=1e-9)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_box_box_overlap_2mm(be, axis):
    a = box("a", (0.1, 0.1, 0.1), (0.0, 0.0, 0.05))
    p = np.array([0.0, 0.0, 0.05])
    p[axis] += 0.1 - 0.002
    b = box("b", (0.1, 0.1, 0.1), p)
    assert_allclose(be.signed_distance(a, b), -0.002, atol=1e-7)
    assert_allclose(be.signed_distance(b, a), -0.002, atol=1e-7)


def test_rotated_boxes_separated(be):
    psi = 0.6
    q = quat_from_axis_angle(Z, psi)
    u = np.array([math.cos(psi), math.sin(psi), 0.0])
    a = box("a", (0.2, 0.1, 0.1), (0.1, 0.1, 0.05), q)
    b = box("b", (0.2, 0.1, 0.1), a.position + (0.2 + 0.015) * u, q)
    assert_allclose(be.signed_distance(a, b), 0.015, atol=1e-9)


def test_cylinder_distances(be):
    c1 = SceneObject("c1", Cylinder(0.03, 0.1), np.array([0.0, 0.0, 0.05]))
    c2 = SceneObject("c2", Cylinder(0.03, 0.1), np.array([0.07, 0.0, 0.05]))
    assert_allclose(be.signed_distance(c1, c2), 0.01, atol=1e-6)
    top = ball("top", 0.02, (0.0, 0.0, 0.1 + 0.02 + 0.004))
    assert_allclose(be.signed_distance(c1, top), 0.004, atol=1e-6)


def test_default_backend_is_fcl():
    assert isinstance(default_backend(), FCLBackend)


# ------------------------------------------------------------------------------ touching
_TOUCH_SCRIPT = textwrap.dedent(
    """
    import json, math
    import numpy as np
    from scenegen.collision import FCLBackend
    from scenegen.scene import SceneObject
    from scenegen.shapes import Ball, Box
    from scenegen.transforms import quat_from_axis_angle
    be = FCLBackend()
    out = []
    bx = SceneObject("bx", Box((0.1, 0.1, 0.1)), np.array([0.0, 0.0, 0.05]))
    r = 0.03
    s2, s3 = 1 / math.sqrt(2), 1 / math.sqrt(3)
    pts = [
        (0.05 + r, 0.0, 0.05),                            # face
        (0.0, 0.0, 0.1 + r),                              # top face
        (0.05 + r * s2, 0.05 + r * s2, 0.05),             # edge
        (0.05 + r * s3, 0.05 + r * s3, 0.1 + r * s3),     # corner
    ]
    for p in pts:
        s = SceneObject("s", Ball(r), np.array(p))
        out.append(be.signed_distance(s, bx))
        out.append(be.signed_distance(bx, s))
    psi = 0.7
    q = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), psi)
    rb = SceneObject("rb", Box((0.2, 0.1, 0.1)), np.array([0.0, 0.0, 0.05]), q)
    d = np.array([math.cos(psi), math.sin(psi), 0.0])
    s = SceneObject("s", Ball(r), rb.position + d * (0.1 + r))
    out.append(be.signed_distance(s, rb))
    print(json.dumps(out))
    """
)


def test_exactly_touching_sphere_box_does_not_crash():
    """FCL's signed distance aborts the process here; the backend must not (run isolated)."""
    res = subprocess.run(
        [sys.executable, "-c", _TOUCH_SCRIPT], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, f"process died (rc {res.returncode}): {res.stderr[-2000:]}"
    vals = json.loads(res.stdout.strip().splitlines()[-1])
    assert len(vals) == 9
    assert_allclose(vals, 0.0, atol=1e-9)


def test_touching_boxes_are_zero_distance(be):
    a = box("a", (0.1, 0.1, 0.1), (0.0, 0.0, 0.05))
    b = box("b", (0.1, 0.1, 0.1), (0.0, 0.0, 0.15))
    assert_allclose(be.signed_distance(a, b), 0.0, atol=1e-9)
    assert penetrations(Scene((a, b)), threshold=1e-9) == []


# ------------------------------------------------------------------------------ trays
TRAY = Tray((0.3, 0.2, 0.06), 0.01)


def _tray(pos=(0.0, 0.0, 0.03), q=(1.0, 0.0, 0.0, 0.0)):
    return SceneObject("tr", TRAY, np.asarray(pos, float), np.asarray(q, float))


def test_ball_inside_tray_does_not_penetrate(be):
    tr = _tray()
    # resting on the floor (floor top at z = 0.01)
    s = ball("s", 0.02, (0.05, -0.03, 0.01 + 0.02))
    assert_allclose(be.signed_distance(s, tr), 0.0, atol=1e-9)
    # hovering in the middle: nearest part is the floor, 5 mm away
    s2 = ball("s2", 0.02, (0.0, 0.0, 0.035))
    assert_allclose(be.signed_distance(s2, tr), 0.005, atol=1e-9)
    assert penetrations(Scene((tr, s, s2))) == []


def test_ball_near_tray_wall_inside(be):
    tr = _tray()
    # inner face of the +x wall at x = 0.14; ball 4 mm away from it, well above the floor
    s = ball("s", 0.015, (0.14 - 0.015 - 0.004, 0.0, 0.045))
    assert_allclose(be.signed_distance(s, tr), 0.004, atol=1e-9)


def test_ball_through_tray_wall_penetrates(be):
    tr = _tray()
    s = ball("s", 0.02, (0.145, 0.0, 0.03))  # centred in the +x wall (x in [0.14, 0.15])
    d = be.signed_distance(s, tr)
    assert d < -0.01, d
    assert_allclose(d, -0.025, atol=1e-6)  # pushed out through the outer face
    pens = penetrations(Scene((tr, s)))
    assert [(p.a, p.b) for p in pens] == [("tr", "s")]


def test_box_in_rotated_tray(be):
    q = quat_from_axis_angle(Z, math.radians(30.0))
    tr = _tray((0.1, 0.1, 0.03), q)
    inside = box("bx", (0.08, 0.08, 0.04), (0.1, 0.1, 0.01 + 0.02), q)
    assert_allclose(be.signed_distance(inside, tr), 0.0, atol=1e-9)
    assert penetrations(Scene((tr, inside))) == []
    # an unrotated long box through the walls
    long = box("long", (0.4, 0.04, 0.04), (0.1, 0.1, 0.045))
    assert be.signed_distance(long, tr) < -0.005


# ------------------------------------------------------------------------------ penetrations
@pytest.mark.parametrize(
    ("overlap", "found"), [(0.0, False), (0.0005, False), (0.0009, False), (0.0011, True)]
)
def test_penetrations_threshold_is_contact_tolerance(overlap, found):
    a = box("a", (0.1, 0.1, 0.1), (0.0, 0.0, 0.05))
    b = box("b", (0.1, 0.1, 0.1), (0.1 - overlap, 0.0, 0.05))
    pens = penetrations(Scene((a, b)))
    assert bool(pens) == found, pens
    if found:
        assert pens[0].a == "a"
        assert pens[0].b == "b"
        assert_allclose(pens[0].depth, overlap, atol=1e-7)


def test_penetrations_explicit_threshold_and_tolerances():
    a = box("a", (0.1, 0.1, 0.1), (0.0, 0.0, 0.05))
    b = box("b", (0.1, 0.1, 0.1), (0.0995, 0.0, 0.05))  # 0.5 mm overlap
    sc = Scene((a, b))
    assert penetrations(sc) == []
    pens = penetrations(sc, threshold=0.0001)
    assert len(pens) == 1
    assert_allclose(pens[0].depth, 0.0005, atol=1e-7)
    with tolerances(contact=0.0003):
        assert len(penetrations(sc)) == 1
    assert penetrations(sc) == []


def test_penetrations_sorted_deepest_first():
    a = box("a", (0.1, 0.1, 0.1), (0.0, 0.0, 0.05))
    b = box("b", (0.1, 0.1, 0.1), (0.1 - 0.002, 0.0, 0.05))
    c = box("c", (0.1, 0.1, 0.1), (-0.1 + 0.005, 0.0, 0.05))
    d = box("d", (0.1, 0.1, 0.1), (0.3, 0.0, 0.05 - 0.003))  # 3 mm into the table
    pens = penetrations(Scene((a, b, c, d)))
    got = [(p.a, p.b) for p in pens]
    assert got == [("a", "c"), ("d", "table"), ("a", "b")], got
    assert_allclose([p.depth for p in pens], [0.005, 0.003, 0.002], atol=1e-7)
    assert str(pens[0]) == "a penetrates c by 5.0 mm"


@pytest.mark.parametrize(
    ("z", "depth"), [(0.05, 0.0), (0.06, 0.0), (0.0495, 0.0005), (0.048, 0.002)]
)
def test_table_penetration_box(z, depth):
    o = box("x", (0.1, 0.1, 0.1), (0.0, 0.0, z))
    assert_allclose(table_penetration(o, Table()), depth, atol=1e-12)
    pens = penetrations(Scene((o,)))
    if depth > 1e-3:
        assert pens == [Penetration("x", "table", pytest.approx(depth))]
    else:
        assert pens == []


def test_table_penetration_tilted_box_and_ball():
    q = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.radians(45.0))
    o = box("x", (0.1, 0.1, 0.1), (0.0, 0.0, 0.05), q)  # lowest edge 0.05*(sqrt2-1) below z=0
    assert_allclose(table_penetration(o, Table()), 0.05 * (math.sqrt(2) - 1), atol=1e-12)
    s = ball("s", 0.02, (0.1, 0.1, 0.017))
    assert_allclose(table_penetration(s, Table()), 0.003, atol=1e-12)


def test_table_penetration_only_over_the_table():
    t = Table((1.2, 0.8))
    off = box("x", (0.1, 0.1, 0.1), (0.7, 0.0, 0.04))  # x in [0.65, 0.75], table ends at 0.6
    assert table_penetration(off, t) == 0.0
    edge = box("y", (0.1, 0.1, 0.1), (0.6, 0.0, 0.04))  # half over the table
    assert_allclose(table_penetration(edge, t), 0.01, atol=1e-12)


@pytest.mark.parametrize("case", ["box_on_lying_cylinder", "box_on_standing_cylinder"])
def test_nearest_points_of_exactly_touching_pair_lie_on_contact(be, case):
    """Regression: FCL leaves the nearest points at (0, 0, 0) for these touching pairs."""
    if case == "box_on_lying_cylinder":
        q = quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.pi / 2)
        c = SceneObject("c", Cylinder(0.03, 0.12), np.array([0.3, 0.2, 0.03]), q)
        b = box("b", (0.1, 0.1, 0.02), (0.3, 0.2, 0.07))
    else:
        c = SceneObject("c", Cylinder(0.03, 0.12), np.array([0.3, 0.2, 0.06]))
        b = box("b", (0.1, 0.1, 0.02), (0.3, 0.2, 0.13))
    d, pa, _ = be.nearest_points(b, c)
    assert_allclose(d, 0.0, atol=1e-9)
    # the contact lies on the plane z = b's bottom, above the cylinder
    assert_allclose(pa[2], b.bottom_z(), atol=1e-6)
    assert_allclose(pa[:2], [0.3, 0.2], atol=0.06)
