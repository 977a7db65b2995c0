"""Tests of the MuJoCo settle check (scenegen.physics) on small hand-made scenes."""

from __future__ import annotations

import dataclasses
import importlib
import math
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import scenegen  # noqa: E402
from scenegen.physics import ObjectMotion, SettleReport, scene_to_mjcf, settle  # noqa: E402
from scenegen.scene import Scene, SceneObject  # noqa: E402
from scenegen.shapes import Ball, Box, Cylinder, Tray  # noqa: E402
from scenegen.transforms import quat_from_axis_angle  # noqa: E402

pytestmark = pytest.mark.physics

CUBE = (0.06, 0.06, 0.06)
STAYS = 1e-3  # metres: "stays" means the centre of mass moved less than 1 mm
STAYS_ROT = math.radians(0.5)


# ----------------------------------------------------------------------------- helpers


def box(name, extents, position, quaternion=(1.0, 0.0, 0.0, 0.0)):
    return SceneObject(name, Box(tuple(extents)), np.array(position, float), np.array(quaternion))


def ball(name, radius, position):
    return SceneObject(name, Ball(radius), np.array(position, float))


def cylinder(name, radius, height, position, quaternion=(1.0, 0.0, 0.0, 0.0)):
    return SceneObject(
        name, Cylinder(radius, height), np.array(position, float), np.array(quaternion)
    )


def assert_stays(report, names=None):
    for m in report:
        if names is not None and m.name not in names:
            continue
        assert m.translation < STAYS, (
            f"{m.name} should stay but moved {1e3 * m.translation:.3f} mm\n{report}"
        )
        assert m.rotation < STAYS_ROT, (
            f"{m.name} should stay but turned {m.rotation_degrees:.3f} deg\n{report}"
        )
    assert not report.diverged, f"simulation diverged\n{report}"


def leaning_scene(theta, length=0.2, width=0.03, pivot_x=0.0):
    """An elongated box leaning against the -x face of a big box.

    The elongated box (``width x width x length``, long along local z) is tilted by ``theta``
    about the world y axis, towards +x. Its lowest bottom edge (the one facing the wall, local
    ``x = +width/2, z = -length/2``) is the pivot, lying on the table at ``x = pivot_x``. The
    top edge facing the wall (local ``x = +width/2, z = +length/2``) is then ``length *
    sin(theta)`` further along x, at height ``length * cos(theta)``; the wall face is put there.
    """
    c, s = math.cos(theta), math.sin(theta)
    # local x -> (c, 0, -s), local z -> (s, 0, c); pivot = centre + (w/2) x_hat - (L/2) z_hat
    centre = [pivot_x - 0.5 * width * c + 0.5 * length * s, 0.0, 0.5 * width * s + 0.5 * length * c]
    wall_x = pivot_x + length * s
    lean = box("lean", (width, width, length), centre, quat_from_axis_angle([0, 1, 0], theta))
    big = (0.12, 0.12, 0.2)
    wall = box("wall", big, [wall_x + 0.5 * big[0], 0.0, 0.5 * big[2]])
    # sanity: the corners of the leaning box touch the table and the wall face, no deeper
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    world = lean.to_world(corners * 0.5 * np.array([width, width, length]))
    assert abs(world[:, 2].min()) < 1e-12 and abs(world[:, 0].max() - wall_x) < 1e-12
    assert length * c < big[2], "the top edge must touch the wall face, not pass above it"
    return Scene((lean, wall))


# ----------------------------------------------------------------------------- steady scenes


def test_box_on_table_stays():
    report = settle(Scene((box("b", CUBE, [0.1, -0.05, 0.03]),)))
    assert_stays(report)
    assert report.steady()
    assert report.moved() == []


def test_centred_stack_of_three_boxes_stays():
    scene = Scene(tuple(box(f"b{i}", CUBE, [0.0, 0.0, 0.03 + 0.06 * i]) for i in range(3)))
    assert_stays(settle(scene))


def test_ball_on_table_stays():
    assert_stays(settle(Scene((ball("ball", 0.03, [0.2, 0.1, 0.03]),))))


def test_ball_on_tray_floor_stays():
    tray = SceneObject("tray", Tray((0.3, 0.2, 0.05), 0.01), np.array([0.0, 0.0, 0.025]))
    # floor top at z = 0.01; the ball rests on it, well inside the walls
    scene = Scene((tray, ball("ball", 0.03, [0.03, -0.02, 0.01 + 0.03])))
    assert_stays(settle(scene))


def test_cylinder_standing_on_table_stays():
    assert_stays(settle(Scene((cylinder("c", 0.03, 0.1, [0.0, 0.0, 0.05]),))))


def test_cylinder_standing_on_box_stays():
    scene = Scene(
        (box("b", (0.1, 0.1, 0.06), [0.0, 0.0, 0.03]), cylinder("c", 0.03, 0.1, [0, 0, 0.11]))
    )
    assert_stays(settle(scene))


def test_cylinder_standing_on_cylinder_stays():
    scene = Scene(
        (cylinder("c1", 0.04, 0.06, [0, 0, 0.03]), cylinder("c2", 0.03, 0.1, [0.01, 0, 0.11]))
    )
    assert_stays(settle(scene))


def test_cylinder_lying_on_table_stays():
    q = quat_from_axis_angle([1, 0, 0], math.pi / 2)  # axis along world y
    assert_stays(settle(Scene((cylinder("c", 0.03, 0.1, [0.0, 0.0, 0.03], q),))))


def test_leaning_box_holds_at_20_degrees():
    scene = leaning_scene(math.radians(20.0))
    report = settle(scene, friction=0.8)
    assert report.initial_penetration < 1e-6, f"leaning scene overlaps\n{report}"
    assert_stays(report)


# ----------------------------------------------------------------------------- unsteady scenes


def test_overhanging_box_falls():
    # the upper cube's centre of mass is 1.5 cm beyond the +x edge of the lower cube's top
    scene = Scene((box("lo", CUBE, [0, 0, 0.03]), box("hi", CUBE, [0.03 + 0.015, 0, 0.09])))
    report = settle(scene)
    assert report["hi"].translation > 0.02, f"the overhanging box should fall\n{report}"
    assert report["hi"].rotation > math.radians(30), f"it should topple over the edge\n{report}"
    assert report.moved() == ["hi"], f"only the upper box should move\n{report}"
    assert not report.steady()


def test_box_on_ball_moves():
    scene = Scene((ball("ball", 0.03, [0, 0, 0.03]), box("top", CUBE, [0.005, 0, 0.09])))
    report = settle(scene)
    assert "top" in report.moved(), f"a box on a ball should not stay\n{report}"
    assert report["top"].translation > 0.02, str(report)


def test_floating_box_drops():
    report = settle(Scene((box("b", CUBE, [0, 0, 0.03 + 0.01]),)))
    # it falls the 1 cm gap and lands flat: translation ~ 1 cm, no rotation
    assert 0.009 < report["b"].translation < 0.011, str(report)
    assert report["b"].rotation < STAYS_ROT, str(report)
    assert not report.steady(max_translation=0.005), str(report)
    assert report.moved(max_translation=0.005) == ["b"]


def test_leaning_box_slides_at_60_degrees_with_low_friction():
    report = settle(leaning_scene(math.radians(60.0)), friction=0.2)
    assert report["lean"].translation > 0.02, f"the leaning box should slide\n{report}"
    assert "lean" in report.moved(), str(report)


# ----------------------------------------------------------------------------- model and report


def test_initial_pose_and_mass_match_the_scene():
    q = quat_from_axis_angle([1.0, 2.0, 0.5], 0.7)
    tray = SceneObject("tray", Tray((0.3, 0.2, 0.05), 0.01), np.array([0.1, 0.2, 0.3]), q)
    cyl = cylinder("c", 0.03, 0.1, [-0.1, 0.0, 0.2], quat_from_axis_angle([0, 1, 0], 1.0))
    scene = Scene((tray, cyl, box("b", (0.02, 0.04, 0.06), [0, -0.2, 0.1], q)))
    density = 500.0
    model = mujoco.MjModel.from_xml_string(scene_to_mjcf(scene, density=density))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for o in scene:
        b = model.body(o.name).id
        assert np.allclose(data.xipos[b], o.com, atol=1e-9), (o.name, data.xipos[b], o.com)
        assert np.allclose(data.xpos[b], o.position, atol=1e-12), o.name
        r = data.xmat[b].reshape(3, 3)
        assert np.allclose(r, o.rotation, atol=1e-9), f"{o.name}: orientation differs"
        assert math.isclose(model.body_mass[b], density * o.mass, rel_tol=1e-9), o.name


def test_mjcf_structure():
    tray = SceneObject("tray", Tray((0.3, 0.2, 0.05), 0.01), np.array([0.0, 0.0, 0.025]))
    scene = Scene((tray, ball("ball", 0.02, [0.3, 0.0, 0.02])))
    root = ET.fromstring(scene_to_mjcf(scene, friction=0.6))
    table = root.find("./worldbody/geom[@name='table']")
    assert table is not None and table.get("type") == "box"
    pos = np.array(table.get("pos").split(), float)
    size = np.array(table.get("size").split(), float)
    assert math.isclose(pos[2] + size[2], 0.0, abs_tol=1e-15), "table top must be z = 0"
    assert np.allclose(2 * size[:2], scene.table.extents)
    bodies = root.findall("./worldbody/body")
    assert [b.get("name") for b in bodies] == ["tray", "ball"]
    assert len(bodies[0].findall("geom")) == 5, "a tray is five boxes"
    assert bodies[1].find("geom").get("type") == "sphere"
    assert all(b.find("freejoint") is not None for b in bodies)
    assert root.find("./default/geom").get("friction").split()[0] == "0.6"
    assert root.find("./option/flag").get("multiccd") == "enable"


def test_initial_penetration_is_reported():
    touching = settle(Scene((box("b", CUBE, [0, 0, 0.03]),)), duration=0.0)
    assert touching.initial_penetration < 1e-9, str(touching)
    sunk = settle(Scene((box("b", CUBE, [0, 0, 0.03 - 0.002]),)), duration=0.0)
    assert math.isclose(sunk.initial_penetration, 0.002, abs_tol=1e-6), str(sunk)
    assert sunk["b"].translation == 0.0 and sunk.duration == 0.0


def test_report_api():
    report = SettleReport(
        motions=(ObjectMotion("a", 0.0001, 0.001), ObjectMotion("b", 0.05, math.radians(40))),
        duration=1.5,
        friction=0.8,
        initial_penetration=0.0,
    )
    assert report.moved() == ["b"]
    assert not report.steady()
    assert report.steady(max_translation=0.1, max_rotation=math.radians(45))
    assert report["b"].rotation_degrees == pytest.approx(40.0)
    assert report.max_translation == 0.05 and len(report) == 2
    text = str(report)
    assert "a" in text and "50.000 mm" in text and "40.000 deg" in text
    with pytest.raises(KeyError, match="no object named 'z'"):
        report["z"]
    nan = dataclasses.replace(report, motions=(ObjectMotion("a", float("nan"), 0.0),))
    assert "a" in nan.moved(max_translation=1.0, max_rotation=math.pi)
    diverged = SettleReport(report.motions[:1], 1.5, 0.8, 0.0, diverged=True)
    assert not diverged.steady() and diverged.moved() == ["a"]


def test_bad_arguments():
    scene = Scene((box("b", CUBE, [0, 0, 0.03]),))
    with pytest.raises(TypeError, match="unknown option"):
        settle(scene, options={"time_step": 0.001})
    with pytest.raises(ValueError, match="friction"):
        scene_to_mjcf(scene, friction=-1.0)
    with pytest.raises(ValueError, match="duration"):
        settle(scene, duration=-1.0)


def test_empty_scene():
    report = settle(Scene(()), duration=0.1)
    assert report.steady() and len(report) == 0


# ----------------------------------------------------------------------------- without MuJoCo


def test_missing_mujoco_gives_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # makes `import mujoco` fail
    monkeypatch.delitem(sys.modules, "scenegen.physics")
    monkeypatch.delattr(scenegen, "physics", raising=False)  # restored after the test
    physics = importlib.import_module("scenegen.physics")  # the module imports without MuJoCo
    scene = Scene((box("b", CUBE, [0, 0, 0.03]),))
    assert "<mujoco" in physics.scene_to_mjcf(scene)  # writing the XML needs no MuJoCo
    with pytest.raises(ImportError, match=r"needs the 'physics' extra") as info:
        physics.settle(scene)
    assert "pip install 'torchsym[physics]'" in str(info.value)
    assert isinstance(info.value.__cause__, ImportError), "the original error must be chained"
