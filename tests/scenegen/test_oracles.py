"""Tests of scenegen.oracles (the geometric definitions of the symbols) on hand-made scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from scenegen.oracles import (
    CLOSE_DISTANCE,
    ORACLES,
    UPRIGHT_ANGLE,
    OracleError,
    close,
    holds,
    inside,
    on,
    upright,
)
from scenegen.samplers.upright import lean_pose
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.stability import check_steady
from scenegen.transforms import quat_from_axis_angle, quat_multiply

X_AXIS = np.array([1.0, 0.0, 0.0])
Y_AXIS = np.array([0.0, 1.0, 0.0])
Z_AXIS = np.array([0.0, 0.0, 1.0])
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def box(name, extents, pos, q=IDENTITY):
    return SceneObject(name, Box(tuple(extents)), np.asarray(pos, float), np.asarray(q, float))


def ball(name, r, pos):
    return SceneObject(name, Ball(r), np.asarray(pos, float))


def scene(*objs) -> Scene:
    return Scene(tuple(objs))


CUBE = (0.1, 0.1, 0.1)
TRAY = Tray((0.3, 0.2, 0.06), 0.01)  # inner |x| < 0.14, |y| < 0.09, floor top 1 cm up


def tray(pos=(0.0, 0.0, 0.03), q=IDENTITY, name="T"):
    return SceneObject(name, TRAY, np.asarray(pos, float), np.asarray(q, float))


# ------------------------------------------------------------------------------ upright
# (shape, base quaternion that turns the main axis to world z)
MAIN_AXIS_CASES = {
    "cylinder": (Cylinder(0.03, 0.15), IDENTITY),
    "box_long_z": (Box((0.04, 0.06, 0.2)), IDENTITY),
    "box_long_x": (Box((0.2, 0.06, 0.04)), quat_from_axis_angle(Y_AXIS, -math.pi / 2)),
    "box_long_y": (Box((0.06, 0.2, 0.04)), quat_from_axis_angle(X_AXIS, math.pi / 2)),
}


@pytest.mark.parametrize("case", sorted(MAIN_AXIS_CASES))
@pytest.mark.parametrize(
    ("tilt_deg", "expected"),
    [(0.0, True), (9.9, True), (10.0, True), (10.1, False), (45.0, False), (90.0, False)],
)
@pytest.mark.parametrize("tilt_axis", ["x", "y", "diag"])
def test_upright_threshold(case, tilt_deg, expected, tilt_axis):
    shape, base = MAIN_AXIS_CASES[case]
    axis = {"x": X_AXIS, "y": Y_AXIS, "diag": np.array([1.0, 1.0, 0.0])}[tilt_axis]
    q = quat_multiply(quat_from_axis_angle(axis, math.radians(tilt_deg)), base)
    o = SceneObject("X", shape, np.array([0.0, 0.0, 0.2]), q)
    assert_allclose(o.tilt(), math.radians(tilt_deg), atol=1e-9)
    assert upright(scene(o), "X") is expected, f"{case} tilted {tilt_deg}° about {tilt_axis}"
    assert holds("upright", scene(o), "X") is expected


@pytest.mark.parametrize("case", sorted(MAIN_AXIS_CASES))
@pytest.mark.parametrize(("tilt_deg", "expected"), [(175.0, True), (180.0, True), (169.0, False)])
def test_upright_upside_down(case, tilt_deg, expected):
    """The main axis has no direction: upside down is upright."""
    shape, base = MAIN_AXIS_CASES[case]
    q = quat_multiply(quat_from_axis_angle(X_AXIS, math.radians(tilt_deg)), base)
    o = SceneObject("X", shape, np.array([0.0, 0.0, 0.2]), q)
    assert upright(scene(o), "X") is expected


def test_upright_ignores_yaw():
    shape, base = MAIN_AXIS_CASES["box_long_x"]
    for yaw in np.linspace(0.0, 2 * math.pi, 7):
        q = quat_multiply(quat_from_axis_angle(Z_AXIS, yaw), base)
        assert upright(scene(SceneObject("X", shape, np.zeros(3) + 0.1, q)), "X")


def test_upright_main_axis_is_longest_edge():
    # longest edge local x lying along world x: the box lies, even though local z is vertical
    o = box("X", (0.2, 0.06, 0.04), (0.0, 0.0, 0.02))
    assert not upright(scene(o), "X")
    # same box standing on its small face
    o = box("X", (0.2, 0.06, 0.04), (0.0, 0.0, 0.1), quat_from_axis_angle(Y_AXIS, math.pi / 2))
    assert upright(scene(o), "X")


@pytest.mark.parametrize(
    "obj",
    [
        ball("X", 0.03, (0.0, 0.0, 0.03)),
        box("X", CUBE, (0.0, 0.0, 0.05)),
        box("X", (0.1, 0.1, 0.02), (0.0, 0.0, 0.01)),  # square plate: two equal longest edges
        box("X", (0.1, 0.02, 0.1), (0.0, 0.0, 0.05)),  # square plate standing on its edge
        box("X", (0.1, 0.0995, 0.03), (0.0, 0.0, 0.015)),  # within 1%: counts as equal
        tray(name="X"),
    ],
    ids=["ball", "cube", "square_plate", "square_plate_standing", "almost_square", "tray"],
)
def test_upright_undefined(obj):
    sc = scene(obj)
    with pytest.raises(OracleError, match="undefined"):
        upright(sc, "X")
    with pytest.raises(OracleError):
        holds("upright", sc, "X")
    assert not ORACLES["upright"].defined(sc, "X")


def test_upright_defined_just_beyond_one_percent():
    sc = scene(box("X", (0.1, 0.098, 0.03), (0.0, 0.0, 0.015)))
    assert ORACLES["upright"].defined(sc, "X")
    assert upright(sc, "X") is False  # the longest edge (x) lies horizontally


def test_upright_angle_constant():
    assert_allclose(UPRIGHT_ANGLE, math.radians(10.0))


# ------------------------------------------------------------------------------ close
@pytest.mark.parametrize(("dist", "expected"), [(0.0, True), (0.149, True), (0.151, False)])
@pytest.mark.parametrize("direction", [(1, 0, 0), (0, 1, 0), (1, 1, 0), (1, -2, 3)])
def test_close_threshold(dist, expected, direction):
    d = np.asarray(direction, float)
    d /= np.linalg.norm(d)
    a = ball("a", 0.01, (0.1, 0.1, 0.2))
    b = ball("b", 0.01, a.position + dist * d)
    sc = scene(a, b)
    assert close(sc, "a", "b") is expected
    assert close(sc, "b", "a") is expected  # symmetric
    assert holds("close", sc, "a", "b") is expected


def test_close_uses_centres_not_surfaces():
    # surfaces 1 cm apart but centres 0.31 m apart: not close
    a = box("a", (0.3, 0.1, 0.1), (0.0, 0.0, 0.05))
    b = box("b", (0.3, 0.1, 0.1), (0.31, 0.0, 0.05))
    assert not close(scene(a, b), "a", "b")
    assert_allclose(CLOSE_DISTANCE, 0.15)


# ------------------------------------------------------------------------------ on
def _y():
    return box("Y", CUBE, (0.0, 0.0, 0.05))


def test_on_box_centred_on_box():
    sc = scene(box("X", (0.06, 0.06, 0.06), (0.0, 0.0, 0.13)), _y())
    assert check_steady(sc).steady
    assert on(sc, "X", "Y")
    assert not on(sc, "Y", "X")  # X under Y
    assert holds("on", sc, "X", "Y")


def test_on_box_off_centre_still_on():
    sc = scene(box("X", (0.06, 0.06, 0.06), (0.04, -0.03, 0.13)), _y())
    assert on(sc, "X", "Y")


def test_on_box_beside_box_on_table():
    # touching Y's side, both on the table: centre below Y's top
    sc = scene(box("X", (0.06, 0.06, 0.06), (0.08, 0.0, 0.03)), _y())
    assert not on(sc, "X", "Y")
    # a tall box beside Y: centre above Y's top and touching, but the table holds it
    tall = scene(box("X", (0.06, 0.06, 0.3), (0.08, 0.0, 0.15)), _y())
    assert tall["X"].position[2] > tall["Y"].top_z()
    assert not on(tall, "X", "Y")


@pytest.mark.parametrize(("gap", "expected"), [(0.0, True), (0.004, True), (0.006, False)])
def test_on_touch_tolerance(gap, expected):
    # X floats ``gap`` above Y: the oracle only asks for touching within 5 mm
    sc = scene(box("X", (0.06, 0.06, 0.06), (0.0, 0.0, 0.13 + gap)), _y())
    assert on(sc, "X", "Y") is expected


def test_on_stack_of_three():
    sc = scene(
        box("X", (0.04, 0.04, 0.04), (0.0, 0.0, 0.17)),
        box("Z", (0.06, 0.06, 0.05), (0.0, 0.0, 0.125)),
        _y(),
    )
    assert check_steady(sc).steady
    assert on(sc, "X", "Z")
    assert on(sc, "Z", "Y")
    assert not on(sc, "X", "Y"), "X is above Y but does not touch it"
    assert not on(sc, "Y", "Z")


def test_on_ball_on_box():
    sc = scene(ball("X", 0.03, (0.0, 0.0, 0.13)), _y())
    assert check_steady(sc).steady
    assert on(sc, "X", "Y")


def test_on_cylinder_on_box():
    sc = scene(SceneObject("X", Cylinder(0.03, 0.12), np.array([0.0, 0.0, 0.16])), _y())
    assert on(sc, "X", "Y")


def test_on_thin_plate():
    # a 4 mm plate lifts X clear of the table: X is on the plate
    plate = box("P", (0.2, 0.2, 0.004), (0.0, 0.0, 0.002))
    x = box("X", (0.06, 0.06, 0.06), (0.0, 0.0, 0.034))
    sc = scene(x, plate)
    assert check_steady(sc).steady
    assert on(sc, "X", "P")


def test_on_thinner_than_contact_tolerance_is_table():
    # a plate thinner than tol.contact (1 mm): X counts as supported by the table alone
    plate = box("P", (0.2, 0.2, 0.0008), (0.0, 0.0, 0.0004))
    x = box("X", (0.06, 0.06, 0.06), (0.0, 0.0, 0.0308))
    assert not on(scene(x, plate), "X", "P")


def test_on_box_in_tray():
    t = tray()
    b = box("X", (0.08, 0.08, 0.04), (0.02, 0.01, 0.01 + 0.02))  # on the tray's floor
    sc = scene(b, t)
    assert check_steady(sc).steady
    assert not on(sc, "X", "T"), "X's centre is below the tray's rim"
    assert inside(sc, "X", "T")


def test_on_ball_in_tray():
    sc = scene(ball("X", 0.02, (0.0, 0.0, 0.03)), tray())
    assert not on(sc, "X", "T")
    assert inside(sc, "X", "T")


def test_on_box_on_tray_rim():
    # a long box bridging the tray, resting on both rims (top at z = 0.06)
    sc = scene(box("X", (0.32, 0.04, 0.02), (0.0, 0.0, 0.07)), tray())
    assert check_steady(sc).steady
    assert on(sc, "X", "T")
    assert not inside(sc, "X", "T")


def test_on_leaning_box_is_not_on_its_wall():
    lean = Box((0.04, 0.08, 0.2))
    pos, q, wall_x = lean_pose(lean, math.radians(20.0), 1)
    x = SceneObject("X", lean, pos, q)
    wall = box("W", (0.1, 0.15, 0.22), (wall_x + 0.05 - 2e-4, 0.0, 0.11))
    sc = scene(x, wall)
    assert check_steady(sc).steady
    assert not on(sc, "X", "W"), "the leaning box's centre is below the wall's top"
    assert not on(sc, "W", "X")


# ------------------------------------------------------------------------------ inside
@pytest.mark.parametrize(
    ("local", "expected"),
    [
        ((0.0, 0.0, 0.0), True),
        ((0.139, 0.0, 0.0), True),  # just inside the +x inner wall (0.14)
        ((0.141, 0.0, 0.0), False),  # just outside
        ((-0.139, 0.0, 0.0), True),
        ((-0.141, 0.0, 0.0), False),
        ((0.0, 0.089, 0.0), True),  # inner y wall at 0.09
        ((0.0, -0.091, 0.0), False),
        ((0.139, 0.089, 0.0), True),  # inner corner
        ((0.0, 0.0, -0.019), True),  # just above the floor top (local -0.02)
        ((0.0, 0.0, -0.021), False),  # in the floor
        ((0.0, 0.0, 0.029), True),  # just below the rim (local 0.03)
        ((0.0, 0.0, 0.031), False),  # above the rim
    ],
)
@pytest.mark.parametrize("yaw_deg", [0.0, 30.0])
def test_inside_boundaries(local, expected, yaw_deg):
    t = tray((0.1, -0.05, 0.03), quat_from_axis_angle(Z_AXIS, math.radians(yaw_deg)))
    p = t.to_world(np.asarray(local, float))
    sc = scene(ball("X", 0.001, p), t)
    assert inside(sc, "X", "T") is expected, f"local {local}, yaw {yaw_deg}°"
    assert holds("inside", sc, "X", "T") is expected


def test_inside_rotated_tray_uses_its_frame():
    t = tray((0.0, 0.0, 0.03), quat_from_axis_angle(Z_AXIS, math.radians(30.0)))
    # world offset (0.13, 0.08): inside an unrotated tray, but local x = 0.153 > 0.14 here
    p = np.array([0.13, 0.08, 0.03])
    assert inside(scene(ball("X", 0.001, p), tray()), "X", "T")
    assert not inside(scene(ball("X", 0.001, p), t), "X", "T")
    # world offset (0.11, -0.06): local (0.065, -0.107): outside in y when rotated
    p2 = np.array([0.11, -0.06, 0.03])
    assert inside(scene(ball("X", 0.001, p2), tray()), "X", "T")
    assert not inside(scene(ball("X", 0.001, p2), t), "X", "T")
    # and a point inside the rotated tray only: along its long axis
    u = np.array([math.cos(math.radians(30.0)), math.sin(math.radians(30.0)), 0.0])
    p3 = np.array([0.0, 0.0, 0.03]) + 0.135 * u
    assert inside(scene(ball("X", 0.001, p3), t), "X", "T")


def test_inside_stacked_high_in_tray():
    t = tray()
    low = box("A", (0.08, 0.08, 0.04), (0.0, 0.0, 0.03))  # on the floor, top at 0.05
    high = box("B", (0.06, 0.06, 0.04), (0.0, 0.0, 0.07))  # on A: centre above the rim
    sc = scene(low, high, t)
    assert check_steady(sc).steady
    assert inside(sc, "A", "T")
    assert not inside(sc, "B", "T"), "B's centre is above the rim"
    assert on(sc, "B", "A")
    assert not on(sc, "B", "T")


def test_inside_not_a_tray():
    # X's centre lies inside Y's volume (a box): inside is only defined by trays
    sc = scene(ball("X", 0.001, (0.0, 0.0, 0.05)), _y())
    assert inside(sc, "X", "Y") is False
    assert holds("inside", sc, "X", "Y") is False


def test_inside_of_tray_in_tray_is_by_centre():
    big = SceneObject("T", Tray((0.4, 0.3, 0.08), 0.01), np.array([0.0, 0.0, 0.04]))
    small = tray((0.0, 0.0, 0.01 + 0.03), name="S")
    sc = scene(small, big)
    assert check_steady(sc).steady
    assert inside(sc, "S", "T")
    # by the definition (centres only) the big tray's centre lies in the small one's cavity
    assert inside(sc, "T", "S")


# ------------------------------------------------------------------------------ holds
def _two():
    return scene(box("X", (0.06, 0.06, 0.06), (0.0, 0.0, 0.13)), _y())


@pytest.mark.parametrize("symbol", ["close", "on", "inside"])
def test_holds_dispatch_matches_oracles(symbol):
    sc = _two()
    fn = {"close": close, "on": on, "inside": inside}[symbol]
    for a, b in (("X", "Y"), ("Y", "X")):
        assert holds(symbol, sc, a, b) is fn(sc, a, b)


def test_oracles_table():
    assert {k: v.arity for k, v in ORACLES.items()} == {
        "upright": 1,
        "close": 2,
        "on": 2,
        "inside": 2,
    }
    for name, o in ORACLES.items():
        assert o.name == name


def test_holds_unknown_symbol():
    with pytest.raises(OracleError, match="no oracle for symbol 'under'"):
        holds("under", _two(), "X", "Y")


@pytest.mark.parametrize(
    ("symbol", "args"),
    [("upright", ("X", "Y")), ("upright", ()), ("close", ("X",)), ("on", ("X", "Y", "X"))],
)
def test_holds_wrong_arity(symbol, args):
    with pytest.raises(OracleError, match="argument"):
        holds(symbol, _two(), *args)


@pytest.mark.parametrize("symbol", ["close", "on", "inside"])
def test_holds_same_argument_twice(symbol):
    sc = _two()
    with pytest.raises(OracleError, match="must be different"):
        holds(symbol, sc, "X", "X")
    assert not ORACLES[symbol].defined(sc, "X", "X")
    assert ORACLES[symbol].defined(sc, "X", "Y")


@pytest.mark.parametrize(
    ("symbol", "args"),
    [
        ("upright", ("nope",)),
        ("close", ("X", "nope")),
        ("on", ("nope", "Y")),
        ("inside", ("X", "nope")),
    ],
)
def test_holds_unknown_name(symbol, args):
    with pytest.raises(KeyError, match="nope"):
        holds(symbol, _two(), *args)


def test_oracle_error_is_value_error():
    assert issubclass(OracleError, ValueError)
