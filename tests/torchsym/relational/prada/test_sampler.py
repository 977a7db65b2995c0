"""The vectorised sampler against the per-sequence reference (torchsym.relational.prada.sampler)."""

import pytest
import torch

from tests.torchsym.relational.benchmark import benchmark
from torchsym.errors import InputDataError
from torchsym.relational import (
    PRADA,
    AtomCountReward,
    RuleSet,
    ground_actions,
    parse_atom,
    parse_rules,
)


@pytest.mark.parametrize("softener", [1.0, 0.3])
def test_vectorised_sampler_matches_per_sequence_reference(gripper, softener, uncertain_belief):
    bench = benchmark()
    reward = AtomCountReward(["inside(b1,t1)", "inside(b2,t2)"], weight=2.0)
    planner = PRADA(
        gripper,
        reward,
        horizon=4,
        noise_softener=softener,
        default_weight=0.02,
        dtype=torch.float64,
    )
    belief = uncertain_belief
    u = torch.rand(64, 4, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    r = planner.rollout(belief, uniforms=u)
    objects = sorted({o for a in belief for o in parse_atom(a).args})
    assert list(r.actions) == ground_actions(gripper, objects)

    def expected(b):
        return reward.weight * sum(b.get(a, 0.0) for a in reward.atoms)

    choices, values = bench.reference_rollout(
        gripper,
        belief,
        objects,
        list(r.actions),
        expected,
        u.tolist(),
        discount=0.95,
        noise_softener=softener,
        default_weight=0.02,
    )
    assert r.choices.tolist() == choices
    torch.testing.assert_close(r.values, torch.tensor(values, dtype=torch.float64))
    assert len(set(map(tuple, choices))) > 5  # the draws explore several sequences


def test_vectorised_sampler_matches_reference_in_the_cleanup_world():
    bench = benchmark()
    rules, belief, reward = bench.cleanup_world(2, 2)
    planner = PRADA(rules, reward, horizon=3, dtype=torch.float64)
    u = torch.rand(32, 3, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    r = planner.rollout(belief, uniforms=u)
    objects = sorted({o for a in belief for o in parse_atom(a).args})

    def expected(b):
        return sum(b.get(a, 0.0) for a in reward.atoms)

    choices, values = bench.reference_rollout(
        rules, belief, objects, list(r.actions), expected, u.tolist()
    )
    assert r.choices.tolist() == choices
    torch.testing.assert_close(r.values, torch.tensor(values, dtype=torch.float64))


def test_deterministic_under_a_seed(gripper, uncertain_belief):
    belief = uncertain_belief
    reward = AtomCountReward(["inside(b1,t1)"])
    a = PRADA(gripper, reward, horizon=3, samples=300, seed=7).rollout(belief)
    b = PRADA(gripper, reward, horizon=3, samples=300, seed=7).rollout(belief)
    c = PRADA(gripper, reward, horizon=3, samples=300, seed=8).rollout(belief)
    assert torch.equal(a.choices, b.choices)
    torch.testing.assert_close(a.values, b.values, rtol=0, atol=0)
    assert not torch.equal(a.choices, c.choices)


def test_float32_and_float64_agree(gripper, uncertain_belief):
    belief = uncertain_belief
    reward = AtomCountReward(["inside(b1,t1)", "inside(b2,t2)"])
    u = torch.rand(50, 3, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    r32 = PRADA(gripper, reward, horizon=3).rollout(belief, uniforms=u)
    r64 = PRADA(gripper, reward, horizon=3, dtype=torch.float64).rollout(belief, uniforms=u)
    assert torch.equal(r32.choices, r64.choices)
    torch.testing.assert_close(r32.values.double(), r64.values, atol=1e-5, rtol=1e-5)


def test_default_only_actions_are_included_and_get_a_small_weight():
    rules = RuleSet(parse_rules("go(X): at(X) -> 1.0: there(X)").rules)
    wait = parse_rules("wait(X) [default]: true -> 0.5: no change | 0.5: noise")
    rules.defaults["wait"] = wait.defaults["wait"]
    planner = PRADA(
        rules, AtomCountReward(["there(a)"]), horizon=1, samples=2000, default_weight=0.05
    )
    r = planner.rollout({"at(a)": 1.0})
    assert set(map(str, r.actions)) == {"go(a)", "wait(a)"}
    share = float((r.choices[:, 0] == r.actions.index(parse_atom("wait(a)"))).double().mean())
    assert share == pytest.approx(0.05 / 1.05, abs=0.02)


def test_draws_are_uniform_when_nothing_applies(gripper):
    state = {"box(b1)": 1.0, "table(t1)": 1.0}  # nothing clear, no tray
    r = PRADA(gripper, AtomCountReward([]), horizon=1, samples=2000, seed=1).rollout(state)
    counts = torch.bincount(r.choices[:, 0], minlength=len(r.actions)).double() / 2000
    torch.testing.assert_close(
        counts, torch.full((4,), 0.25, dtype=torch.float64), atol=0.03, rtol=0
    )


def test_uniforms_must_be_n_by_h(gripper, uncertain_belief):
    planner = PRADA(gripper, AtomCountReward([]), horizon=3)
    with pytest.raises(InputDataError, match="uniforms"):
        planner.rollout(uncertain_belief, uniforms=torch.rand(4, 2))
