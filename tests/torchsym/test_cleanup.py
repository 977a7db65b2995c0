"""The clean-up world: primitives, invalid actions, noise, observation, reward, optimal curve."""

import numpy as np
import pytest
import torch

from scenegen import Ball, Box, Scene, SceneObject, Tray
from scenegen.oracles import ORACLES
from scenegen.samplers import sample_scenes
from scenegen.stability import check_steady
from torchsym.symbols.calibration import symbol_classifier
from torchsym.cleanup.world import (
    CleanupNoise,
    CleanupWorld,
    Snapshot,
    cumulative_rewards,
    goal_atoms,
    objects_in_place,
    observe,
    optimal_actions,
    optimal_curve,
    perceive,
)
from torchsym.symbols.features import Situation, feature_map
from torchsym.relational.atoms import Atom, parse_state
from torchsym.symbols.symbol import Symbol

EXACT = CleanupNoise.none()


def table() -> Scene:
    """Hand-made: red tray t1 (right), blue tray t2 (left), box b2 on box b1, a red ball s1."""
    tray = Tray((0.3, 0.22, 0.06), 0.01)
    objs = (
        SceneObject("t1", tray, np.array([0.3, 0.0, 0.03]), color="red"),
        SceneObject("t2", tray, np.array([-0.3, 0.0, 0.03]), color="blue"),
        SceneObject("b1", Box((0.06, 0.06, 0.05)), np.array([0.0, 0.25, 0.025]), color="green"),
        SceneObject("b2", Box((0.05, 0.05, 0.04)), np.array([0.0, 0.25, 0.07]), color="grey"),
        SceneObject("s1", Ball(0.03), np.array([0.0, -0.25, 0.03]), color="red"),
    )
    scene = Scene(objs)
    assert check_steady(scene).steady
    return scene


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


def test_grab_takes_the_object_off_the_table_and_what_it_carried_falls():
    w = CleanupWorld(table(), noise=EXACT)
    state = w.step("closeHandAround(b1)")
    assert w.held == "b1" and "b1" not in w.scene
    assert Atom("inhand", ("b1",)) in state and Atom("box", ("b1",)) in state
    assert not any("b1" in a.args for a in state if a.predicate in ("on", "inside"))
    assert Atom("on", ("b2", "b1")) not in state
    assert w.scene["b2"].bottom_z() == pytest.approx(0.0, abs=1e-9)  # b2 fell onto the table
    assert check_steady(w.scene).steady


@pytest.mark.parametrize(
    ("setup", "action"),
    [
        ([], "openHandOver(t1)"),  # the hand is empty
        ([], "openHandAt(b1)"),
        ([], "closeHandAround(t1)"),  # a tray
        ([], "closeHandAround(zz)"),  # no such object
        ([], "fly(b1)"),  # no such primitive
        (["closeHandAround(s1)"], "closeHandAround(b2)"),  # the hand is full
        (["closeHandAround(s1)"], "openHandOver(s1)"),  # over itself
        (["closeHandAround(s1)"], "openHandAt(b2)"),  # b2 is not held
        (["closeHandAround(s1)"], "openHandOver(zz)"),
    ],
)
def test_invalid_actions_change_nothing(setup, action):
    w = CleanupWorld(table(), noise=EXACT)
    for a in setup:
        w.step(a)
    scene, held, before = w.scene, w.held_object, w.observe()[0]
    assert w.step(action) == before
    assert w.scene is scene and w.held_object is held
    assert "nothing changes" in w.last_event


def test_put_into_the_right_trays_pays():
    w = CleanupWorld(table(), noise=EXACT)
    assert objects_in_place(w) == 0
    w.step("closeHandAround(s1)")
    state = w.step("openHandOver(t2)")
    assert Atom("inside", ("s1", "t2")) in state and w.held is None
    assert objects_in_place(w) == 1
    w.step("closeHandAround(b2)")
    assert Atom("inside", ("b2", "t1")) in w.step("openHandOver(t1)")
    assert objects_in_place(w) == 2
    w.step("closeHandAround(b1)")
    w.step("openHandOver(t2)")  # a box in the blue tray: inside, but not in place
    assert Atom("inside", ("b1", "t2")) in w.observe()[0] and objects_in_place(w) == 2
    assert check_steady(w.scene).steady


def test_release_over_objects_and_on_the_table():
    w = CleanupWorld(table(), noise=EXACT)
    w.step("closeHandAround(b2)")
    w.step("openHandAt(b2)")
    assert w.held is None and w.scene["b2"].bottom_z() == pytest.approx(0.0, abs=1e-9)
    w.step("closeHandAround(b2)")
    assert Atom("on", ("b2", "b1")) in w.step("openHandOver(b1)")  # a box lands on a box
    w.step("closeHandAround(s1)")
    state = w.step("openHandOver(b2)")  # the ball cannot stay on top of the stack... or can it
    assert w.held is None and check_steady(w.scene).steady
    assert Atom("on", ("s1", "b2")) in state or w.scene["s1"].bottom_z() < 1e-6
    w.step("closeHandAround(b2)")
    w.step("closeHandAround(s1)")  # full hand: still holding b2
    state = w.step("openHandOver(s1)")  # nothing rests on a ball: falls beside it
    assert Atom("on", ("b2", "s1")) not in state and w.held is None


def test_noise_is_seeded_and_configurable():
    scene = next(sample_scenes("cleanup", 1, seed=3))
    plan = optimal_actions(scene) * 2
    runs = []
    for _ in range(2):
        w = CleanupWorld(scene, seed=7)
        for a in plan:
            w.step(a)
        runs.append(w.snapshot())
    assert runs[0].scene == runs[1].scene and runs[0].held == runs[1].held
    w = CleanupWorld(table(), seed=0, noise=CleanupNoise(grasp_failure=1.0))
    for _ in range(5):
        w.step("closeHandAround(b1)")
        assert w.held is None and "grasp failed" in w.last_event
    w = CleanupWorld(table(), seed=0, noise=CleanupNoise(grasp_failure=0.0, roll_out=1.0))
    w.step("closeHandAround(s1)")
    w.step("openHandOver(t2)")
    assert w.held is None and not ORACLES["inside"](w.scene, "s1", "t2")
    assert "rolled out" in w.last_event
    with pytest.raises(ValueError, match="grasp_failure"):
        CleanupNoise(grasp_failure=1.5)


def test_placement_noise_can_miss_a_tray():
    missed = 0
    for seed in range(20):
        w = CleanupWorld(table(), seed=seed, noise=CleanupNoise(0.0, 0.2, 0.0, 0.0))
        w.step("closeHandAround(s1)")
        w.step("openHandOver(t2)")
        missed += not ORACLES["inside"](w.scene, "s1", "t2")
        assert check_steady(w.scene).steady
    assert 0 < missed < 20


def test_optimal_plan_and_its_closed_form_curve():
    scene = table()
    plan = optimal_actions(scene)
    assert [str(a) for a in plan] == [
        "closeHandAround(b2)",  # the highest first: b2 rests on b1
        "openHandOver(t1)",
        "closeHandAround(b1)",
        "openHandOver(t1)",
        "closeHandAround(s1)",
        "openHandOver(t2)",
    ]
    w = CleanupWorld(scene, noise=EXACT)
    counts = [objects_in_place(w)]
    for a in [*plan, Atom("openHandAt", ("b1",)), Atom("fly", ())]:  # then two no-ops
        w.step(a)
        counts.append(objects_in_place(w))
    gamma = 0.9
    got = torch.tensor(cumulative_rewards(counts, gamma), dtype=torch.float64)
    want = torch.tensor(optimal_curve(3, 8, gamma), dtype=torch.float64)
    closed = torch.tensor(
        [sum(gamma ** (k - 1) for k in range(2, t + 1, 2) if k <= 6) for t in range(9)],
        dtype=torch.float64,
    )
    torch.testing.assert_close(want, closed)
    torch.testing.assert_close(got, want)
    assert goal_atoms(scene) == [
        Atom("inside", ("b1", "t1")),
        Atom("inside", ("b2", "t1")),
        Atom("inside", ("s1", "t2")),
    ]


def test_cumulative_rewards_pay_for_putting_and_charge_for_taking_out():
    torch.testing.assert_close(
        torch.tensor(cumulative_rewards([0, 0, 1, 0, 1], 0.5)),
        torch.tensor([0.0, 0.0, 0.5, 0.25, 0.375]),
    )


def test_a_learned_grounding_gives_probabilities_and_thresholded_atoms():
    pool = [Situation(s, tuple(s.query.args)) for s in sample_scenes("inside", 16, seed=5)]
    fmap = feature_map("binary")
    X = fmap(pool)
    y = torch.tensor([ORACLES["inside"](p.scene, *p.args) for p in pool], dtype=X.dtype)
    sym = Symbol("inside", 2, fmap, symbol_classifier("inside").fit(X, y))
    w = CleanupWorld(table(), noise=EXACT)
    w.step("closeHandAround(s1)")
    w.step("openHandOver(t2)")
    snaps = [Snapshot(table()), w.snapshot()]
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


def test_step_accepts_atoms_and_a_world_lists_its_actions():
    w = CleanupWorld(table(), noise=EXACT)
    assert len(w.actions()) == 3 * 5
    assert {str(a) for a in w.valid_actions()} == {
        "closeHandAround(b1)",
        "closeHandAround(b2)",
        "closeHandAround(s1)",
    }
    w.step(Atom("closeHandAround", ("s1",)))
    assert w.names == ["t1", "t2", "b1", "b2", "s1"]
    assert {str(a) for a in w.valid_actions()} == {
        "openHandOver(t1)",
        "openHandOver(t2)",
        "openHandOver(b1)",
        "openHandOver(b2)",
        "openHandAt(s1)",
    }
    assert parse_state(["inhand(s1)"]) <= w.observe()[0]
