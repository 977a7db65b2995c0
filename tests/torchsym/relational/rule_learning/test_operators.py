"""The search operators, one at a time (torchsym.relational.rule_learning.operators)."""

import typing

import torch

from tests.torchsym.relational.rule_learning.worlds import pq_transitions, stack_transitions
from torchsym.relational import (
    OPERATORS,
    Operator,
    RuleSet,
    learn_rules,
    parse_atom,
    parse_literal,
    parse_rule,
    parse_transition,
)


def test_operator_names():
    assert typing.get_args(Operator) == OPERATORS
    assert OPERATORS[0] == "explain_examples" and len(OPERATORS) == 7


def _only(rs, action="act"):
    rules = [r for r in rs.rules if r.action.predicate == action]
    assert len(rules) == 1, rs.text()
    return rules[0]


def _ctx(*lits):
    return tuple(sorted(parse_literal(x) for x in lits))


def test_explain_examples_builds_a_rule_from_an_example():
    data = [parse_transition(t) for t in pq_transitions(extra=("r",))]
    rs = learn_rules(data, operators=["explain_examples"])
    r = _only(rs)
    assert parse_literal("p(X)") in r.context
    assert r.outcomes == ((parse_literal("q(X)"),),)
    torch.testing.assert_close(torch.tensor(r.probabilities), torch.tensor([1.0]))
    assert rs.log_likelihood(data) > RuleSet().log_likelihood(data)


def test_drop_context_literals_generalises():
    data = pq_transitions(extra=("r",))
    start = [parse_rule("act(X): p(X), r(X) -> 1: q(X)")]
    r = _only(learn_rules(data, operators=["drop_context_literals"], initial=start))
    assert r.context == _ctx("p(X)")


def test_add_literals_specialises():
    data = pq_transitions()
    start = [parse_rule("act(X): true -> 1: q(X)")]
    r = _only(learn_rules(data, operators=["add_literals"], initial=start))
    assert r.context == _ctx("p(X)")
    assert r.outcomes == ((parse_literal("q(X)"),),)


def test_drop_rules_removes_a_useless_rule():
    data = [(s, a, s) for s, a, _ in pq_transitions(extra=("r",))]  # the action does nothing
    start = [parse_rule("act(X): r(X) -> 1: no change")]
    assert learn_rules(data, operators=[], initial=start).rules  # kept without the operator
    rs = learn_rules(data, operators=["drop_rules"], initial=start)
    assert rs.rules == []


def test_split_on_literals_makes_two_rules():
    data = []
    for s, a, s2 in pq_transitions():
        x = parse_atom(a).args[0]
        data.append((s, a, s2 if f"p({x})" in s else [*s, f"w({x})"]))
    start = [parse_rule("act(X): true -> 0.5: q(X) | 0.5: w(X)")]
    rs = learn_rules(data, operators=["split_on_literals"], initial=start)
    got = sorted((r.context, r.outcomes) for r in rs.rules)
    assert got == sorted(
        [
            (_ctx("p(X)"), ((parse_literal("q(X)"),),)),
            (_ctx("-p(X)"), ((parse_literal("w(X)"),),)),
        ]
    )


def test_add_references_binds_a_deictic_variable():
    data = stack_transitions()
    start = [parse_rule("act(X): true -> 1: noise")]
    r = _only(learn_rules(data, operators=["add_references"], initial=start))
    assert len(r.references) == 1
    v = r.references[0]
    assert r.context == _ctx(f"on(X,{v})")
    assert r.outcomes == ((parse_literal(f"-on(X,{v})"),),)


def test_drop_references_removes_a_needless_reference():
    data = pq_transitions(extra=("r",))
    start = [parse_rule("act(X): p(X), r(Y) -> 1: q(X)")]  # r(Y): exactly one r-object
    r = _only(learn_rules(data, operators=["drop_references"], initial=start))
    assert r.context == _ctx("p(X)")
    assert r.references == ()
