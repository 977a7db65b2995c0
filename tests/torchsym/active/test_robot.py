"""The robot as a candidate source, with fake builders: what is labelled is what was built."""

import pytest
import torch

from scenegen.oracles import holds
from scenegen.samplers import sample_scenes
from tests.torchsym.fakes import noisy_builder, perfect_builder, shifted_builder
from torchsym.active import (
    Learner,
    NoPositiveError,
    OracleTeacher,
    ReplayMismatchError,
    RobotSource,
    first_positive,
    robot_references,
)
from torchsym.active.robot import _resting_face
from torchsym.errors import InputDataError, TorchsymError, UnknownStrategyError
from torchsym.seeds import START_SEED_OFFSET
from torchsym.symbols import Situation, symbol_spec

FAST = {"iterations": 30, "warm_iterations": 20}


def _symbol(name="close"):
    return symbol_spec(name).symbol(**FAST)


def _learner(strategy="global", seed=5, builder=noisy_builder, candidates=10, name="close", **kw):
    """A learner over the robot, started from its first positive (the oracle's)."""
    symbol = _symbol(name)
    source = RobotSource(
        name,
        symbol.features,
        robot=object(),
        builder=builder,
        candidates=candidates,
        seed=seed,
        **kw,
    )
    learner = Learner(symbol, strategy, source, seed=seed)
    first_positive(learner, OracleTeacher(name))
    return learner, source


@pytest.mark.parametrize("strategy", ["random", "local", "global"])
def test_perfect_builder_learns_from_the_planned_situations(strategy):
    teacher = OracleTeacher("close")
    learner, source = _learner(strategy, seed=3, builder=perfect_builder, candidates=12)
    recs = learner.run(teacher, 3)
    assert len(recs) == 3 and learner.X.shape == (4, 18) and float(learner.y[0]) == 1.0
    for r in recs:
        b = r.build
        assert b.feature_error == pytest.approx(0.0, abs=1e-12)
        assert bool(r.label) == holds("close", b.planned.scene, *b.planned.args)
        assert b.operations == 2 and b.failed_operations == 0
        assert 0 <= int(r.index) < 12 and r.situation is b.built
    # each query starts from what was built last
    assert source.scene is recs[-1].build.built.scene
    assert source.builds == 3


def test_labels_and_features_belong_to_what_was_built():
    teacher = OracleTeacher("close")
    learner, _ = _learner("local", seed=4, builder=shifted_builder(0.02))
    rec = learner.step(teacher)
    b = rec.build
    assert rec.situation is b.built
    assert bool(rec.label) == holds("close", b.built.scene, *b.built.args)
    x_sensed = learner.symbol.features([b.sensed])[0]
    torch.testing.assert_close(learner.X[-1], x_sensed)
    assert b.feature_error > 0 and b.failed_operations == 1
    # the same object names, moved by 2 cm
    a = b.planned.scene[b.planned.args[0]].position
    c = b.built.scene[b.planned.args[0]].position
    torch.testing.assert_close(
        torch.as_tensor(c - a), torch.tensor([0.02, 0.0, 0.0], dtype=torch.float64), atol=1e-12,
        rtol=0,
    )  # fmt: skip


def test_bad_input():
    sym = _symbol()
    source = RobotSource("close", sym.features, robot=object(), builder=perfect_builder)
    with pytest.raises(UnknownStrategyError, match="unknown strategy 'greedy'") as e:
        Learner(sym, "greedy", source)
    assert isinstance(e.value, ValueError)
    with pytest.raises(InputDataError, match="candidates must be >= 1"):
        RobotSource("close", sym.features, robot=object(), builder=perfect_builder, candidates=0)
    scenes = list(sample_scenes("close", 50, seed=1))
    with pytest.raises(InputDataError, match="the start scene has no query"):
        RobotSource(
            "close", sym.features, start=scenes[0].replace(query=None), robot=object(),
            builder=perfect_builder,
        )  # fmt: skip
    # adapted: the old constructor refused a negative start scene; now the learner's
    # first_positive is refused (the start scene is the only situation the source shows)
    negative = next(s for s in scenes if not holds("close", s, *s.query.args))
    src = RobotSource(
        "close", sym.features, start=negative, robot=object(), builder=perfect_builder
    )
    learner = Learner(sym, "local", src)
    with pytest.raises(NoPositiveError, match="said no to all 1 situations"):
        first_positive(learner, OracleTeacher("close"))
    assert src.scene is negative and learner.labels == 0  # nothing learned
    # and nothing is drawn before a first positive: there is no table to re-arrange
    empty = RobotSource("close", sym.features, robot=object(), builder=perfect_builder)
    with pytest.raises(TorchsymError, match="no scene on the table yet"):
        empty.draw(torch.Generator())


def test_a_given_start_scene_is_the_first_example_and_the_table():
    scenes = list(sample_scenes("close", 50, seed=1))
    positive = next(s for s in scenes if holds("close", s, *s.query.args))
    sym = _symbol()
    source = RobotSource(
        "close", sym.features, start=positive, robot=object(), builder=perfect_builder
    )
    learner = Learner(sym, "local", source, seed=0)
    first = first_positive(learner, OracleTeacher("close"))
    assert first.situation.scene is positive and int(first.index) == -1
    assert first.build is None and source.scene is positive
    torch.testing.assert_close(
        learner.X[0], sym.features([Situation(positive, tuple(positive.query.args))])[0]
    )


def test_the_default_start_is_the_first_sampled_scene_where_the_symbol_holds():
    learner, source = _learner("random", seed=2, builder=perfect_builder)
    first = learner.history[0]
    want = next(
        s
        for s in sample_scenes("close", 200, seed=2 + START_SEED_OFFSET)
        if holds("close", s, *s.query.args)
    )
    assert first.situation.scene.to_dict() == want.to_dict()
    assert source.scene is first.situation.scene


def test_a_shown_situation_is_learned_as_it_is_and_leaves_the_table():
    """The old ``RobotLearner.add``: a situation not built (e.g. from a bank) is told."""
    learner, source = _learner("local", seed=1, builder=perfect_builder)
    table = source.scene
    other = next(iter(sample_scenes("close", 1, seed=9)))
    sit = Situation(other, tuple(other.query.args))
    rec = learner.tell(learner.show(source.offer(sit)), False)
    assert rec.build is None and int(rec.index) == -1 and source.scene is table
    torch.testing.assert_close(learner.X[-1], learner.symbol.features([sit])[0], rtol=0, atol=0)
    assert learner.y.tolist() == [1.0, 0.0]


def test_step_is_ask_label_tell():
    teacher = OracleTeacher("close")
    (a, _), (b, sb) = _learner(), _learner()
    stepped = a.run(teacher, 3)
    told = []
    for _ in range(3):
        p = b.ask()
        assert b.pending is p and p.build.built.args == p.build.planned.args
        told.append(b.tell(p, teacher.label(p.situation)))
    assert b.pending is None and sb.scene is told[-1].build.built.scene
    for r, s in zip(stepped, told, strict=True):
        assert bool(r.label) == bool(s.label)
        assert (r.build.operations, r.build.failed_operations) == (3, 1)
        assert (s.build.operations, s.build.failed_operations) == (3, 1)
        assert r.build.built.scene.to_dict() == s.build.built.scene.to_dict()
        assert r.build.sensed.scene.to_dict() == s.build.sensed.scene.to_dict()
        torch.testing.assert_close(s.proposal.belief, r.proposal.belief)
        torch.testing.assert_close(s.proposal.score, r.proposal.score)
    torch.testing.assert_close(b.X, a.X, rtol=0, atol=0)
    torch.testing.assert_close(b.model.predict_proba(a.X), a.model.predict_proba(a.X))


def test_skip_keeps_the_built_table_and_answers_are_checked():
    learner, source = _learner()
    p = learner.ask()
    # adapted: the old RuntimeError / ValueError are now the package's TorchsymError
    with pytest.raises(TorchsymError, match="has not been answered"):
        learner.ask()
    learner.skip(p)
    assert source.scene is p.build.built.scene and learner.X.shape == (1, 18)
    with pytest.raises(TorchsymError, match="not the one asked last"):
        learner.tell(p, True)
    q = learner.ask()  # a fresh draw from the table as built
    assert q.number == p.number + 1
    rec = learner.tell(q, False)
    assert learner.y.tolist() == [1.0, 0.0]
    # the history holds the first positive and the answered build (not the skip)
    assert len(learner.history) == 2 and learner.history[-1] is rec and rec.proposal is q


def test_a_recorded_build_replays_without_the_robot():
    a, sa = _learner()
    builds = []
    for label in (True, False):
        p = a.ask()
        builds.append(p)
        a.tell(p, label)

    def refuse(*args, **kwargs):
        raise AssertionError("the robot must not build when replaying")

    b, sb = _learner(builder=refuse)
    for p, label in zip(builds, (True, False), strict=True):
        sb.replay(p.build, int(p.index))
        q = b.ask()
        assert q.build.built is p.build.built and q.build.sensed is p.build.sensed
        torch.testing.assert_close(q.features, p.features, rtol=0, atol=0)
        b.tell(q, label)
    assert sb.rng.bit_generator.state == sa.rng.bit_generator.state
    sb.builder = noisy_builder  # the next build continues the same noise stream
    pa, pb = a.ask(), b.ask()
    assert pa.build.built.scene.to_dict() == pb.build.built.scene.to_dict()
    torch.testing.assert_close(pb.features, pa.features, rtol=0, atol=0)
    c, sc = _learner(seed=6, builder=refuse)
    sc.replay(builds[0].build, int(builds[0].index))
    with pytest.raises(ReplayMismatchError, match="but the replayed build chose") as e:
        c.ask()
    assert isinstance(e.value, ValueError)


def test_references_are_sampled_only_for_global():
    sym = _symbol()
    src = RobotSource("close", sym.features, robot=object(), builder=perfect_builder, seed=4)
    assert src.reference(torch.Generator(), needed=False) is None
    X_ref = src.reference(torch.Generator())
    want = sym.features(robot_references("close", 100, 4))
    torch.testing.assert_close(X_ref, want, rtol=0, atol=0)
    given = robot_references("close", 7, 0)
    src = RobotSource(
        "close", sym.features, robot=object(), builder=perfect_builder, reference=given
    )
    torch.testing.assert_close(src.reference(None), sym.features(given), rtol=0, atol=0)


def test_candidates_keep_every_objects_resting_face_unless_told_not_to():
    def faces(scene):
        return {o.name: _resting_face(o) for o in scene.objects}

    for keep in (True, False):
        learner, source = _learner(
            "random", seed=0, builder=perfect_builder, name="on", keep_faces=keep
        )
        start = faces(source.scene)
        assert any(f is not None for f in start.values())
        X, (pool, X_again) = source.draw(learner.generator)
        assert len(pool) == 10 and X.shape == (10, 18) and X_again is X
        same = [faces(s.scene) == start for s in pool]
        if keep:
            assert all(same)
        else:
            assert not all(same)  # the sampler turns objects onto other faces
