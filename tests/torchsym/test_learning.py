"""The active-learning loop, the teachers and symbols with their symbolic states."""

import numpy as np
import pytest
import torch

from scenegen import Ball, Box, Scene, SceneObject
from scenegen.oracles import holds
from scenegen.samplers import sample_scenes
from torchsym.symbols.features import Situation, feature_map, situations
from torchsym.active.learner import ActiveLearner, classification_rate
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.symbols.symbol import Symbol, symbolic_state
from torchsym.active.teachers import NoisyTeacher, OracleTeacher, Teacher


@pytest.fixture(scope="module")
def close_pool():
    return situations(sample_scenes("close", 300, seed=1))


@pytest.fixture(scope="module")
def close_test():
    pool = situations(sample_scenes("close", 400, seed=2))
    X = feature_map("binary")(pool)
    y = torch.tensor([holds("close", s.scene, *s.args) for s in pool], dtype=X.dtype)
    return X, y


def _symbol(name="close"):
    fmap = feature_map("binary" if name != "upright" else "unary")
    return Symbol(name, fmap.arity, fmap, GPSymbolClassifier(iterations=60))


def test_oracle_teacher_and_noisy_teacher(close_pool):
    t = OracleTeacher("close")
    assert isinstance(t, Teacher)
    labels = [t.label(s) for s in close_pool[:50]]
    assert labels == [holds("close", s.scene, *s.args) for s in close_pool[:50]]
    assert t.queries == 50
    noisy = NoisyTeacher(OracleTeacher("close"), p=1.0)
    assert [noisy.label(s) for s in close_pool[:20]] == [not v for v in labels[:20]]
    half = NoisyTeacher(OracleTeacher("close"), p=0.3, seed=4)
    flips = np.mean([half.label(s) != v for s, v in zip(close_pool[:50], labels, strict=True)])
    assert 0.1 < flips < 0.5
    with pytest.raises(KeyError, match="no oracle"):
        OracleTeacher("left_of")
    with pytest.raises(ValueError, match="p must be"):
        NoisyTeacher(t, 1.5)


@pytest.mark.parametrize("strategy", ["random", "local", "global"])
def test_learner_starts_positive_and_queries_leave_the_pool(strategy, close_pool):
    learner = ActiveLearner(
        _symbol(), strategy, close_pool, OracleTeacher("close"), candidates=50, seed=3
    )
    assert learner.history[0].label is True
    recs = learner.run(5)
    idx = [r.index for r in learner.history]
    assert len(set(idx)) == 6
    assert not learner.available[idx].any()
    assert learner.X.shape == (6, 18) and learner.y.shape == (6,)
    for r in recs:
        assert r.label == holds("close", r.situation.scene, *r.situation.args)
        assert 0.0 <= r.belief <= 1.0


def test_learner_is_reproducible(close_pool):
    a = ActiveLearner(_symbol(), "local", close_pool, OracleTeacher("close"), seed=5)
    b = ActiveLearner(_symbol(), "local", close_pool, OracleTeacher("close"), seed=5)
    assert [r.index for r in a.run(4)] == [r.index for r in b.run(4)]


def test_active_learning_learns_upright():
    pool = situations(sample_scenes("upright", 400, seed=1))
    test = situations(sample_scenes("upright", 400, seed=2))
    fmap = feature_map("unary")
    X = fmap(test)
    y = torch.tensor([holds("upright", s.scene, *s.args) for s in test], dtype=X.dtype)
    learner = ActiveLearner(_symbol("upright"), "local", pool, OracleTeacher("upright"), seed=0)
    before = float(classification_rate(learner.model, X, y))
    learner.run(15)
    after = float(classification_rate(learner.model, X, y))
    assert after > 0.8 and after > before, (before, after)


def test_learner_bad_input(close_pool):
    with pytest.raises(ValueError, match="pool is empty"):
        ActiveLearner(_symbol(), "local", [], OracleTeacher("close"))
    with pytest.raises(ValueError, match="unknown strategy"):
        ActiveLearner(_symbol(), "clever", close_pool, OracleTeacher("close"))

    class Never:
        def label(self, situation):
            return False

    with pytest.raises(ValueError, match="pass initial="):
        ActiveLearner(_symbol(), "local", close_pool[:20], Never())
    small = ActiveLearner(_symbol(), "random", close_pool[:3], OracleTeacher("close"), initial=0)
    small.run(2)
    with pytest.raises(RuntimeError, match="every situation"):
        small.step()


def _tiny_scene():
    b = SceneObject("b1", Box((0.06, 0.06, 0.06)), np.array([0.0, 0.0, 0.03]))
    s = SceneObject("s1", Ball(0.03), np.array([0.0, 0.0, 0.09]))
    far = SceneObject("s2", Ball(0.03), np.array([0.4, 0.2, 0.03]))
    return Scene((b, s, far))


def test_symbolic_state_and_symbol_save_load(tmp_path, close_pool):
    learner = ActiveLearner(_symbol(), "local", close_pool, OracleTeacher("close"), seed=0)
    learner.run(12)
    sym = learner.symbol
    scene = _tiny_scene()
    state = symbolic_state(scene, [sym])
    p = sym.probability([Situation(scene, a) for a in sym.ground(scene)])
    want = {
        f"close({','.join(a)})"
        for a, pi in zip(sym.ground(scene), p.tolist(), strict=True)
        if pi > 0.5
    }
    assert state == want
    assert len(sym.ground(scene)) == 6
    sym.save(tmp_path / "close.pt")
    back = Symbol.load(tmp_path / "close.pt")
    assert back.name == "close" and back.arity == 2 and back.features.name == "binary"
    torch.testing.assert_close(back.probability(close_pool[:30]), sym.probability(close_pool[:30]))
    torch.save({"x": 1}, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="not a saved torchsym Symbol"):
        Symbol.load(tmp_path / "bad.pt")


def test_symbol_validates_arity():
    with pytest.raises(ValueError, match="arity"):
        Symbol("on", 2, feature_map("unary"), GPSymbolClassifier())
    with pytest.raises(ValueError, match="arity must be 1 or 2"):
        Symbol("x", 3, feature_map("unary"), GPSymbolClassifier())
