"""Experiment 2's loop with injected builders: what is labelled is what was built."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from scenegen.oracles import holds
from torchsym.calibration import symbol_classifier
from torchsym.features import feature_map
from torchsym.robot_learning import RobotLearner
from torchsym.symbols import Symbol
from torchsym.teachers import OracleTeacher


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
    from torchsym.experiments import BUILD_COLUMNS, CURVE_COLUMNS, run_robot_experiment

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
    with pytest.raises(ValueError, match="runs must be >= 1"):
        run_robot_experiment(tmp_path / "x", runs=0, robot=object(), builder=perfect)
