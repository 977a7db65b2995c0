"""NID rules and rule sets (torchsym.relational.rules)."""

import math

import pytest
import torch

from torchsym.errors import InputDataError
from torchsym.relational import (
    NIDRule,
    RelationalError,
    RuleSet,
    apply_outcome,
    default_rule,
    format_rule,
    parse_atom,
    parse_literal,
    parse_rule,
    parse_rules,
    parse_state,
    parse_transition,
)


def test_rule_format_parse_round_trip():
    texts = [
        "closeHandAround(X): ball(X), -inhand(Y) -> 0.8: inhand(X) | 0.2: noise",
        "puton(X): inhand(Y), -ball(X) -> 0.7: on(Y,X), -inhand(Y) | 0.3: no change",
        "grab(X) [default]: true -> 0.9: no change | 0.1: noise",
    ]
    for text in texts:
        r = parse_rule(text)
        assert format_rule(r) == text
        assert parse_rule(format_rule(r)) == r
    rs = parse_rules("\n\n".join(texts))
    assert parse_rules(rs.text()).text() == rs.text()


def test_bad_rules():
    with pytest.raises(RelationalError, match="sum to"):
        parse_rule("a(X): p(X) -> 0.5: q(X)")
    with pytest.raises(RelationalError, match="line 3"):
        parse_rules("a(X): p(X) -> 1: q(X)\n\na(X) p(X)")
    with pytest.raises(RelationalError, match="neither an action argument"):
        parse_rule("a(X): -p(Y) -> 1: q(Y)")


def test_coverage_needs_a_unique_substitution():
    r = parse_rule("puton(X): inhand(Y) -> 1: on(Y,X), -inhand(Y)")
    assert r.references == ("Y",)
    a = parse_atom("puton(t)")
    assert r.substitution(parse_state(["inhand(b1)"]), a) == {"X": "t", "Y": "b1"}
    assert not r.covers(parse_state(["inhand(b1)", "inhand(b2)"]), a)  # two substitutions
    assert not r.covers(parse_state([]), a)  # none
    # Distinct variables denote distinct objects.
    assert not r.covers(parse_state(["inhand(t)"]), a)
    assert not r.covers(parse_state(["inhand(b1)"]), parse_atom("grab(t)"))


def test_negated_free_variables_are_universal():
    r = parse_rule("grab(X): ball(X), -inhand(Y) -> 1: inhand(X)")
    assert r.references == ()
    a = parse_atom("grab(b1)")
    assert r.covers(parse_state(["ball(b1)", "ball(b2)"]), a)
    assert not r.covers(parse_state(["ball(b1)", "inhand(b2)"]), a)
    # Universal variables range over objects other than the bound ones.
    assert r.covers(parse_state(["ball(b1)", "inhand(b1)"]), a)


def test_apply_outcome_and_distribution():
    s = parse_state(["on(b1,t)", "ball(b1)"])
    r = parse_rule("grab(X): on(X,Y) -> 0.7: inhand(X), -on(X,Y) | 0.2: no change | 0.1: noise")
    sigma = r.substitution(s, parse_atom("grab(b1)"))
    assert sigma == {"X": "b1", "Y": "t"}
    s2 = apply_outcome(s, r.outcomes[0], sigma)
    assert s2 == parse_state(["inhand(b1)", "ball(b1)"])
    dist = RuleSet([r]).distribution(s, parse_atom("grab(b1)"))
    assert dist == pytest.approx({s2: 0.7, s: 0.2, None: 0.1})


def test_likelihood_with_noise_and_default():
    r = parse_rule("grab(X): on(X,Y) -> 0.7: inhand(X), -on(X,Y) | 0.3: noise")
    rs = RuleSet([r], p_min=1e-3)
    ok = parse_transition((["on(b,t)"], "grab(b)", ["inhand(b)"]))
    odd = parse_transition((["on(b,t)"], "grab(b)", ["on(b,c)"]))
    none = parse_transition((["inhand(b)"], "grab(b)", ["inhand(b)"]))  # default rule
    got = torch.tensor([rs.likelihood(ok), rs.likelihood(odd), rs.likelihood(none)])
    want = torch.tensor([0.7 + 0.3e-3, 0.3e-3, 0.5 + 0.5e-3], dtype=got.dtype)
    torch.testing.assert_close(got, want)
    torch.testing.assert_close(
        torch.tensor(rs.log_likelihood([ok, odd])),
        torch.tensor(math.log(0.7 + 0.3e-3) + math.log(0.3e-3)),
    )


def test_overlapping_rules_give_the_default():
    r1 = parse_rule("grab(X): ball(X) -> 1: inhand(X)")
    r2 = parse_rule("grab(X): red(X) -> 1: broken(X)")
    d = default_rule("grab(X)", noise=0.25)
    rs = RuleSet([r1, r2, d])
    s = parse_state(["ball(b)", "red(b)"])
    rule, _ = rs.select(s, parse_atom("grab(b)"))
    assert rule is d
    assert rs.select(parse_state(["ball(b)"]), parse_atom("grab(b)"))[0] is r1


def test_rule_validation():
    with pytest.raises(RelationalError, match="sum to"):
        NIDRule(action=parse_atom("a(X)"), outcomes=((),), probabilities=(0.5,), noise=0.0)
    with pytest.raises(RelationalError, match="must be variables"):
        NIDRule(action=parse_atom("a(b)"))
    with pytest.raises(RelationalError, match="distinct"):
        NIDRule(action=parse_atom("a(X,X)"))
    with pytest.raises(RelationalError, match="outcomes but"):
        NIDRule(action=parse_atom("a(X)"), outcomes=((), ()), probabilities=(1.0,))
    with pytest.raises(TypeError):
        NIDRule(parse_atom("a(X)"))  # keyword-only


def test_rule_is_keyword_only_and_built_like_parse_rule():
    text = "grab(X): ball(X) -> 0.9: inhand(X) | 0.1: noise"
    rule = NIDRule(
        action=parse_atom("grab(X)"),
        context=(parse_literal("ball(X)"),),
        outcomes=((parse_literal("inhand(X)"),),),
        probabilities=(0.9,),
        noise=0.1,
    )
    parsed = parse_rule(text)
    assert format_rule(rule) == text
    assert (rule.action, rule.context, rule.outcomes) == (
        parsed.action,
        parsed.context,
        parsed.outcomes,
    )
    assert rule.noise == pytest.approx(parsed.noise)
    assert rule.complexity == 2
    assert format_rule(rule.with_probabilities([0.5], 0.5)) == (
        "grab(X): ball(X) -> 0.5: inhand(X) | 0.5: noise"
    )


def test_rule_set_p_min_must_be_a_probability():
    for p_min in (0.0, 1.0, -1.0):
        with pytest.raises(InputDataError, match="p_min"):
            RuleSet(p_min=p_min)
    with pytest.raises(ValueError, match="p_min"):
        RuleSet(p_min=2.0)
