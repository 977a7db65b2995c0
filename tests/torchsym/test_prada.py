"""PRADA: grounding, factored-frontier inference, vectorised sampling, planning (issue #5)."""

import importlib.util
import itertools
import math
import random
from pathlib import Path

import pytest
import torch

from torchsym.relational import (
    PRADA,
    AtomCountReward,
    AtomIndex,
    PatternReward,
    RuleSet,
    ground_actions,
    ground_rules,
    parse_atom,
    parse_belief,
    parse_rules,
    parse_state,
    soften_noise,
)

GRIPPER = """
grab(X): -inhand(Y), clear(X) -> 0.9: inhand(X) | 0.1: noise

putin(X): inhand(Y), tray(X) -> 0.9: inside(Y,X), -inhand(Y) | 0.1: noise
"""

_BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "prada.py"


def _bench():
    spec = importlib.util.spec_from_file_location("prada_benchmark", _BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _atoms(*names):
    return [parse_atom(a) for a in names]


@pytest.fixture(scope="module")
def gripper():
    return parse_rules(GRIPPER)


# --------------------------------------------------------------------------- planning


def test_gripper_plans_grab_then_putin(gripper):
    planner = PRADA(gripper, AtomCountReward(["inside(b1,t1)"]), horizon=3, samples=3000, seed=0)
    belief = {"clear(b1)": 1.0, "clear(b2)": 1.0, "tray(t1)": 1.0}
    plan = planner.plan_sequence(belief)
    assert plan.actions[:2] == tuple(_atoms("grab(b1)", "putin(t1)"))
    assert planner.plan(belief) == parse_atom("grab(b1)")
    # grab(b1) -> inhand(b1) 0.9; putin(t1) -> inside(b1,t1) 0.81, inhand(b1) 0.09; a second
    # putin(t1) applies with 0.09 and, factored (inside independent of inhand), gives
    # inside = 0.81 + 0.09 * (0.9 - 0.81 * 0.9).
    assert plan.actions == tuple(_atoms("grab(b1)", "putin(t1)", "putin(t1)"))
    expected = 0.95**2 * 0.81 + 0.95**3 * (0.81 + 0.09 * (0.9 - 0.81 * 0.9))
    assert plan.value == pytest.approx(expected, rel=1e-5)


def test_plain_state_is_a_01_belief(gripper):
    planner = PRADA(gripper, AtomCountReward(["inside(b1,t1)"]), horizon=2, samples=500)
    state = parse_state(["clear(b1)", "clear(b2)", "tray(t1)"])
    assert planner.plan(state) == parse_atom("grab(b1)")
    assert planner.plan({"clear(b1)", "clear(b2)", "tray(t1)"}) == parse_atom("grab(b1)")


CHOICE = """
tryA(X): goal(X), easy(X) -> 0.95: done(X) | 0.05: noise

tryB(X): goal(X) -> 0.5: done(X) | 0.5: noise
"""


@pytest.mark.parametrize(("easy", "best"), [(0.9, "tryA(g)"), (0.2, "tryB(g)")])
def test_belief_probability_changes_the_action(easy, best):
    planner = PRADA(parse_rules(CHOICE), AtomCountReward(["done(g)"]), horizon=1, samples=500)
    plan = planner.plan_sequence({"goal(g)": 1.0, "easy(g)": easy})
    assert plan.first == parse_atom(best)
    value = 0.95 * max(easy * 0.95, 0.5)
    assert plan.value == pytest.approx(value, rel=1e-5)


TRAP = """
quick(): -used() -> 1.0: scored(a), used()

prep(): -used() -> 1.0: ready(), used()

big(): ready() -> 1.0: scored(b), scored(c), scored(d), -ready()
"""


def test_two_steps_beat_the_greedy_action():
    rules = parse_rules(TRAP)
    reward = AtomCountReward(["scored(a)", "scored(b)", "scored(c)", "scored(d)"])
    greedy = PRADA(rules, reward, horizon=1, samples=200)
    assert greedy.plan({}) == parse_atom("quick()")
    planner = PRADA(rules, reward, horizon=2, samples=500)
    plan = planner.plan_sequence({})
    assert plan.actions == tuple(_atoms("prep()", "big()"))
    assert plan.value == pytest.approx(3 * 0.95**2)


def test_no_rule_applies_plans_with_defaults(gripper):
    planner = PRADA(gripper, AtomCountReward(["inside(b1,t1)"]), horizon=3, samples=100)
    state = {"box(b1)": 1.0, "table(t1)": 1.0}  # nothing clear, no tray
    plan = planner.plan_sequence(state)
    assert plan.first in ground_actions(gripper, ["b1", "t1"])
    assert plan.value == 0.0
    # The draws are uniform over the four actions when nothing applies anywhere.
    r = PRADA(gripper, AtomCountReward([]), horizon=1, samples=2000, seed=1).rollout(state)
    counts = torch.bincount(r.choices[:, 0], minlength=len(r.actions)).double() / 2000
    torch.testing.assert_close(
        counts, torch.full((4,), 0.25, dtype=torch.float64), atol=0.03, rtol=0
    )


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


# --------------------------------------------------------------------------- inference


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


def test_grounding_expands_universal_negations(gripper):
    ground = ground_rules(gripper, ["a", "b", "t"], _atoms("grab(a)", "putin(t)"))
    grab = [g for g in ground if g.action == parse_atom("grab(a)")]
    assert len(grab) == 1
    assert {str(lit) for lit in grab[0].context} == {"-inhand(b)", "-inhand(t)", "clear(a)"}
    putin = [g for g in ground if g.action == parse_atom("putin(t)")]
    assert sorted(dict(g.sigma)["Y"] for g in putin) == ["a", "b"]
    assert {str(lit) for lit in putin[0].outcomes[0]} == {"inside(a,t)", "-inhand(a)"}


# --------------------------------------------------------------------------- sampler


def _uncertain_gripper_belief():
    return {
        "clear(b1)": 0.8,
        "clear(b2)": 0.5,
        "inhand(b2)": 0.3,
        "tray(t1)": 0.9,
        "tray(t2)": 0.6,
        "inside(b2,t2)": 0.2,
    }


@pytest.mark.parametrize("softener", [1.0, 0.3])
def test_vectorised_sampler_matches_per_sequence_reference(gripper, softener):
    bench = _bench()
    reward = AtomCountReward(["inside(b1,t1)", "inside(b2,t2)"], weight=2.0)
    planner = PRADA(
        gripper,
        reward,
        horizon=4,
        noise_softener=softener,
        default_weight=0.02,
        dtype=torch.float64,
    )
    belief = _uncertain_gripper_belief()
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
    bench = _bench()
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


def test_deterministic_under_a_seed(gripper):
    belief = _uncertain_gripper_belief()
    reward = AtomCountReward(["inside(b1,t1)"])
    a = PRADA(gripper, reward, horizon=3, samples=300, seed=7).rollout(belief)
    b = PRADA(gripper, reward, horizon=3, samples=300, seed=7).rollout(belief)
    c = PRADA(gripper, reward, horizon=3, samples=300, seed=8).rollout(belief)
    assert torch.equal(a.choices, b.choices)
    torch.testing.assert_close(a.values, b.values, rtol=0, atol=0)
    assert not torch.equal(a.choices, c.choices)


def test_float32_and_float64_agree(gripper):
    belief = _uncertain_gripper_belief()
    reward = AtomCountReward(["inside(b1,t1)", "inside(b2,t2)"])
    u = torch.rand(50, 3, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    r32 = PRADA(gripper, reward, horizon=3).rollout(belief, uniforms=u)
    r64 = PRADA(gripper, reward, horizon=3, dtype=torch.float64).rollout(belief, uniforms=u)
    assert torch.equal(r32.choices, r64.choices)
    torch.testing.assert_close(r32.values.double(), r64.values, atol=1e-5, rtol=1e-5)


def test_grounding_is_cached_per_object_set(gripper):
    planner = PRADA(gripper, AtomCountReward(["inside(b1,t1)"]), horizon=2, samples=50)
    planner.plan({"clear(b1)": 1.0, "tray(t1)": 1.0})
    planner.plan({"clear(b1)": 0.5, "tray(t1)": 1.0, "inhand(b1)": 0.5})
    assert len(planner._cache) == 1
    planner.plan({"clear(b1)": 1.0, "tray(t1)": 1.0, "clear(b3)": 1.0})
    assert len(planner._cache) == 2


# --------------------------------------------------------------------------- rewards


def test_rewards_on_states_and_beliefs():
    state = parse_state(
        ["ball(s1)", "blue(t2)", "inside(s1,t2)", "box(b1)", "red(t1)", "inside(b1,t2)"]
    )
    count = AtomCountReward(["inside(s1,t2)", "inside(b1,t1)"], weight=2.0)
    assert count(state) == 2.0
    pattern = PatternReward("inside(X,Y)", where=["ball(X)", "blue(Y)"])
    assert pattern(state) == 1.0
    index = AtomIndex(sorted(state) + _atoms("inside(b1,t1)"))
    beliefs = torch.zeros(2, len(index), dtype=torch.float64)
    for a in state:
        beliefs[:, index[a]] = 1.0
    beliefs[1, index["inside(s1,t2)"]] = 0.25
    beliefs[1, index["inside(b1,t1)"]] = 0.5
    torch.testing.assert_close(
        count.expected(beliefs, index), torch.tensor([2.0, 1.5], dtype=torch.float64)
    )
    torch.testing.assert_close(
        pattern.expected(beliefs, index), torch.tensor([1.0, 0.25], dtype=torch.float64)
    )


def test_pattern_reward_plans(gripper):
    reward = PatternReward("inside(X,Y)", where=["tray(Y)"])
    planner = PRADA(gripper, reward, horizon=2, samples=1000)
    plan = planner.plan_sequence({"clear(b1)": 1.0, "tray(t1)": 1.0})
    assert plan.actions == tuple(_atoms("grab(b1)", "putin(t1)"))


# --------------------------------------------------------------------------- bad input


def test_learned_symbol_probabilities_and_unknown_atoms_are_carried(gripper):
    planner = PRADA(gripper, AtomCountReward(["inside(b1,t1)"]), dtype=torch.float64)
    after = planner.predict(
        {"inside(b2,t1)": 0.7, "colour(b2,red)": 0.4, "clear(b1)": 1.0}, "grab(b1)"
    )
    assert after["colour(b2,red)"] == pytest.approx(0.4)
    assert after["inside(b2,t1)"] == pytest.approx(0.7)
    assert after["inhand(b1)"] == pytest.approx(0.9)


@pytest.mark.parametrize("p", [1.5, -0.1, float("nan"), "high"])
def test_bad_probability_names_the_atom(gripper, p):
    planner = PRADA(gripper, AtomCountReward(["inside(b1,t1)"]), samples=10)
    with pytest.raises(ValueError, match=r"clear\(b1\)"):
        planner.plan({"clear(b1)": p, "tray(t1)": 1.0})
    with pytest.raises(ValueError, match=r"clear\(b1\)"):
        parse_belief({"clear(b1)": p})


def test_no_actions_is_an_error(gripper):
    planner = PRADA(gripper, AtomCountReward(["inside(b1,t1)"]), samples=10)
    with pytest.raises(ValueError, match="no actions"):
        planner.plan({"clear(b1)": 1.0}, actions=[])
    with pytest.raises(ValueError, match="no actions"):
        PRADA(RuleSet(), AtomCountReward([]), samples=10).plan({"clear(b1)": 1.0})


def test_actions_can_be_restricted_or_patterns(gripper):
    planner = PRADA(gripper, AtomCountReward(["inside(b1,t1)"]), horizon=2, samples=300)
    belief = {"clear(b1)": 1.0, "clear(b2)": 1.0, "tray(t1)": 1.0}
    assert planner.plan(belief, actions=["grab(b2)", "putin(t1)"]) == parse_atom("grab(b2)")
    r = planner.rollout(belief, actions=["grab(X)"])
    assert set(map(str, r.actions)) == {"grab(b1)", "grab(b2)", "grab(t1)"}


def test_bad_parameters():
    rules = parse_rules(GRIPPER)
    reward = AtomCountReward([])
    for kw in (
        {"horizon": 0},
        {"samples": 0},
        {"discount": 0.0},
        {"noise_softener": 1.5},
        {"default_weight": 0.0},
    ):
        with pytest.raises(ValueError):
            PRADA(rules, reward, **kw)
    with pytest.raises(TypeError):
        PRADA(rules, lambda s: 0.0)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_plans_like_cpu(gripper):
    belief = _uncertain_gripper_belief()
    reward = AtomCountReward(["inside(b1,t1)", "inside(b2,t2)"])
    u = torch.rand(200, 3, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    cpu = PRADA(gripper, reward, horizon=3, dtype=torch.float64).rollout(belief, uniforms=u)
    gpu = PRADA(gripper, reward, horizon=3, dtype=torch.float64, device="cuda").rollout(
        belief, uniforms=u
    )
    assert torch.equal(cpu.choices, gpu.choices.cpu())
    torch.testing.assert_close(cpu.values, gpu.values.cpu())
    planner = PRADA(gripper, AtomCountReward(["inside(b1,t1)"]), horizon=2, device="cuda")
    assert planner.plan({"clear(b1)": 1.0, "clear(b2)": 1.0, "tray(t1)": 1.0}) == parse_atom(
        "grab(b1)"
    )
    assert math.isfinite(planner.plan_sequence({"tray(t1)": 1.0}).value)
