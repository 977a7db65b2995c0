"""The PRADA planner: plans, defaults, caching, bad input (torchsym.relational.prada.planner)."""

import math

import pytest
import torch

from torchsym.errors import InputDataError, RelationalError
from torchsym.relational import (
    PRADA,
    ActionPlan,
    AtomCountReward,
    PatternReward,
    RuleSet,
    ground_actions,
    parse_atom,
    parse_rules,
    parse_state,
)


def _atoms(*names):
    return [parse_atom(a) for a in names]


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
    assert isinstance(plan, ActionPlan) and plan.first == plan.actions[0]


def test_action_plan_is_a_keyword_only_record():
    plan = ActionPlan(actions=tuple(_atoms("grab(b1)", "putin(t1)")), value=0.5)
    assert plan.first == parse_atom("grab(b1)")
    with pytest.raises(TypeError):
        ActionPlan(plan.actions, 0.5)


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


def test_grounding_is_cached_per_object_set(gripper):
    planner = PRADA(gripper, AtomCountReward(["inside(b1,t1)"]), horizon=2, samples=50)
    planner.plan({"clear(b1)": 1.0, "tray(t1)": 1.0})
    planner.plan({"clear(b1)": 0.5, "tray(t1)": 1.0, "inhand(b1)": 0.5})
    assert len(planner._cache) == 1
    planner.plan({"clear(b1)": 1.0, "tray(t1)": 1.0, "clear(b3)": 1.0})
    assert len(planner._cache) == 2


def test_pattern_reward_plans(gripper):
    reward = PatternReward("inside(X,Y)", where=["tray(Y)"])
    planner = PRADA(gripper, reward, horizon=2, samples=1000)
    plan = planner.plan_sequence({"clear(b1)": 1.0, "tray(t1)": 1.0})
    assert plan.actions == tuple(_atoms("grab(b1)", "putin(t1)"))


@pytest.mark.parametrize("p", [1.5, -0.1, float("nan"), "high"])
def test_bad_probability_names_the_atom(gripper, p):
    planner = PRADA(gripper, AtomCountReward(["inside(b1,t1)"]), samples=10)
    with pytest.raises(RelationalError, match=r"clear\(b1\)"):
        planner.plan({"clear(b1)": p, "tray(t1)": 1.0})


def test_no_actions_is_an_error(gripper):
    planner = PRADA(gripper, AtomCountReward(["inside(b1,t1)"]), samples=10)
    with pytest.raises(InputDataError, match="no actions"):
        planner.plan({"clear(b1)": 1.0}, actions=[])
    with pytest.raises(ValueError, match="no actions"):
        PRADA(RuleSet(), AtomCountReward([]), samples=10).plan({"clear(b1)": 1.0})


def test_actions_can_be_restricted_or_patterns(gripper):
    planner = PRADA(gripper, AtomCountReward(["inside(b1,t1)"]), horizon=2, samples=300)
    belief = {"clear(b1)": 1.0, "clear(b2)": 1.0, "tray(t1)": 1.0}
    assert planner.plan(belief, actions=["grab(b2)", "putin(t1)"]) == parse_atom("grab(b2)")
    r = planner.rollout(belief, actions=["grab(X)"])
    assert set(map(str, r.actions)) == {"grab(b1)", "grab(b2)", "grab(t1)"}


def test_bad_parameters(gripper):
    rules = gripper
    reward = AtomCountReward([])
    for kw in (
        {"horizon": 0},
        {"samples": 0},
        {"discount": 0.0},
        {"noise_softener": 1.5},
        {"default_weight": 0.0},
        {"dtype": torch.long},
    ):
        with pytest.raises(InputDataError, match=next(iter(kw))):
            PRADA(rules, reward, **kw)
    with pytest.raises(TypeError):
        PRADA(rules, lambda s: 0.0)
    with pytest.raises(TypeError):
        PRADA(rules.rules, reward)
    with pytest.raises(InputDataError, match="objects"):
        PRADA(rules, reward, samples=10).plan({"clear(b1)": 1.0}, objects="b1")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_plans_like_cpu(gripper, uncertain_belief):
    belief = uncertain_belief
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
