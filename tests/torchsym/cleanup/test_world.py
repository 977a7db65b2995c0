"""The clean-up world: the motor primitives, invalid actions and the action noise."""

import dataclasses

import pytest

from scenegen.oracles import ORACLES
from scenegen.samplers import sample_scenes
from scenegen.stability import check_steady
from tests.torchsym.cleanup.tables import EXACT, table
from torchsym.cleanup import (
    CleanupNoise,
    CleanupWorld,
    Snapshot,
    as_snapshot,
    objects_in_place,
    optimal_actions,
)
from torchsym.relational.atoms import Atom, parse_state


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
        w = CleanupWorld(
            table(),
            seed=seed,
            noise=CleanupNoise(grasp_failure=0.0, place_sigma=0.2, roll_out=0.0, yaw_sigma=0.0),
        )
        w.step("closeHandAround(s1)")
        w.step("openHandOver(t2)")
        missed += not ORACLES["inside"](w.scene, "s1", "t2")
        assert check_steady(w.scene).steady
    assert 0 < missed < 20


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


def test_records_are_keyword_only_and_frozen():
    with pytest.raises(TypeError):
        CleanupNoise(0.0, 0.2, 0.0, 0.0)  # type: ignore[misc]
    with pytest.raises(TypeError):
        Snapshot(table())  # type: ignore[misc]
    snap = Snapshot(scene=table())
    with pytest.raises(dataclasses.FrozenInstanceError):
        snap.held = None  # type: ignore[misc]
    assert CleanupWorld(table()).snapshot() == snap


def test_a_world_a_snapshot_and_a_scene_are_all_world_like():
    w = CleanupWorld(table(), noise=EXACT)
    w.step("closeHandAround(s1)")
    snap = w.snapshot()
    assert as_snapshot(w) == snap and as_snapshot(snap) is snap
    assert as_snapshot(table()) == Snapshot(scene=table())
    with pytest.raises(TypeError, match="CleanupWorld, Snapshot or Scene"):
        as_snapshot([])  # type: ignore[arg-type]
