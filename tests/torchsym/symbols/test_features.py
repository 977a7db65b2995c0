"""Feature maps: closed forms on hand-made scenes, batched versus per-situation, registry."""

import math

import numpy as np
import pytest
import torch
from torch.testing import assert_close

from scenegen import Ball, Box, Cylinder, Scene, SceneObject, Tray
from scenegen.samplers import sample_scenes
from torchsym.symbols import features
from torchsym.symbols.features import (
    OBJECT_FEATURES,
    OBJECT_SCALE,
    PAIR_FEATURES,
    PAIR_SCALE,
    FeatureMap,
    Situation,
    feature_map,
    register_feature_map,
    registered_feature_maps,
    situations,
)

F64 = torch.float64


def _quat_x(angle: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation by ``angle`` about the world x axis."""
    return np.array([math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0])


def _standardized(raw, loc, scale):
    return (torch.as_tensor(raw, dtype=F64) - torch.tensor(loc, dtype=F64)) / torch.tensor(
        scale, dtype=F64
    )


@pytest.fixture
def scene():
    objs = (
        # a standing cylinder: axis vertical
        SceneObject("c1", Cylinder(0.02, 0.12), np.array([0.1, -0.2, 0.06])),
        # a box whose longest edge (local z) is tilted 30 degrees from the vertical
        SceneObject(
            "b1", Box((0.04, 0.05, 0.1)), np.array([-0.25, 0.15, 0.05]), _quat_x(math.pi / 6)
        ),
        SceneObject("s1", Ball(0.03), np.array([0.3, 0.1, 0.03])),
        # a cylinder lying on its side: axis along world -y
        SceneObject("c2", Cylinder(0.025, 0.16), np.array([0.0, 0.3, 0.025]), _quat_x(math.pi / 2)),
        # a rotated cube and a rotated tray have no main axis: untilted
        SceneObject("k1", Box((0.05, 0.05, 0.05)), np.array([0.2, -0.3, 0.025]), _quat_x(0.4)),
        SceneObject(
            "t1", Tray((0.3, 0.2, 0.05), 0.01), np.array([-0.3, -0.2, 0.025]), _quat_x(0.3)
        ),
    )
    return Scene(objs)


# ------------------------------------------------------------------ unary closed forms
def test_standing_cylinder_closed_form(scene):
    fm = feature_map("unary")
    raw = fm([Situation(scene, ("c1",))], standardize=False)
    want = torch.tensor([[0.1, -0.2, 0.06, 0.12, 0.0, 1.0]], dtype=F64)
    assert raw.shape == (1, 6) and raw.dtype == F64
    assert_close(raw, want, atol=1e-15, rtol=0)
    std = fm([Situation(scene, ("c1",))])
    assert_close(std, _standardized(want, OBJECT_SCALE["loc"], OBJECT_SCALE["scale"]))
    # the numbers by hand: (x - loc) / scale
    assert_close(
        std,
        torch.tensor([[0.1 / 0.3, -0.2 / 0.3, 0.2, 0.4, -1.0, 1.0]], dtype=F64),
        atol=1e-14,
        rtol=0,
    )


def test_tilted_box_sine_is_one_half(scene):
    raw = feature_map("unary")([Situation(scene, ("b1",))], standardize=False)[0]
    assert_close(raw[:3], torch.tensor([-0.25, 0.15, 0.05], dtype=F64))
    assert_close(raw[3], torch.tensor(0.1, dtype=F64))  # largest local extent, not world
    assert_close(raw[4], torch.tensor(0.5, dtype=F64), atol=1e-14, rtol=0)
    assert_close(raw[5], torch.tensor(math.sqrt(3) / 2, dtype=F64), atol=1e-14, rtol=0)


@pytest.mark.parametrize(("name", "size"), [("s1", 0.06), ("k1", 0.05), ("t1", 0.3)])
def test_objects_without_main_axis_are_untilted(scene, name, size):
    raw = feature_map("unary")([Situation(scene, (name,))], standardize=False)[0]
    assert_close(raw[3], torch.tensor(size, dtype=F64))
    assert raw[4].item() == 0.0 and raw[5].item() == 1.0


def test_lying_cylinder_is_tilted_ninety_degrees(scene):
    raw = feature_map("unary")([Situation(scene, ("c2",))], standardize=False)[0]
    assert_close(raw[3], torch.tensor(0.16, dtype=F64))
    assert_close(raw[4:], torch.tensor([1.0, 0.0], dtype=F64), atol=1e-12, rtol=0)


def test_sine_and_cosine_of_tilt_agree_with_scene_tilt(scene):
    fm = feature_map("unary")
    for o in scene:
        raw = fm([Situation(scene, (o.name,))], standardize=False)[0]
        t = o.tilt()
        t = 0.0 if t is None else t
        assert_close(raw[4:].tolist(), [math.sin(t), math.cos(t)], atol=1e-7, rtol=0)


# ------------------------------------------------------------------ binary closed forms
def test_binary_layout_and_names():
    fm = feature_map("binary")
    assert fm.arity == 2 and fm.dim == 18 and len(fm.names) == 18
    assert len(fm.loc) == len(fm.scale) == 18
    assert fm.names[:6] == tuple(f"{n}_X" for n in OBJECT_FEATURES)
    assert fm.names[6:12] == tuple(f"{n}_Y" for n in OBJECT_FEATURES)
    assert fm.names[12:] == PAIR_FEATURES
    assert fm.loc == OBJECT_SCALE["loc"] * 2 + PAIR_SCALE["loc"]
    assert fm.scale == OBJECT_SCALE["scale"] * 2 + PAIR_SCALE["scale"]
    un = feature_map("unary")
    assert un.arity == 1 and un.dim == 6 and un.names == OBJECT_FEATURES


@pytest.mark.parametrize(
    ("x", "y", "sin_axes"),
    [
        ("c1", "b1", 0.5),  # 30 degrees between the axes
        ("c1", "c2", 1.0),  # perpendicular
        ("c1", "s1", 0.0),  # a ball counts as vertical: parallel
        ("k1", "t1", 0.0),  # both without axis
        ("b1", "c2", math.sin(math.pi / 3)),  # 60 degrees
        ("c1", "c1", 0.0),  # identical
    ],
)
def test_binary_closed_form(scene, x, y, sin_axes):
    un, bi = feature_map("unary"), feature_map("binary")
    sit = Situation(scene, (x, y))
    raw = bi([sit], standardize=False)
    assert raw.shape == (1, 18)
    ox, oy = scene[x], scene[y]
    d = ox.position - oy.position
    sx = 2 * float(np.max(ox.shape.half_extents()))
    sy = 2 * float(np.max(oy.shape.half_extents()))
    want_pair = torch.tensor([*d, np.linalg.norm(d), sx - sy, sin_axes], dtype=F64)
    assert_close(raw[0, 12:], want_pair, atol=1e-12, rtol=0)
    # concatenation order (x_X, x_Y, x_XY)
    assert_close(raw[0, :6], un([Situation(scene, (x,))], standardize=False)[0], atol=0, rtol=0)
    assert_close(raw[0, 6:12], un([Situation(scene, (y,))], standardize=False)[0], atol=0, rtol=0)
    # standardised: (raw - loc) / scale dimension by dimension
    std = bi([sit])
    assert_close(std, _standardized(raw, bi.loc, bi.scale), atol=1e-13, rtol=1e-13)


def test_binary_is_antisymmetric_in_the_differences(scene):
    bi = feature_map("binary")
    xy = bi([Situation(scene, ("b1", "s1"))], standardize=False)[0]
    yx = bi([Situation(scene, ("s1", "b1"))], standardize=False)[0]
    assert_close(xy[:6], yx[6:12], atol=0, rtol=0)
    assert_close(xy[12:15], -yx[12:15], atol=0, rtol=0)
    assert_close(xy[15], yx[15], atol=0, rtol=0)
    assert_close(xy[16], -yx[16], atol=0, rtol=0)
    assert_close(xy[17], yx[17], atol=1e-15, rtol=0)


def test_dtype_empty_pool_and_scene_features(scene):
    un, bi = feature_map("unary"), feature_map("binary")
    assert un([]).shape == (0, 6) and un([]).dtype == F64
    assert bi([], dtype=torch.float32).shape == (0, 18)
    assert bi([], dtype=torch.float32).dtype == torch.float32
    pool = [Situation(scene, ("c1", "b1")), Situation(scene, ("s1", "t1"))]
    x64 = bi(pool)
    x32 = bi(pool, dtype=torch.float32)
    assert x32.dtype == torch.float32
    assert_close(x32, x64.float())
    assert_close(bi.scene_features(scene, [("c1", "b1"), ("s1", "t1")]), x64, atol=0, rtol=0)


# ------------------------------------------------------------------ batched vs brute force
def _reference(sit: Situation, arity: int) -> np.ndarray:
    """Features of one situation from the objects, one at a time, in plain numpy."""

    def props(o):
        a = o.main_axis()
        a = np.array([0.0, 0.0, 1.0]) if a is None else a
        return o.position, 2.0 * float(np.max(o.shape.half_extents())), a

    def block(c, s, a):
        cos = min(abs(a[2]), 1.0)
        return [*c, s, math.sqrt(max(1.0 - cos * cos, 0.0)), cos]

    objs = [props(sit.scene[n]) for n in sit.args]
    out = []
    for c, s, a in objs:
        out.extend(block(c, s, a))
    if arity == 2:
        (c1, s1, a1), (c2, s2, a2) = objs
        d = c1 - c2
        sin_axes = min(float(np.linalg.norm(np.cross(a1, a2))), 1.0)
        out.extend([*d, float(np.linalg.norm(d)), s1 - s2, sin_axes])
    return np.array(out)


@pytest.mark.parametrize("task", ["upright", "on", "close", "inside"])
def test_pool_equals_per_situation_loop(task):
    pool = situations(sample_scenes(task, 200, seed=11))
    assert len(pool) == 200
    arity = len(pool[0].args)
    fm = feature_map("unary" if arity == 1 else "binary")
    batched = fm(pool)
    assert batched.shape == (200, fm.dim)
    loop = torch.cat([fm([s]) for s in pool])
    assert_close(batched, loop, atol=0, rtol=0)
    raw = fm(pool, standardize=False)
    ref = torch.from_numpy(np.stack([_reference(s, arity) for s in pool]))
    assert_close(raw, ref, atol=1e-12, rtol=1e-12)
    assert_close(batched, _standardized(ref, fm.loc, fm.scale), atol=1e-10, rtol=1e-10)
    assert torch.isfinite(batched).all()
    # the unary map over each argument of the pool: the X and Y blocks of the binary map
    if arity == 2:
        un = feature_map("unary")
        for j, block in ((0, slice(0, 6)), (1, slice(6, 12))):
            single = un([Situation(s.scene, (s.args[j],)) for s in pool], standardize=False)
            assert_close(raw[:, block], single, atol=0, rtol=0)


def test_pool_mixing_scenes_and_all_pairs():
    scenes = list(sample_scenes("inside", 5, seed=2))
    pool = [Situation(s, (a, b)) for s in scenes for a in s.names for b in s.names if a != b]
    fm = feature_map("binary")
    raw = fm(pool, standardize=False)
    ref = torch.from_numpy(np.stack([_reference(s, 2) for s in pool]))
    assert_close(raw, ref, atol=1e-12, rtol=1e-12)


# ------------------------------------------------------------------ registry and errors
@pytest.fixture
def registry(monkeypatch):
    """A private copy of the registry, so that tests leave the real one as it was."""
    monkeypatch.setattr(features, "_REGISTRY", dict(features._REGISTRY))
    return features._REGISTRY


def _height_map(name="test_height", **kw):
    def raw(centre, size, axis):
        return torch.stack([centre[:, 0, 2], size[:, 0]], dim=-1)

    args = {"names": ("z", "size"), "loc": (0.05, 0.1), "scale": (0.05, 0.05)}
    args.update(kw)
    return FeatureMap(name, 1, args["names"], args["loc"], args["scale"], raw)


def test_user_map_works_by_name(registry, scene):
    fm = register_feature_map(_height_map())
    assert feature_map("test_height") is fm
    assert "test_height" in registered_feature_maps()
    assert {"unary", "binary"} <= set(registered_feature_maps())
    x = feature_map("test_height")([Situation(scene, ("c1",)), Situation(scene, ("s1",))])
    want = torch.tensor([[(0.06 - 0.05) / 0.05, (0.12 - 0.1) / 0.05], [-0.4, -0.8]], dtype=F64)
    assert_close(x, want, atol=1e-13, rtol=0)


def test_registry_fixture_restores(registry):
    register_feature_map(_height_map("only_in_this_test"))
    assert "only_in_this_test" in registered_feature_maps()


def test_registry_was_restored():
    assert "only_in_this_test" not in registered_feature_maps()
    assert "test_height" not in registered_feature_maps()


def test_duplicate_name_raises(registry):
    register_feature_map(_height_map())
    with pytest.raises(ValueError, match="already registered"):
        register_feature_map(_height_map())
    with pytest.raises(ValueError, match="already registered"):
        register_feature_map(_height_map("unary"))
    replaced = register_feature_map(_height_map(scale=(1.0, 1.0)), overwrite=True)
    assert feature_map("test_height") is replaced


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"loc": (0.0,)}, "length"),
        ({"scale": (1.0, 1.0, 1.0)}, "length"),
        ({"names": ("z",)}, "length"),
        ({"scale": (0.05, 0.0)}, "positive"),
        ({"scale": (-1.0, 0.05)}, "positive"),
    ],
)
def test_malformed_map_raises(registry, kw, match):
    with pytest.raises(ValueError, match=match):
        register_feature_map(_height_map("bad_map", **kw))
    assert "bad_map" not in registered_feature_maps()


def test_unknown_name_lists_registered(registry):
    register_feature_map(_height_map())
    with pytest.raises(KeyError, match="no feature map 'ternary'") as e:
        feature_map("ternary")
    for name in ("unary", "binary", "test_height"):
        assert name in str(e.value)


def test_wrong_arity_names_the_index(scene):
    pool = [Situation(scene, ("c1",)), Situation(scene, ("b1",)), Situation(scene, ("c1", "b1"))]
    with pytest.raises(ValueError, match=r"situation 2 has 2"):
        feature_map("unary")(pool)
    with pytest.raises(ValueError, match=r"'binary' takes 2 .*situation 0 has 1"):
        feature_map("binary")(pool)


def test_situation_with_missing_name_raises(scene):
    with pytest.raises(KeyError, match="no object 'zz'"):
        Situation(scene, ("c1", "zz"))


def test_situations_from_queries_and_without_query():
    scenes = list(sample_scenes("on", 3, seed=0))
    pool = situations(scenes)
    assert [s.args for s in pool] == [tuple(s.query.args) for s in scenes]
    assert all(p.scene is s for p, s in zip(pool, scenes, strict=True))
    bare = [scenes[0], scenes[1].replace(query=None), scenes[2]]
    with pytest.raises(ValueError, match="scene 1 has no query"):
        situations(bare)
