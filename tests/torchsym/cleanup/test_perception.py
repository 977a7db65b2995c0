"""What the robot perceives of the clean-up world: symbolic states and beliefs."""

import pytest
import torch

from scenegen.oracles import ORACLES
from scenegen.samplers import sample_scenes
from tests.torchsym.cleanup.tables import EXACT, table
from torchsym.cleanup import CleanupWorld, Snapshot, observe, perceive
from torchsym.symbols.features import Situation, feature_map
from torchsym.symbols.registry import symbol_classifier
from torchsym.symbols.symbol import Symbol


def atoms(state):
    return sorted(map(str, state))


def test_observation_of_a_hand_checked_scene():
    state, belief = CleanupWorld(table()).observe()
    assert atoms(state) == [
        "ball(s1)",
        "blue(t2)",
        "box(b1)",
        "box(b2)",
        "on(b2,b1)",
        "red(s1)",
        "red(t1)",
        "tray(t1)",
        "tray(t2)",
    ]
    inside = {str(a): p for a, p in belief.items() if a.predicate == "inside"}
    assert sorted(inside) == [f"inside({x},{t})" for x in ("b1", "b2", "s1") for t in ("t1", "t2")]
    assert set(inside.values()) == {0.0}
    assert all(belief[a] == 1.0 for a in state)


def test_a_learned_grounding_gives_probabilities_and_thresholded_atoms():
    pool = [Situation(s, tuple(s.query.args)) for s in sample_scenes("inside", 16, seed=5)]
    fmap = feature_map("binary")
    X = fmap(pool)
    y = torch.tensor([ORACLES["inside"](p.scene, *p.args) for p in pool], dtype=X.dtype)
    sym = Symbol("inside", 2, fmap, symbol_classifier("inside", iterations=30).fit(X, y))
    w = CleanupWorld(table(), noise=EXACT)
    w.step("closeHandAround(s1)")
    w.step("openHandOver(t2)")
    snaps = [Snapshot(scene=table()), w.snapshot()]
    together = perceive(snaps, sym)
    for snap, (state, belief) in zip(snaps, together, strict=True):
        alone_state, alone_belief = observe(snap, sym)
        assert state == alone_state
        keys = sorted(belief)
        torch.testing.assert_close(
            torch.tensor([belief[k] for k in keys]), torch.tensor([alone_belief[k] for k in keys])
        )
        for a, p in belief.items():
            assert 0.0 <= p <= 1.0
            if a.predicate == "inside":
                assert (a in state) == (p > 0.5)
        oracle_state, _ = observe(snap)
        assert {a for a in state if a.predicate != "inside"} == {
            a for a in oracle_state if a.predicate != "inside"
        }
    with pytest.raises(ValueError, match="grounding"):
        observe(snaps[0], "learned")
