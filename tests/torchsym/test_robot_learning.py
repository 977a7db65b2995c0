"""Experiment 2's loop with injected builders: what is labelled is what was built."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from scenegen.oracles import holds
from torchsym.symbols.calibration import symbol_classifier
from torchsym.symbols.features import feature_map
from torchsym.active.robot import RobotLearner
from torchsym.symbols.symbol import Symbol
from torchsym.active.teachers import OracleTeacher


def _symbol(name="close"):
    fmap = feature_map("binary")
    return Symbol(name, 2, fmap, symbol_classifier(name, iterations=30, warm_iterations=20))


def perfect(robot, scene, target, noise=None, rng=None):
    return SimpleNamespace(built=target, sensed=target, operations=[1, 2], failed_operations=0)


def shifted(dx):
    """A builder whose result has every object moved by ``dx`` along x (and senses it so)."""

    def build(robot, scene, target, noise=None, rng=None):
        objs = tuple(
            dataclasses.replace(o, position=o.position + np.array([dx, 0.0, 0.0]))
            for o in target.objects
        )
        moved = dataclasses.replace(target, objects=objs)
        return SimpleNamespace(built=moved, sensed=moved, operations=[1], failed_operations=1)

    return build


@pytest.mark.parametrize("strategy", ["random", "local", "global"])
def test_perfect_builder_learns_from_the_planned_situations(strategy):
    learner = RobotLearner(
        _symbol(),
        strategy,
        OracleTeacher("close"),
        robot=object(),
        builder=perfect,
        candidates=12,
        seed=3,
    )
    recs = learner.run(3)
    assert len(recs) == 3 and learner.X.shape == (4, 18) and learner.y[0] == 1
    for r in recs:
        assert r.feature_error == pytest.approx(0.0, abs=1e-12)
        assert r.label == holds("close", r.planned.scene, *r.planned.args)
        assert r.operations == 2 and r.failed_operations == 0
    # each query starts from what was built last
    assert learner.scene is recs[-1].built.scene


def test_labels_and_features_belong_to_what_was_built():
    learner = RobotLearner(
        _symbol(),
        "local",
        OracleTeacher("close"),
        robot=object(),
        builder=shifted(0.02),
        candidates=10,
        seed=4,
    )
    rec = learner.step()
    assert rec.label == holds("close", rec.built.scene, *rec.built.args)
    x_sensed = learner.symbol.features([rec.sensed])[0]
    torch.testing.assert_close(learner.X[-1], x_sensed)
    assert rec.feature_error > 0 and rec.failed_operations == 1
    # the same object names, moved by 2 cm
    a = rec.planned.scene[rec.planned.args[0]].position
    b = rec.built.scene[rec.planned.args[0]].position
    np.testing.assert_allclose(b - a, [0.02, 0.0, 0.0], atol=1e-12)


def test_bad_input():
    sym = _symbol()
    with pytest.raises(ValueError, match="unknown strategy 'greedy'"):
        RobotLearner(sym, "greedy", OracleTeacher("close"), robot=object(), builder=perfect)
    with pytest.raises(ValueError, match="candidates must be >= 1"):
        RobotLearner(
            sym, "local", OracleTeacher("close"), robot=object(), builder=perfect, candidates=0
        )
    from scenegen.samplers import sample_scenes

    negative = next(
        s for s in sample_scenes("close", 50, seed=1) if not holds("close", s, *s.query.args)
    )
    with pytest.raises(ValueError, match="does not hold in the start scene"):
        RobotLearner(
            sym, "local", OracleTeacher("close"), start=negative, robot=object(), builder=perfect
        )


def test_robot_experiment_writes_builds_curves_and_fig3(tmp_path):
    from torchsym.experiments.simulated import BUILD_COLUMNS, CURVE_COLUMNS, run_robot_experiment

    out = run_robot_experiment(
        tmp_path / "exp2",
        symbols=("close",),
        strategies=("random", "local"),
        runs=2,
        queries=2,
        test=100,
        candidates=8,
        robot=object(),
        builder=shifted(0.005),
    )
    builds = (out / "builds.csv").read_text().splitlines()
    assert builds[0] == ",".join(BUILD_COLUMNS) and len(builds) == 1 + 2 * 2 * 2
    row = dict(zip(BUILD_COLUMNS, builds[1].split(","), strict=True))
    assert float(row["feature_error"]) > 0 and row["failed_operations"] == "1"
    curves = (out / "curves.csv").read_text().splitlines()
    assert curves[0] == ",".join(CURVE_COLUMNS) and len(curves) == 1 + 2 * 3
    assert (out / "fig3.png").stat().st_size > 1000
    from scenegen.io import load_scenes

    scenes = load_scenes(out / "built.jsonl")
    assert len(scenes) == 2 * (len(builds) - 1)
    tags = [s.extra["experiment2"] for s in scenes]
    assert [t["scene"] for t in tags[:2]] == ["planned", "built"]
    assert tags[1]["label"] == bool(int(row["label"])) and tags[1]["query"] == 1
    assert scenes[0].query == scenes[1].query and scenes[0].objects != scenes[1].objects
    with pytest.raises(ValueError, match="runs must be >= 1"):
        run_robot_experiment(tmp_path / "x", runs=0, robot=object(), builder=perfect)


def noisy(robot, scene, target, noise=None, rng=None):
    """A builder that uses the noise generator: built and sensed both jitter by a few mm."""

    def jitter(s, scale):
        objs = tuple(
            dataclasses.replace(o, position=o.position + rng.normal(0.0, scale, 3))
            for o in s.objects
        )
        return dataclasses.replace(s, objects=objs)

    built = jitter(target, 0.003)
    return SimpleNamespace(
        built=built, sensed=jitter(built, 0.002), operations=[1, 2, 3], failed_operations=1
    )


def _learner(seed=5, builder=noisy):
    return RobotLearner(
        _symbol(),
        "global",
        OracleTeacher("close"),
        robot=object(),
        builder=builder,
        candidates=10,
        seed=seed,
    )


def test_step_is_propose_label_tell():
    a, b = _learner(), _learner()
    oracle = OracleTeacher("close")
    stepped = a.run(3)
    told = []
    for _ in range(3):
        p = b.propose()
        assert b.pending is p and p.built.args == p.planned.args
        told.append(b.tell(p, oracle.label(p.built)))
    assert b.pending is None and b.scene is told[-1].built.scene
    for r, s in zip(stepped, told, strict=True):
        assert (r.label, r.operations, r.failed_operations) == (s.label, 3, 1)
        assert r.built.scene.to_dict() == s.built.scene.to_dict()
        assert r.sensed.scene.to_dict() == s.sensed.scene.to_dict()
        torch.testing.assert_close(torch.tensor(s.belief), torch.tensor(r.belief))
        torch.testing.assert_close(torch.tensor(s.score), torch.tensor(r.score))
    torch.testing.assert_close(b.X, a.X, rtol=0, atol=0)
    torch.testing.assert_close(b.model.predict_proba(a.X), a.model.predict_proba(a.X))


def test_skip_keeps_the_built_table_and_answers_are_checked():
    learner = _learner()
    p = learner.propose()
    with pytest.raises(RuntimeError, match="has not been answered"):
        learner.propose()
    learner.skip(p)
    assert learner.scene is p.built.scene and learner.X.shape == (1, 18)
    with pytest.raises(ValueError, match="not the one proposed last"):
        learner.tell(p, True)
    q = learner.propose()  # a fresh draw from the table as built
    assert q.number == p.number + 1
    learner.tell(q, False)
    assert learner.y.tolist() == [1.0, 0.0] and len(learner.history) == 1


def test_a_recorded_build_replays_without_the_robot():
    a = _learner()
    builds = []
    for label in (True, False):
        p = a.propose()
        builds.append(p)
        a.tell(p, label)

    def refuse(*args, **kwargs):
        raise AssertionError("the robot must not build when replaying")

    b = _learner(builder=refuse)
    for p, label in zip(builds, (True, False), strict=True):
        b.tell(b.propose(replay=p), label)
    assert b.rng.bit_generator.state == a.rng.bit_generator.state
    b.builder = noisy  # the next build continues the same noise stream
    pa, pb = a.propose(), b.propose()
    assert pa.built.scene.to_dict() == pb.built.scene.to_dict()
    torch.testing.assert_close(pb.features, pa.features, rtol=0, atol=0)
    c = _learner(seed=6, builder=refuse)
    with pytest.raises(ValueError, match="but the replayed build chose"):
        c.propose(replay=builds[0])


def test_candidates_keep_every_objects_resting_face_unless_told_not_to():
    from torchsym.active.robot import _resting_face

    def faces(scene):
        return {o.name: _resting_face(o) for o in scene.objects}

    for keep in (True, False):
        learner = RobotLearner(
            _symbol("on"),
            "random",
            OracleTeacher("on"),
            robot=object(),
            builder=perfect,
            candidates=10,
            seed=0,
            keep_faces=keep,
        )
        start = faces(learner.scene)
        assert any(f is not None for f in start.values())
        cands = learner._candidates()
        assert len(cands) == 10
        same = [faces(c) == start for c in cands]
        if keep:
            assert all(same)
        else:
            assert not all(same)  # the sampler turns objects onto other faces
