"""Tests of scenegen.stability (the analytic steadiness check) on hand-made scenes."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from scenegen.samplers.upright import lean_pose
from scenegen.scene import Scene, SceneObject, Table
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.stability import (
    TABLE,
    RestMode,
    check_steady,
    is_steady,
    rest_mode,
    supported_by_table_alone,
    top_surfaces,
)
from scenegen.tolerance import tol, tolerances
from scenegen.transforms import quat_from_axis_angle, quat_multiply

X_AXIS = np.array([1.0, 0.0, 0.0])
Y_AXIS = np.array([0.0, 1.0, 0.0])
Z_AXIS = np.array([0.0, 0.0, 1.0])
LYING = quat_from_axis_angle(X_AXIS, math.pi / 2)  # cylinder axis along world y


def box(name, extents, pos, q=(1.0, 0.0, 0.0, 0.0)):
    return SceneObject(name, Box(tuple(extents)), np.asarray(pos, float), np.asarray(q, float))


def ball(name, r, pos):
    return SceneObject(name, Ball(r), np.asarray(pos, float))


def cyl(name, r, h, pos, q=(1.0, 0.0, 0.0, 0.0)):
    return SceneObject(name, Cylinder(r, h), np.asarray(pos, float), np.asarray(q, float))


def on_table(obj: SceneObject, z: float = 0.0) -> SceneObject:
    """The object moved vertically so that its lowest point is at height ``z``."""
    return obj.moved(obj.position + np.array([0.0, 0.0, z - obj.bottom_z()]))


def codes(report) -> list[tuple[str, str]]:
    return [(i.object, i.code) for i in report.issues]


def check(*objs):
    return check_steady(Scene(tuple(objs)))


CUBE = (0.1, 0.1, 0.1)
TRAY = Tray((0.3, 0.2, 0.06), 0.01)


# ------------------------------------------------------------------------------ steady scenes
def test_single_box_steady():
    r = check(box("a", CUBE, (0.0, 0.0, 0.05)))
    assert r.steady, str(r)
    assert bool(r)
    assert str(r) == "steady"
    assert r.supports == {"a": (TABLE,)}
    assert r.modes == {"a": RestMode.FLAT}
    assert_allclose(r.margins["a"], 0.05, atol=1e-12)


def test_stack_of_three_steady():
    r = check(
        box("a", CUBE, (0.0, 0.0, 0.05)),
        box("b", (0.08, 0.08, 0.08), (0.005, 0.0, 0.14)),
        box("c", (0.06, 0.06, 0.06), (0.0, -0.005, 0.21)),
    )
    assert r.steady, str(r)
    assert r.supports == {"a": (TABLE,), "b": ("a",), "c": ("b",)}
    # c's footprint lies wholly on b: its margin is its own half width
    assert_allclose(r.margins["c"], 0.03, atol=1e-9)
    # b carries c: the load's COM (mass-weighted) against b's own footprint on a
    mb, mc = 0.08**3, 0.06**3
    com = (mb * np.array([0.005, 0.0]) + mc * np.array([0.0, -0.005])) / (mb + mc)
    expected = min(0.045 - com[0], com[0] + 0.035, 0.04 - abs(com[1]))
    assert_allclose(r.margins["b"], expected, atol=1e-9)


def test_standing_cylinder_on_box_steady():
    r = check(box("a", CUBE, (0.0, 0.0, 0.05)), cyl("c", 0.03, 0.12, (0.0, 0.0, 0.16)))
    assert r.steady, str(r)
    assert r.modes["c"] is RestMode.FLAT
    assert r.supports["c"] == ("a",)
    # inscribed 16-gon: the margin is the apothem r cos(pi/16)
    assert_allclose(r.margins["c"], 0.03 * math.cos(math.pi / 16), rtol=1e-9)


def test_lying_cylinder_steady():
    r = check(cyl("c", 0.03, 0.12, (0.1, 0.1, 0.03), LYING))
    assert r.steady, str(r)
    assert r.modes["c"] is RestMode.LINE
    assert r.supports["c"] == (TABLE,)
    assert_allclose(r.margins["c"], 0.06, atol=1e-9)


def test_ball_on_table_steady():
    r = check(ball("s", 0.03, (0.1, 0.1, 0.03)))
    assert r.steady, str(r)
    assert r.modes["s"] is RestMode.POINT
    assert r.supports["s"] == (TABLE,)


def test_ball_near_table_edge_off_support():
    # contact point 1 mm from the table edge (x = 0.6): less than the 3 mm support margin
    r = check(ball("s", 0.03, (0.599, 0.0, 0.03)))
    assert codes(r) == [("s", "off_support")], str(r)


def test_ball_in_tray_steady():
    tr = SceneObject("tr", TRAY, np.array([0.0, 0.0, 0.03]))
    s = ball("s", 0.02, (0.05, 0.02, 0.01 + 0.02))  # on the floor (top at z = 0.01)
    r = check(tr, s)
    assert r.steady, str(r)
    assert r.supports == {"tr": (TABLE,), "s": ("tr",)}


def test_box_bridging_two_boxes_steady():
    r = check(
        box("a", CUBE, (-0.1, 0.0, 0.05)),
        box("b", CUBE, (0.1, 0.0, 0.05)),
        box("c", (0.3, 0.08, 0.02), (0.0, 0.0, 0.11)),
    )
    assert r.steady, str(r)
    assert set(r.supports["c"]) == {"a", "b"}
    # the support region is the hull of both contact patches: x in [-0.15, 0.15], y +-0.04
    assert_allclose(r.margins["c"], 0.04, atol=1e-9)


def test_top_surfaces():
    a = box("a", CUBE, (0.0, 0.0, 0.05))
    ((z, poly),) = top_surfaces(a)
    assert_allclose(z, 0.1)
    assert_allclose(np.sort(poly[:, 0]), [-0.05, -0.05, 0.05, 0.05], atol=1e-12)
    assert top_surfaces(ball("s", 0.03, (0, 0, 0.03))) == []
    assert top_surfaces(cyl("c", 0.03, 0.1, (0, 0, 0.03), LYING)) == []
    tr = top_surfaces(SceneObject("tr", TRAY, np.array([0.0, 0.0, 0.03])))
    assert len(tr) == 5  # floor and four rims
    assert_allclose(tr[0][0], 0.01, atol=1e-12)
    assert_allclose([z for z, _ in tr[1:]], 0.06, atol=1e-12)


# ------------------------------------------------------------------------------ penetration
def test_penetration_into_box_2mm():
    r = check(box("a", CUBE, (0.0, 0.0, 0.05)), box("b", (0.06, 0.06, 0.06), (0.0, 0.0, 0.128)))
    assert not r.steady
    pen = [i for i in r.issues if i.code == "penetration"]
    assert len(pen) == 1, str(r)
    assert pen[0].object == "a"
    assert "a penetrates b by 2.0 mm" in pen[0].message


def test_penetration_side_by_side_2mm():
    r = check(box("a", CUBE, (0.0, 0.0, 0.05)), box("b", CUBE, (0.098, 0.0, 0.05)))
    assert codes(r) == [("a", "penetration")], str(r)


def test_penetration_into_table_2mm():
    r = check(box("a", CUBE, (0.0, 0.0, 0.048)))
    assert ("a", "penetration") in codes(r), str(r)
    assert "penetrates table by 2.0 mm" in r.issues[0].message


@pytest.mark.parametrize("overlap", [0.0005, 0.0009])
def test_small_overlap_is_touching(overlap):
    r = check(
        box("a", CUBE, (0.0, 0.0, 0.05)), box("b", (0.06, 0.06, 0.06), (0, 0, 0.13 - overlap))
    )
    assert r.steady, str(r)
    r = check(box("a", CUBE, (0.0, 0.0, 0.05 - overlap)))
    assert r.steady, str(r)


# ------------------------------------------------------------------------------ floating
def test_floating_2mm_above_table():
    r = check(box("a", CUBE, (0.0, 0.0, 0.052)))
    assert codes(r) == [("a", "floating")], str(r)
    assert r.supports["a"] == ()


def test_floating_above_box():
    r = check(box("a", CUBE, (0.0, 0.0, 0.05)), box("b", (0.06, 0.06, 0.06), (0, 0, 0.132)))
    assert codes(r) == [("b", "floating")], str(r)


def test_contact_tolerance_changes_resting():
    a = box("a", CUBE, (0.0, 0.0, 0.0505))  # 0.5 mm gap: resting by default
    assert check(a).steady
    with tolerances(contact=0.0003):
        assert codes(check(a)) == [("a", "floating")]
    assert check(a).steady, "tolerances() must restore the old value"


# ------------------------------------------------------------------------------ off_support
def test_overhang_com_beyond_edge():
    # b's centre 1 cm beyond a's edge (x = 0.05)
    r = check(box("a", CUBE, (0.0, 0.0, 0.05)), box("b", CUBE, (0.06, 0.0, 0.15)))
    assert codes(r) == [("b", "off_support")], str(r)
    assert_allclose(r.margins["b"], -0.01, atol=1e-9)
    assert "tips over" in r.issues[0].message


def test_overhang_com_inside_edge():
    r = check(box("a", CUBE, (0.0, 0.0, 0.05)), box("b", CUBE, (0.04, 0.0, 0.15)))
    assert r.steady, str(r)
    assert_allclose(r.margins["b"], 0.01, atol=1e-9)


def test_load_rule_stack_com_outside():
    a = box("a", CUBE, (0.0, 0.0, 0.05))
    b = box("b", (0.1, 0.1, 0.02), (0.04, 0.0, 0.11))  # own COM 1 cm inside a
    c = box("c", (0.1, 0.1, 0.02), (0.085, 0.0, 0.13))  # own COM 5 mm inside b
    # each alone is fine
    assert check(a, b).steady
    assert check(box("b2", (0.1, 0.1, 0.02), (0.0, 0.0, 0.01)), c.moved(np.array([0.045, 0, 0.03])))
    r = check(a, b, c)
    assert codes(r) == [("b", "off_support")], str(r)
    # b + c (equal masses): COM at x = 0.0625, 12.5 mm beyond a's edge
    assert_allclose(r.margins["b"], -0.0125, atol=1e-9)
    assert_allclose(r.margins["c"], 0.005, atol=1e-9)
    assert "centre of mass of its stack" in r.issues[0].message


@pytest.mark.parametrize(
    ("offset", "margin", "steady_default", "changed", "steady_changed"),
    [
        (0.046, 0.004, True, 0.005, False),
        (0.048, 0.002, False, 0.001, True),
    ],
)
def test_support_margin_tolerance_moves_the_verdict(
    offset, margin, steady_default, changed, steady_changed
):
    scene = Scene((box("a", CUBE, (0.0, 0.0, 0.05)), box("b", CUBE, (offset, 0.0, 0.15))))
    r = check_steady(scene)
    assert_allclose(r.margins["b"], margin, atol=1e-9)
    assert r.steady is steady_default, str(r)
    with tolerances(support_margin=changed) as t:
        assert t.support_margin == changed
        assert is_steady(scene) is steady_changed
    assert tol.support_margin == 3e-3
    assert is_steady(scene) is steady_default


def test_tolerances_rejects_unknown_field():
    with pytest.raises(TypeError, match="unknown field"), tolerances(no_such_thing=1.0):
        pass


# ------------------------------------------------------------------------------ carried_by_unstable
def test_box_on_ball():
    s = ball("s", 0.03, (0.0, 0.0, 0.03))
    b = box("b", (0.1, 0.1, 0.02), (0.0, 0.0, 0.07 - 0.0002))
    r = check(s, b)
    assert codes(r) == [("b", "carried_by_unstable")], str(r)
    assert r.supports["b"] == ("s",)
    assert "cannot carry anything" in r.issues[0].message


def test_box_on_lying_cylinder():
    c = cyl("c", 0.03, 0.12, (0.0, 0.0, 0.03), LYING)
    b = box("b", (0.1, 0.1, 0.02), (0.0, 0.0, 0.07 - 0.0002))
    r = check(c, b)
    assert codes(r) == [("b", "carried_by_unstable")], str(r)
    assert r.supports["b"] == ("c",)


def test_box_exactly_on_lying_cylinder():
    """Regression: the exactly touching contact point used to be (0, 0, 0) ('floating')."""
    c = cyl("c", 0.03, 0.12, (0.0, 0.0, 0.03), LYING)
    b = box("b", (0.1, 0.1, 0.02), (0.0, 0.0, 0.07))  # bottom exactly on the cylinder's top
    r = check(c, b)
    assert codes(r) == [("b", "carried_by_unstable")], str(r)


# ------------------------------------------------------------------------------ tilted
def test_box_rotated_about_x_resting_nowhere():
    a = box("a", CUBE, (0.0, 0.0, 0.2), quat_from_axis_angle(X_AXIS, math.radians(30)))
    r = check(a)
    assert r.modes["a"] is RestMode.LEAN  # one local axis (x) still horizontal
    assert codes(r) == [("a", "tilted")], str(r)


def test_box_tilted_about_two_axes_on_table():
    q = quat_multiply(
        quat_from_axis_angle(Y_AXIS, math.radians(20)),
        quat_from_axis_angle(X_AXIS, math.radians(30)),
    )
    a = on_table(box("a", (0.1, 0.06, 0.04), (0.0, 0.0, 0.1), q))
    assert rest_mode(a) is RestMode.TILTED
    r = check(a)
    assert ("a", "tilted") in codes(r), str(r)


def test_tilted_cylinder():
    c = on_table(cyl("c", 0.03, 0.1, (0.0, 0.0, 0.1), quat_from_axis_angle(X_AXIS, 0.5)))
    assert rest_mode(c) is RestMode.TILTED
    assert ("c", "tilted") in codes(check(c))


@pytest.mark.parametrize(
    ("angle_deg", "mode"),
    [(0.0, RestMode.FLAT), (0.5, RestMode.FLAT), (2.0, RestMode.LEAN), (90.0, RestMode.FLAT)],
)
def test_rest_mode_box_axis_angle(angle_deg, mode):
    a = box(
        "a", (0.1, 0.06, 0.04), (0, 0, 0.1), quat_from_axis_angle(X_AXIS, math.radians(angle_deg))
    )
    assert rest_mode(a) is mode


@pytest.mark.parametrize(
    ("angle_deg", "mode"),
    [(0.0, RestMode.FLAT), (0.5, RestMode.FLAT), (45.0, RestMode.TILTED), (89.5, RestMode.LINE)],
)
def test_rest_mode_cylinder(angle_deg, mode):
    c = cyl("c", 0.03, 0.1, (0, 0, 0.1), quat_from_axis_angle(X_AXIS, math.radians(angle_deg)))
    assert rest_mode(c) is mode


def test_rest_mode_ball_and_tray():
    assert rest_mode(ball("s", 0.03, (0, 0, 0.03))) is RestMode.POINT
    tr = SceneObject("tr", TRAY, np.array([0.0, 0.0, 0.03]))
    assert rest_mode(tr) is RestMode.FLAT
    flipped = tr.moved(quaternion=quat_from_axis_angle(X_AXIS, math.pi))
    assert rest_mode(flipped) is RestMode.TILTED  # an upside-down tray is not upright


# ------------------------------------------------------------------------------ leaning
LEAN_BOX = Box((0.04, 0.08, 0.2))  # thickness T = 0.04 along the lean, length L = 0.2
T_OVER_2L = 0.04 / (2 * 0.2)


def lean_scene(
    tilt_deg: float, wall: bool = True, overlap: float = 2e-4, wall_height: float | None = None
) -> Scene:
    """LEAN_BOX leaning towards +x about its local-y edge, its upper edge on a big box.

    The wall is pushed ``overlap`` into the box (well within the contact tolerance). Its height
    is 3 cm above the contact by default (as the upright sampler makes them).
    """
    t = math.radians(tilt_deg)
    pos, q, wall_x = lean_pose(LEAN_BOX, t, 1)
    objs = [SceneObject("L", LEAN_BOX, pos, q)]
    if wall:
        h = 0.2 * math.cos(t) + 0.03 if wall_height is None else wall_height
        objs.append(box("W", (0.1, 0.15, h), (wall_x + 0.05 - overlap, 0.0, 0.5 * h)))
    return Scene(tuple(objs))


def _need(tilt_deg: float) -> float:
    """Closed form: friction needed at the pivot, x / h = tan(t)/2 - T/(2L)."""
    return 0.5 * math.tan(math.radians(tilt_deg)) - T_OVER_2L


def test_lean_pose_touches_table():
    pos, q, wall_x = lean_pose(LEAN_BOX, math.radians(20), 1)
    o = SceneObject("L", LEAN_BOX, pos, q)
    assert_allclose(o.bottom_z(), 0.0, atol=1e-12)
    assert_allclose(o.aabb()[1][0], wall_x, atol=1e-12)
    assert_allclose(o.tilt(), math.radians(20), atol=1e-9)


@pytest.mark.parametrize("tilt_deg", [15.0, 20.0, 30.0, 40.0])
@pytest.mark.parametrize("overlap", [2e-4, -2e-4])
def test_lean_steady_within_range(tilt_deg, overlap):
    r = check_steady(lean_scene(tilt_deg, overlap=overlap))
    assert r.steady, str(r)
    assert r.modes["L"] is RestMode.LEAN
    assert set(r.supports["L"]) == {TABLE, "W"}
    assert_allclose(r.margins["L"], tol.friction - _need(tilt_deg), atol=2e-3)


@pytest.mark.parametrize("tilt_deg", [5.0, 10.0, 12.0])
def test_lean_below_minimum_falls_back(tilt_deg):
    # COM beyond the pivot: 0.1 sin t - 0.02 cos t < 3 mm (the lean margin) below ~13°
    assert 0.1 * math.sin(math.radians(tilt_deg)) - 0.02 * math.cos(math.radians(tilt_deg)) < 3e-3
    r = check_steady(lean_scene(tilt_deg))
    assert codes(r) == [("L", "lean")], str(r)
    assert "falls" in r.issues[0].message


def test_lean_minimum_moves_with_lean_margin():
    # at 14° the COM lies 4.8 mm beyond the pivot
    assert check_steady(lean_scene(14.0)).steady
    with tolerances(lean_margin=0.006):
        assert codes(check_steady(lean_scene(14.0))) == [("L", "lean")]


@pytest.mark.parametrize("friction", [0.3, 0.4, 0.6])
def test_lean_friction_threshold_moves(friction):
    # need(t) = friction at t* = atan(2 (friction + T/(2L)))
    t_star = math.degrees(math.atan(2 * (friction + T_OVER_2L)))
    with tolerances(friction=friction):
        below = check_steady(lean_scene(t_star - 2.0))
        above = check_steady(lean_scene(t_star + 2.0))
    assert below.steady, str(below)
    assert codes(above) == [("L", "lean")], str(above)
    assert "leans too far" in above.issues[0].message
    assert above.margins["L"] < 0


def test_lean_above_friction_limit_default():
    # default friction 0.4: t* = atan(1) = 45°
    assert check_steady(lean_scene(43.0)).steady
    r = check_steady(lean_scene(50.0))
    assert codes(r) == [("L", "lean")], str(r)
    with tolerances(friction=0.6):
        assert check_steady(lean_scene(50.0)).steady


def test_lean_without_wall():
    r = check_steady(lean_scene(20.0, wall=False))
    assert codes(r) == [("L", "lean")], str(r)
    assert "leans on nothing" in r.issues[0].message


def test_leaning_box_carries_nothing():
    sc = lean_scene(20.0)
    lean = sc["L"]
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
    corners = lean.to_world(signs * LEAN_BOX.half_extents())
    hi = corners[np.argmax(corners[:, 2])]
    s = ball("s", 0.01, (hi[0], 0.0, hi[2] + 0.01 - 0.0002))  # on the upper edge
    r = check_steady(Scene((*sc.objects, s)))
    assert codes(r) == [("s", "carried_by_unstable")], str(r)
    assert r.supports["s"] == ("L",)


def test_lean_against_tall_wall():
    # 40°: needs friction 0.32 < 0.4; contact at 0.153 m, wall 0.4 m tall (centre at 0.2 m)
    r = check_steady(lean_scene(40.0, wall_height=0.4))
    assert r.steady, str(r)


@pytest.mark.parametrize("tilt_deg", [15.0, 20.0, 25.0, 30.0])
def test_lean_exactly_touching_wall(tilt_deg):
    """The wall exactly at lean_pose's wall_x (as the sampler places it).

    Regression: FCL gives no contact and no nearest points for some of these exactly touching
    pairs; the backend used to return (0, 0, 0) as the contact point ('leans on nothing', or a
    ZeroDivisionError in _check_lean).
    """
    r = check_steady(lean_scene(tilt_deg, overlap=0.0))
    assert r.steady, str(r)
    assert set(r.supports["L"]) == {TABLE, "W"}


# ------------------------------------------------------------------------------ table alone
def test_supported_by_table_alone():
    a = box("a", CUBE, (0.0, 0.0, 0.05))
    b = box("b", (0.06, 0.06, 0.06), (0.0, 0.0, 0.13))
    s = ball("s", 0.03, (0.3, 0.0, 0.03))
    edge = box("e", CUBE, (0.64, 0.0, 0.05))  # COM beyond the table edge at x = 0.6
    half = box("h", CUBE, (0.58, 0.0, 0.05))  # overhangs, COM still on the table
    sc = Scene((a, b, s, edge, half, *lean_scene(20.0).objects))
    assert supported_by_table_alone(sc, "a")
    assert not supported_by_table_alone(sc, "b")
    assert supported_by_table_alone(sc, "s")
    assert not supported_by_table_alone(sc, "e")
    assert supported_by_table_alone(sc, "h")
    assert not supported_by_table_alone(sc, "L")  # leaning: never
    assert supported_by_table_alone(sc, "W")


def test_off_table_edge_is_off_support():
    r = check(box("e", CUBE, (0.64, 0.0, 0.05)))
    assert codes(r) == [("e", "off_support")], str(r)
    r = check_steady(Scene((box("e", CUBE, (0.0, 0.0, 0.05)),), Table((0.05, 0.05))))
    assert r.steady, str(r)  # a small table under the centre still holds it


# ------------------------------------------------------------------------------ report helpers
def test_report_helpers():
    r = check(box("a", CUBE, (0.0, 0.0, 0.052)), box("b", CUBE, (0.3, 0.0, 0.052)))
    assert r.unsteady_objects() == ["a", "b"]
    assert not r
    assert str(r).startswith("not steady: a: does not rest on anything")


# ------------------------------------------------------------------------------ speed
def _six_object_scene() -> Scene:
    tr = SceneObject("tr", TRAY, np.array([-0.3, 0.0, 0.03]))
    return Scene(
        (
            box("a", CUBE, (0.0, 0.0, 0.05)),
            box("b", (0.08, 0.08, 0.08), (0.0, 0.0, 0.14)),
            cyl("c", 0.025, 0.08, (0.0, 0.0, 0.22)),
            tr,
            ball("s", 0.02, (-0.3, 0.0, 0.03)),
            cyl("l", 0.03, 0.12, (0.1, 0.0, 0.03), LYING),
        )
    )


def test_six_object_scene_is_steady():
    """A stack, a tray with a ball in it and a lying cylinder (its time: benchmarks/)."""
    r = check_steady(_six_object_scene())
    assert r.steady, str(r)
    assert r.supports["c"] == ("b",) and r.supports["b"] == ("a",)
