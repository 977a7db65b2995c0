"""Symbolic states: one function for oracles (by name) and learned symbols, in any mix."""

import dataclasses
import itertools

import numpy as np
import pytest
import torch

from scenegen import Ball, Box, Cylinder, Scene, SceneObject, Tray
from scenegen.oracles import holds
from scenegen.samplers import sample_scenes
from torchsym.errors import InputDataError, UnknownSymbolError
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.symbols import SYMBOLS, Situation, feature_map, labelled, situations, symbol_spec
from torchsym.symbols.state import ground_atoms, symbolic_state


def _scene():
    b = SceneObject("b1", Box((0.06, 0.06, 0.06)), np.array([0.0, 0.0, 0.03]))
    s = SceneObject("s1", Ball(0.03), np.array([0.0, 0.0, 0.09]))
    c = SceneObject("c1", Cylinder(0.02, 0.12), np.array([0.3, 0.0, 0.06]))
    t = SceneObject("t1", Tray((0.3, 0.2, 0.05), 0.01), np.array([-0.3, 0.0, 0.025]))
    return Scene((b, s, c, t))


def test_state_of_a_hand_made_scene():
    assert symbolic_state(_scene()) == {
        "on(s1,b1)",
        "close(s1,b1)",
        "close(b1,s1)",
        "upright(c1)",
    }
    assert symbolic_state(_scene(), ["upright"]) == {"upright(c1)"}


def test_ground_atoms_skip_undefined():
    assert list(ground_atoms(_scene(), "upright")) == [("c1",)]
    pairs = list(ground_atoms(_scene(), "on"))
    assert len(pairs) == 12 and ("b1", "b1") not in pairs
    # adapted: an unregistered name is the registry's UnknownSymbolError (a KeyError)
    with pytest.raises(UnknownSymbolError, match="unknown symbol 'left_of'") as e:
        list(ground_atoms(_scene(), "left_of"))
    assert isinstance(e.value, KeyError)


def test_a_symbol_without_an_oracle_has_no_oracle_state(monkeypatch):
    monkeypatch.setitem(SYMBOLS, "on", dataclasses.replace(SYMBOLS["on"], oracle=None))
    assert list(ground_atoms(_scene(), "on"))  # its atoms are still defined
    with pytest.raises(UnknownSymbolError, match="'on' has no oracle"):
        symbolic_state(_scene(), ["on"])
    # and the default state leaves it out
    assert symbolic_state(_scene()) == {"close(s1,b1)", "close(b1,s1)", "upright(c1)"}


def test_state_matches_brute_force_over_sampled_scenes():
    for s in sample_scenes("inside", 10, seed=3):
        want = set()
        for x, y in itertools.permutations(s.names, 2):
            for sym in ("on", "close", "inside"):
                if holds(sym, s, x, y):
                    want.add(f"{sym}({x},{y})")
        for x in s.names:
            if s[x].tilt() is not None and holds("upright", s, x):
                want.add(f"upright({x})")
        assert symbolic_state(s) == want


def _tiny_scene():
    b = SceneObject("b1", Box((0.06, 0.06, 0.06)), np.array([0.0, 0.0, 0.03]))
    s = SceneObject("s1", Ball(0.03), np.array([0.0, 0.0, 0.09]))
    far = SceneObject("s2", Ball(0.03), np.array([0.4, 0.2, 0.03]))
    return Scene((b, s, far))


@pytest.fixture(scope="module")
def learned_close():
    """``close`` fitted on 13 oracle-labelled situations (the old test let a learner ask 12)."""
    sym = symbol_spec("close").symbol(iterations=60)
    X, y = labelled("close", 13, seed=1)
    sym.classifier.fit(X, y)
    return sym


def test_the_state_of_a_learned_symbol_is_its_classifiers(learned_close):
    sym = learned_close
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
    # the threshold, and learned symbols mixed with oracles
    assert symbolic_state(scene, [sym], threshold=1.0) == set()
    assert symbolic_state(scene, [sym], threshold=-1.0) == {
        f"close({a},{b})" for a, b in sym.ground(scene)
    }
    mixed = symbolic_state(scene, [sym, "on"])
    assert mixed == state | symbolic_state(scene, ["on"]) and "on(s1,b1)" in mixed


def test_a_batched_learned_symbol_is_refused():
    pool = situations(sample_scenes("close", 8, seed=2))
    fmap = feature_map("binary")
    X = fmap(pool).expand(2, -1, -1)
    y = torch.tensor([1.0, 0.0] * 4, dtype=X.dtype).expand(2, -1)
    sym = symbol_spec("close").symbol(iterations=10)
    sym.classifier = GPSymbolClassifier(iterations=10).fit(X, y)
    with pytest.raises(InputDataError, match="batched classifier"):
        symbolic_state(_tiny_scene(), [sym])
