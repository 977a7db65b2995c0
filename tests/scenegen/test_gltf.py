"""Tests of the GLB export of scenes (scenegen.gltf): names, frame, colours, the highlight."""

from __future__ import annotations

import io
import struct

import numpy as np
import pytest
import torch
import trimesh

from scenegen.gltf import (
    HIGHLIGHT_EMISSIVE,
    TABLE_NODE,
    TABLE_THICKNESS,
    Z_UP_TO_Y_UP,
    glb_json,
    scene_glb,
    srgb_to_linear,
)
from scenegen.render import object_color, object_mesh
from scenegen.samplers import sample_scenes
from scenegen.scene import Scene, SceneObject, Table
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.transforms import quat_from_axis_angle


def _scene() -> Scene:
    """Four objects of the four kinds, one tilted, with and without a colour."""
    q = quat_from_axis_angle(np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0), 0.4)
    objs = (
        SceneObject("b1", Box((0.06, 0.04, 0.08)), np.array([0.1, -0.05, 0.04]), color="red"),
        SceneObject("s1", Ball(0.03), np.array([0.1, -0.05, 0.11])),
        SceneObject("c1", Cylinder(0.02, 0.1), np.array([-0.2, 0.1, 0.06]), q, color="#00ff00"),
        SceneObject("t1", Tray((0.2, 0.15, 0.04), 0.01), np.array([0.0, 0.25, 0.02])),
    )
    return Scene(objs, Table((1.0, 0.7)))


def _close(actual, expected, **kw) -> None:
    """``torch.testing.assert_close`` of arrays or lists, in float64."""
    torch.testing.assert_close(
        torch.tensor(np.array(actual, dtype=np.float64)),
        torch.tensor(np.array(expected, dtype=np.float64)),
        **kw,
    )


def test_srgb_to_linear_is_the_srgb_transfer_function():
    # the two pieces meet at 0.04045; 0.5 is 0.2140 (the sRGB standard's table)
    _close(
        srgb_to_linear((0.0, 0.04045, 0.5, 1.0)),
        [0.0, 0.04045 / 12.92, 0.21404, 1.0],
        atol=1e-5,
        rtol=0,
    )
    _close(((0.04045 + 0.055) / 1.055) ** 2.4, 0.04045 / 12.92, atol=1e-6, rtol=0)


def _load(data: bytes) -> trimesh.Scene:
    return trimesh.load(io.BytesIO(data), file_type="glb", force="scene", process=False)


def test_nodes_are_named_by_object_and_vertices_are_the_meshes_in_y_up():
    scene = _scene()
    data = scene_glb(scene)
    doc = glb_json(data)
    assert [n["name"] for n in doc["nodes"]] == [TABLE_NODE, "b1", "s1", "c1", "t1"]
    loaded = _load(data)
    up = Z_UP_TO_Y_UP[:3, :3]
    for obj in scene.objects:
        got = loaded.geometry[obj.name]
        transform, _ = loaded.graph[obj.name]
        _close(transform, np.eye(4))
        # (x, y, z) of the scene is (x, z, -y) in glTF, the float32 of the file
        want = object_mesh(obj).vertices @ up.T
        _close(np.asarray(got.vertices), want, atol=1e-7, rtol=1e-6)
        _close(want[:, 1], object_mesh(obj).vertices[:, 2])
        _close(want[:, 2], -object_mesh(obj).vertices[:, 1])
        np.testing.assert_array_equal(got.faces, object_mesh(obj).faces)
    # the table: a slab of the table's extents whose top is the plane z = 0 (y = 0 in glTF)
    lo, hi = loaded.geometry[TABLE_NODE].bounds
    _close(lo, np.array([-0.5, -TABLE_THICKNESS, -0.35]), atol=1e-7, rtol=0)
    _close(hi, np.array([0.5, 0.0, 0.35]), atol=1e-7, rtol=0)


def test_colours_and_the_highlight_are_the_materials():
    scene = _scene()
    doc = glb_json(scene_glb(scene, highlight=["s1", "c1"], labels={"s1": "ball 1"}))
    for node in doc["nodes"]:
        mesh = doc["meshes"][node["mesh"]]
        (prim,) = mesh["primitives"]
        mat = doc["materials"][prim["material"]]
        extras = mesh["extras"]
        assert extras["object"] == node["name"]
        if node["name"] == TABLE_NODE:
            assert not extras["highlighted"]
            continue
        obj = scene[node["name"]]
        glow = node["name"] in ("s1", "c1")
        assert extras["highlighted"] is glow
        assert extras["kind"] == obj.kind
        assert extras.get("label") == ("ball 1" if node["name"] == "s1" else None)
        want = [*HIGHLIGHT_EMISSIVE] if glow else [0.0, 0.0, 0.0]
        _close(mat["emissiveFactor"], want)
        base = mat["pbrMetallicRoughness"]["baseColorFactor"]
        # trimesh keeps a material's colour in 8 bits
        _close(base, [*srgb_to_linear(object_color(obj)), 1.0], atol=0.5 / 255 + 1e-6, rtol=0)
    colours = {n["name"]: n for n in doc["nodes"]}
    assert set(colours) == {TABLE_NODE, *scene.names}
    # red and #00ff00 by name; the ball has its kind's default (tab:orange)
    assert object_color(scene["b1"]) == (1.0, 0.0, 0.0)
    assert object_color(scene["c1"]) == (0.0, 1.0, 0.0)


def test_a_sampled_scene_exports_with_its_query_highlighted():
    scene = next(sample_scenes("on", 1, seed=3))
    doc = glb_json(scene_glb(scene, highlight=scene.query.args, table=False))
    lit = sorted(
        n["name"]
        for n in doc["nodes"]
        if any(
            doc["materials"][p["material"]]["emissiveFactor"][0] > 0
            for p in doc["meshes"][n["mesh"]]["primitives"]
        )
    )
    assert lit == sorted(scene.query.args)
    assert sorted(n["name"] for n in doc["nodes"]) == sorted(scene.names)


def test_bad_highlights_and_names_are_refused():
    scene = _scene()
    with pytest.raises(ValueError, match=r"highlight names no object.*'zz'"):
        scene_glb(scene, highlight=["s1", "zz"])
    clash = Scene((SceneObject(TABLE_NODE, Ball(0.02), np.array([0.0, 0.0, 0.02])),))
    with pytest.raises(ValueError, match="the table's node"):
        scene_glb(clash)
    assert glb_json(scene_glb(clash, table=False))["nodes"][0]["name"] == TABLE_NODE


def test_glb_json_refuses_what_is_not_a_glb():
    data = scene_glb(_scene())
    assert data[:4] == b"glTF"
    with pytest.raises(ValueError, match="not a GLB"):
        glb_json(b"glTF")
    with pytest.raises(ValueError, match="not a GLB"):
        glb_json(b"x" * 4 + data[4:])
    with pytest.raises(ValueError, match="truncated"):
        glb_json(data[:-4])
    bad_version = data[:4] + struct.pack("<I", 1) + data[8:]
    with pytest.raises(ValueError, match="not a GLB"):
        glb_json(bad_version)
