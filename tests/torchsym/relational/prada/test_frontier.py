"""One factored-frontier step: by hand and against RuleSet (torchsym.relational.prada.frontier)."""

import itertools
import random

import pytest
import torch

from torchsym.relational import PRADA, AtomCountReward, ground_actions, parse_state, soften_noise


def test_one_step_matches_hand_computation(gripper):
    planner = PRADA(gripper, AtomCountReward([]), dtype=torch.float64)
    belief = {"inhand(b1)": 0.6, "inhand(b2)": 0.3, "tray(t1)": 0.8, "clear(b2)": 1.0}
    after = planner.predict(belief, "putin(t1)")
    # Ground rules of putin(t1): Y = b1 and Y = b2 (Y ranges over objects other than t1).
    p1, p2 = 0.6 * 0.8, 0.3 * 0.8
    u1, u2 = p1 * (1 - p2), p2 * (1 - p1)  # the deictic reference binds uniquely
    pdef = 1 - u1 - u2
    got = torch.tensor(
        [
            after["inside(b1,t1)"],
            after["inside(b2,t1)"],
            after["inhand(b1)"],
            after["inhand(b2)"],
            after["tray(t1)"],
            after["clear(b2)"],
        ],
        dtype=torch.float64,
    )

    def held(b, u, u_other):
        # sum_g P(g) P(inhand | g): the own rule conditions it true, the other leaves b.
        x = b * (u + u_other) + u * (1 - b)
        y = x + u * (0 - 1 * 0.9)
        return y + min(max(b - x, 0), pdef)

    want = torch.tensor(
        [0.9 * u1, 0.9 * u2, held(0.6, u1, u2), held(0.3, u2, u1), 0.8, 1.0], dtype=torch.float64
    )
    torch.testing.assert_close(got, want)
    # Without clipping this is b + P(g) (0 - 1 * 0.9): the closed form.
    torch.testing.assert_close(got[2], torch.tensor(0.6 - 0.9 * u1, dtype=torch.float64))


def test_noise_softener_renormalises(gripper):
    planner = PRADA(gripper, AtomCountReward([]), noise_softener=0.5, dtype=torch.float64)
    after = planner.predict({"inhand(b1)": 1.0, "tray(t1)": 1.0}, "putin(t1)")
    (p,), noise = soften_noise([0.9], 0.1, 0.5)
    assert p == pytest.approx(0.9 / 0.95) and noise == pytest.approx(0.05 / 0.95)
    assert after["inside(b1,t1)"] == pytest.approx(p)
    assert after["inhand(b1)"] == pytest.approx(1 - p)


def _random_gripper_state(rng, objects):
    atoms = []
    for o in objects:
        for pred, q in (("clear", 0.6), ("tray", 0.3), ("inhand", 0.25)):
            if rng.random() < q:
                atoms.append(f"{pred}({o})")
    for a, b in itertools.permutations(objects, 2):
        if rng.random() < 0.1:
            atoms.append(f"inside({a},{b})")
    return parse_state(atoms)


def test_01_beliefs_reproduce_the_rule_set_exactly(gripper):
    """On 0/1 beliefs applicability is RuleSet.select and the step is the expected next state."""
    rng = random.Random(0)
    objects = ["a", "b", "c"]
    planner = PRADA(gripper, AtomCountReward([]), dtype=torch.float64)
    for _ in range(40):
        state = _random_gripper_state(rng, objects)
        for action in ground_actions(gripper, objects):
            after = planner.predict(state, action, objects=objects)
            want: dict = {}
            for nxt, p in gripper.distribution(state, action, objects).items():
                for atom in nxt if nxt is not None else state:  # noise: no change
                    want[atom] = want.get(atom, 0.0) + p
            for atom in set(after) | set(want):
                assert after.get(atom, 0.0) == pytest.approx(want.get(atom, 0.0), abs=1e-9), (
                    state,
                    action,
                    atom,
                )


def test_learned_symbol_probabilities_and_unknown_atoms_are_carried(gripper):
    planner = PRADA(gripper, AtomCountReward(["inside(b1,t1)"]), dtype=torch.float64)
    after = planner.predict(
        {"inside(b2,t1)": 0.7, "colour(b2,red)": 0.4, "clear(b1)": 1.0}, "grab(b1)"
    )
    assert after["colour(b2,red)"] == pytest.approx(0.4)
    assert after["inside(b2,t1)"] == pytest.approx(0.7)
    assert after["inhand(b1)"] == pytest.approx(0.9)
