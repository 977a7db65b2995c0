"""Learning NID rules (Pasula et al. 2007): recovery, determinism, bad input
(torchsym.relational.rule_learning.search)."""

import pytest
import torch

from tests.torchsym.relational.benchmark import benchmark
from tests.torchsym.relational.rule_learning.worlds import pq_transitions
from torchsym.errors import InputDataError
from torchsym.relational import (
    RelationalError,
    Signature,
    Transition,
    learn_rules,
    parse_atom,
    parse_rule,
    parse_state,
    rule_set_score,
)


def test_recovers_known_dynamics_from_500_transitions():
    bench = benchmark()
    data = bench.gripper_transitions(500, seed=0)
    learned = learn_rules(data, signature=bench.LEARNING_SIGNATURE, seed=0)
    tvs, strict = bench.held_out_tv(learned)  # 400 held-out (state, action) pairs
    tv = torch.tensor(tvs)
    assert tv.mean() < 0.1
    assert (tv <= 0.1).float().mean() >= 0.8
    assert sum(strict) / len(strict) < 0.1
    # The learned rules score better than the true ones on their training data.
    truth = bench.LEARNING_TRUTH
    assert rule_set_score(learned, data, alpha=1.0) >= rule_set_score(truth, data, alpha=1.0)


def test_same_seed_same_rules():
    data = benchmark().gripper_transitions(150, seed=3)
    a = learn_rules(data, seed=7).text()
    assert learn_rules(data, seed=7).text() == a
    assert learn_rules(benchmark().gripper_transitions(150, seed=3), seed=7).text() == a


def test_initial_rules_are_renamed_to_the_learners_variables():
    data = pq_transitions(extra=("r",))
    start = [parse_rule("act(A): p(A), r(X) -> 1: q(A)")]  # X clashes with the learner's X
    rs = learn_rules(data, operators=[], initial=start)
    (rule,) = rs.rules
    assert rule.action == parse_atom("act(X)")
    assert {str(lit) for lit in rule.context} == {"p(X)", "r(V1)"}


def test_unknown_predicate_with_signature_names_the_transition():
    data = [(["on(a,b)"], "grab(a)", ["inhand(a)"]), (["box(a)"], "grab(a)", [])]
    sig = Signature(predicates={"on": 2, "inhand": 1}, actions={"grab": 1})
    with pytest.raises(RelationalError, match=r"transition 1, state: unknown predicate 'box'"):
        learn_rules(data, signature=sig)
    with pytest.raises(RelationalError, match=r"transition 0, action: unknown action 'grab'"):
        learn_rules(
            data[:1], signature=Signature(predicates={"on": 2, "inhand": 1}, actions={"drop": 1})
        )


def test_arity_mismatch_names_the_transition():
    data = [(["on(a,b)"], "grab(a)", []), ([], "grab(a)", []), ([], "grab(a)", ["on(a)"])]
    with pytest.raises(RelationalError, match=r"transition 2, next_state: on\(a\) has 1"):
        learn_rules(data)
    with pytest.raises(RelationalError, match="transition 1, state"):
        learn_rules([([], "grab(a)", []), (["on(a,"], "grab(a)", [])])


def test_empty_and_bad_options():
    with pytest.raises(InputDataError, match="no transitions"):
        learn_rules([])
    with pytest.raises(InputDataError, match="unknown operators"):
        learn_rules(pq_transitions(), operators=["explain"])
    with pytest.raises(InputDataError, match="alpha"):
        learn_rules(pq_transitions(), alpha=-1)
    with pytest.raises(ValueError, match="p_min"):  # still a ValueError
        learn_rules(pq_transitions(), p_min=0.0)


def test_no_rule_applies_gives_the_default():
    sig = Signature(predicates={"p": 1, "q": 1}, actions={"act": 1, "other": 2})
    rs = learn_rules(pq_transitions(), signature=sig)
    s = parse_state(["q(a)"])
    rule, sigma = rs.select(s, parse_atom("act(a)"))
    assert rule.default and sigma == {"X": "a"}
    dist = rs.distribution(s, parse_atom("act(a)"))
    torch.testing.assert_close(
        torch.tensor(sum(dist.values()), dtype=torch.float64),
        torch.tensor(1.0, dtype=torch.float64),
    )
    assert dist[s] > 0.9
    # An action never seen gets a default rule; so does an action with a repeated argument.
    rule, _ = rs.select(s, parse_atom("other(a,b)"))
    assert rule.default and rule.action.arity == 2
    assert rs.select(s, parse_atom("other(a,a)"))[0].default
    assert rs.likelihood(Transition(s, parse_atom("act(a)"), s)) > 0.9
