"""Invariants of the samplers: steady, seeded, both classes present, fixed objects kept."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scenegen import Ball, Scene, SceneObject
from scenegen.collision import penetrations
from scenegen.errors import SamplerError
from scenegen.io import dumps_scene
from scenegen.oracles import holds
from scenegen.samplers import TASKS, sample_scene, sample_scenes, scene_rng
from scenegen.stability import check_steady

SYMBOL_TASKS = ("upright", "on", "close", "inside")
SETTINGS = settings(
    max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)


@SETTINGS
@given(task=st.sampled_from(sorted(TASKS)), seed=st.integers(0, 2**31 - 1))
def test_sampled_scenes_are_steady_and_well_formed(task, seed):
    (scene,) = list(sample_scenes(task, 1, seed))
    assert check_steady(scene).steady, str(check_steady(scene))
    assert penetrations(scene) == []
    half = 0.5 * np.asarray(scene.table.extents)
    for o in scene:
        lo, hi = o.aabb()
        assert np.all(lo[:2] >= -half) and np.all(hi[:2] <= half), o.name
        assert lo[2] >= -1e-3, o.name
    if task == "cleanup":
        assert scene.query is None
        assert sorted(o.color for o in scene if o.kind == "tray") == ["blue", "red"]
        assert {o.kind for o in scene if o.kind != "tray"} <= {"box", "ball"}
    else:
        assert scene.query is not None and scene.query.symbol == task
        holds(task, scene, *scene.query.args)  # defined: no OracleError
    assert 2 <= len(scene) + (task == "upright") <= 8
    assert Scene.from_dict(scene.to_dict()) == scene


@pytest.mark.parametrize("task", sorted(TASKS))
def test_same_seed_same_bytes_and_prefix_stable(task):
    a = [dumps_scene(s) for s in sample_scenes(task, 12, seed=3)]
    b = [dumps_scene(s) for s in sample_scenes(task, 12, seed=3)]
    c = [dumps_scene(s) for s in sample_scenes(task, 5, seed=3)]
    d = [dumps_scene(s) for s in sample_scenes(task, 5, seed=4)]
    assert a == b
    assert a[:5] == c
    assert a[:5] != d


@pytest.mark.parametrize("task", SYMBOL_TASKS)
def test_both_classes_well_represented(task):
    scenes = list(sample_scenes(task, 200, seed=11))
    pos = np.mean([holds(task, s, *s.query.args) for s in scenes])
    assert 0.2 <= pos <= 0.8, f"{task}: positive fraction {pos:.2f}"


def test_upright_covers_the_boundary():
    tilts = []
    for s in sample_scenes("upright", 300, seed=5):
        tilts.append(np.degrees(s[s.query.args[0]].tilt()))
    tilts = np.array(tilts)
    assert np.sum((tilts > 5) & (tilts < 15)) >= 10, "few situations near the 10 degree boundary"
    assert np.sum(tilts < 1) >= 50 and np.sum(tilts > 89) >= 30


def test_close_distances_spread_around_boundary():
    d = [
        np.linalg.norm(s[s.query.args[0]].position - s[s.query.args[1]].position)
        for s in sample_scenes("close", 200, seed=2)
    ]
    d = np.array(d)
    assert np.sum((d > 0.1) & (d < 0.2)) >= 60


def test_on_has_hard_cases():
    """Touching-but-beside negatives and near-edge positives both occur."""
    from scenegen.collision import signed_distance

    beside_touching = edge_pos = 0
    for s in sample_scenes("on", 300, seed=9):
        x, y = (s[n] for n in s.query.args)
        truth = holds("on", s, x.name, y.name)
        if not truth and signed_distance(x, y) < 0.005:
            beside_touching += 1
        margin = check_steady(s).margins.get(x.name, 1.0)
        if truth and margin < 0.03:
            edge_pos += 1
    assert beside_touching >= 20 and edge_pos >= 20, (beside_touching, edge_pos)


@pytest.mark.parametrize("task", sorted(TASKS))
def test_fixed_objects_are_rearranged_exactly(task):
    base = next(sample_scenes(task, 1, seed=21))
    for i in range(5):
        s = sample_scene(task, scene_rng(99, task, i), objects=base.objects)
        assert sorted(s.names) == sorted(base.names)
        for o in s:
            b = base[o.name]
            assert (o.shape, o.color) == (b.shape, b.color)
        assert check_steady(s).steady


def test_fixed_objects_that_cannot_make_the_situation():
    balls = [SceneObject(f"s{i}", Ball(0.03), np.zeros(3)) for i in range(2)]
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="main axis"):
        sample_scene("upright", rng, objects=balls)
    with pytest.raises(ValueError, match="tray"):
        sample_scene("inside", rng, objects=balls)
    with pytest.raises(ValueError, match="box or cylinder"):
        sample_scene("on", rng, objects=balls)
    with pytest.raises(ValueError, match="unknown task"):
        sample_scene("nope", rng)
    with pytest.raises(ValueError, match="n must be"):
        list(sample_scenes("on", -1))


def test_sampler_gives_up_with_a_clear_error():
    big = [SceneObject(f"s{i}", Ball(0.35), np.zeros(3)) for i in range(3)]
    with pytest.raises(SamplerError, match="no steady scene"):
        sample_scene("close", np.random.default_rng(0), objects=big, max_draws=5)
