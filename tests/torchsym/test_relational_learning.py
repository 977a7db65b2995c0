"""Learning NID rules (Pasula et al. 2007): outcome fitting, search operators, recovery."""

import itertools
import math
import random
import time

import pytest
import torch

from torchsym.relational import (
    Atom,
    RelationalError,
    RuleSet,
    Signature,
    Transition,
    apply_outcome,
    fit_outcome_probabilities,
    learn_rules,
    next_state_tv,
    parse_atom,
    parse_literal,
    parse_rule,
    parse_rules,
    parse_state,
    parse_transition,
    rule_set_score,
)
from torchsym.relational.rule_learning import _compile, _Example, _unique_substitution

# --------------------------------------------------------------------------------------------
# A small gripper world generated from known NID rules.

TRUE_RULES = """
grab(X): block(X), on(X,Y), -inhand(Z) -> 0.9: inhand(X), -on(X,Y) | 0.05: no change | 0.05: noise

grab(X): ball(X), on(X,Y), -inhand(Z) -> 0.3: inhand(X), -on(X,Y) | 0.65: no change | 0.05: noise

puton(X): inhand(Y), -ball(X) -> 0.8: on(Y,X), -inhand(Y) | 0.15: no change | 0.05: noise

puton(X): inhand(Y), ball(X) -> 0.3: on(Y,X), -inhand(Y) | 0.65: no change | 0.05: noise

knock(X): on(X,Y), table(Z) -> 0.7: on(X,Z), -on(X,Y) | 0.25: no change | 0.05: noise

grab(X) [default]: true -> 0.95: no change | 0.05: noise

puton(X) [default]: true -> 0.95: no change | 0.05: noise

knock(X) [default]: true -> 0.95: no change | 0.05: noise
"""
TRUTH = parse_rules(TRUE_RULES)
SIGNATURE = Signature(
    {"table": 1, "block": 1, "ball": 1, "on": 2, "inhand": 1},
    {"grab": 1, "puton": 1, "knock": 1},
)


def random_pair(rng, n=5):
    """A random state (objects on the table or stacked, maybe one in the hand) and action."""
    objs = [f"o{i}" for i in range(1, n + 1)]
    atoms = {Atom("table", ("t",))}
    for o in objs:
        atoms.add(Atom(rng.choice(["block", "ball"]), (o,)))
    placed = ["t"]
    held = rng.choice(objs) if rng.random() < 0.5 else None
    for o in rng.sample(objs, len(objs)):
        if o == held:
            atoms.add(Atom("inhand", (o,)))
            continue
        atoms.add(Atom("on", (o, "t" if rng.random() < 0.4 else rng.choice(placed))))
        placed.append(o)
    action = Atom(rng.choice(["grab", "puton", "knock"]), (rng.choice(["t", *objs]),))
    return frozenset(atoms), action


def sample_next(rng, s, a):
    """Sample from the true rules; noise moves a random object onto another one (a change that
    no explicit outcome of the applying rule predicts)."""
    rule, sigma = TRUTH.select(s, a)
    outs = [apply_outcome(s, o, sigma) for o in rule.outcomes]
    u = rng.random()
    for s2, p in zip(outs, rule.probabilities, strict=True):
        if u < p:
            return s2
        u -= p
    objs = sorted({x for atom in s for x in atom.args} - {"t"})
    while True:
        o = rng.choice(objs)
        base = rng.choice([x for x in ["t", *objs] if x != o])
        keep = {x for x in s if not (x.predicate in ("on", "inhand") and x.args[0] == o)}
        s2 = frozenset(keep | {Atom("on", (o, base))})
        if s2 not in outs:
            return s2


def dataset(n, seed):
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        s, a = random_pair(rng)
        out.append(Transition(s, a, sample_next(rng, s, a)))
    return out


def strict_tv(p, q):
    """TV with the noise outcome as one more atom and every explicit state distinct."""
    return 0.5 * sum(abs(p.get(k, 0.0) - q.get(k, 0.0)) for k in set(p) | set(q))


def test_recovers_known_dynamics_from_500_transitions():
    data = dataset(500, seed=0)
    t0 = time.perf_counter()
    learned = learn_rules(data, signature=SIGNATURE, seed=0)
    elapsed = time.perf_counter() - t0
    rng = random.Random(12345)
    tvs, strict = [], []
    for _ in range(400):  # held-out (state, action) pairs
        s, a = random_pair(rng)
        truth, model = TRUTH.distribution(s, a), learned.distribution(s, a)
        tvs.append(next_state_tv(truth, model))
        strict.append(strict_tv(truth, model))
    tv = torch.tensor(tvs)
    print(
        f"\nTV over {len(tvs)} held-out pairs: mean {tv.mean():.4f}, max {tv.max():.4f}, "
        f"within 0.1: {(tv <= 0.1).float().mean():.3f}; strict mean "
        f"{sum(strict) / len(strict):.4f}, max {max(strict):.4f}; "
        f"learning took {elapsed:.2f} s\n{learned.text()}"
    )
    assert tv.mean() < 0.1
    assert (tv <= 0.1).float().mean() >= 0.8
    assert sum(strict) / len(strict) < 0.1
    # The learned rules score better than the true ones on their training data.
    assert rule_set_score(learned, data, alpha=1.0) >= rule_set_score(TRUTH, data, alpha=1.0)


def test_same_seed_same_rules():
    data = dataset(150, seed=3)
    a = learn_rules(data, seed=7).text()
    assert learn_rules(data, seed=7).text() == a
    assert learn_rules(dataset(150, seed=3), seed=7).text() == a


# --------------------------------------------------------------------------------------------
# Outcome probabilities


def test_fit_single_coverage_matches_closed_form():
    eps = 1e-3
    covers = [[0]] * 6 + [[1]] * 3 + [[]] * 1
    fit = fit_outcome_probabilities(covers, 3, eps)
    n, n0, k = 10, 1, 2
    q = n0 / (n * (1 - k * eps))
    want = torch.tensor([6 / n - q * eps, 3 / n - q * eps, 0.0, q], dtype=torch.float64)
    got = torch.tensor([*fit.probabilities, fit.noise], dtype=torch.float64)
    torch.testing.assert_close(got, want)
    # With a tiny p_min these are the frequencies.
    fit = fit_outcome_probabilities(covers, 2, 1e-9)
    torch.testing.assert_close(
        torch.tensor([*fit.probabilities, fit.noise], dtype=torch.float64),
        torch.tensor([0.6, 0.3, 0.1], dtype=torch.float64),
        atol=1e-8,
        rtol=0,
    )


def _ll(covers, p, q, eps):
    liks = [sum(p[o] for o in c) + q * eps for c in covers]
    return sum(math.log(x) for x in liks) if min(liks) > 0 else -math.inf


@pytest.mark.parametrize("eps", [0.05, 0.2])
def test_fit_overlapping_outcomes_matches_brute_force(eps):
    covers = [[0, 1]] * 4 + [[0]] * 3 + [[1, 2]] * 2 + [[2]] * 1 + [[]] * 2
    fit = fit_outcome_probabilities(covers, 3, eps, max_iter=100000, tol=1e-15)
    torch.testing.assert_close(
        torch.tensor(_ll(covers, fit.probabilities, fit.noise, eps)),
        torch.tensor(fit.log_likelihood),
    )
    step = 0.01
    grid = [i * step for i in range(round(1 / step) + 1)]
    best, arg = -math.inf, None
    for p0, p1, p2 in itertools.product(grid, repeat=3):
        q = 1.0 - p0 - p1 - p2
        if q < -1e-9:
            continue
        ll = _ll(covers, (p0, p1, p2), max(q, 0.0), eps)
        if ll > best:
            best, arg = ll, (p0, p1, p2, max(q, 0.0))
    assert fit.log_likelihood >= best - 1e-9  # at least as good as any grid point
    torch.testing.assert_close(
        torch.tensor([*fit.probabilities, fit.noise], dtype=torch.float64),
        torch.tensor(arg, dtype=torch.float64),
        atol=2 * step,
        rtol=0,
    )
    torch.testing.assert_close(
        torch.tensor(sum(fit.probabilities) + fit.noise, dtype=torch.float64),
        torch.tensor(1.0, dtype=torch.float64),
    )


def test_fitted_default_rule():
    data = [(["p(a)"], "act(a)", ["p(a)"])] * 9 + [(["p(a)"], "act(a)", ["q(a)"])]
    rs = learn_rules(data, p_min=1e-9, operators=[])
    d = rs.defaults["act"]
    torch.testing.assert_close(
        torch.tensor([*d.probabilities, d.noise]), torch.tensor([0.9, 0.1]), atol=1e-6, rtol=0
    )


# --------------------------------------------------------------------------------------------
# Coverage used by the learner equals NIDRule.substitution


def test_fast_coverage_matches_rule_semantics():
    rng = random.Random(0)
    lits = [
        "on(X,Y)",
        "-on(X,Y)",
        "inhand(Y)",
        "-inhand(Z)",
        "ball(X)",
        "-ball(Y)",
        "on(Y,Z)",
        "-on(Z,X)",
        "table(Z)",
        "block(Y)",
    ]
    for _ in range(300):
        ctx = tuple(sorted(parse_literal(x) for x in rng.sample(lits, rng.randint(1, 4))))
        try:
            rule = parse_rule(f"a(X): {', '.join(map(str, ctx))} -> 1: no change")
        except RelationalError:
            continue
        s, _ = random_pair(rng)
        x = rng.choice(sorted({o for atom in s for o in atom.args}))
        t = Transition(s, Atom("a", (x,)), s)
        got = _unique_substitution(_compile(ctx, ("X",)), _Example(t, ("X",)))
        assert got == rule.substitution(s, t.action), (ctx, sorted(map(str, s)), x)


# --------------------------------------------------------------------------------------------
# Search operators, one at a time


def _pq_data(n=40, seed=0, extra=()):
    """act(X): p(X) -> q(X); otherwise nothing. ``extra`` predicates are random."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        state = set()
        for o in ["a", "b", "c"]:
            if rng.random() < 0.5:
                state.add(f"p({o})")
            for e in extra:
                if rng.random() < 0.5:
                    state.add(f"{e}({o})")
        x = rng.choice("abc")
        nxt = state | {f"q({x})"} if f"p({x})" in state else state
        out.append((sorted(state), f"act({x})", sorted(nxt)))
    return out


def _only(rs, action="act"):
    rules = [r for r in rs.rules if r.action.predicate == action]
    assert len(rules) == 1, rs.text()
    return rules[0]


def _ctx(*lits):
    return tuple(sorted(parse_literal(x) for x in lits))


def test_explain_examples_builds_a_rule_from_an_example():
    data = [parse_transition(t) for t in _pq_data(extra=("r",))]
    rs = learn_rules(data, operators=["explain_examples"])
    r = _only(rs)
    assert parse_literal("p(X)") in r.context
    assert r.outcomes == ((parse_literal("q(X)"),),)
    torch.testing.assert_close(torch.tensor(r.probabilities), torch.tensor([1.0]))
    assert rs.log_likelihood(data) > RuleSet().log_likelihood(data)


def test_drop_context_literals_generalises():
    data = _pq_data(extra=("r",))
    start = [parse_rule("act(X): p(X), r(X) -> 1: q(X)")]
    r = _only(learn_rules(data, operators=["drop_context_literals"], initial=start))
    assert r.context == _ctx("p(X)")


def test_add_literals_specialises():
    data = _pq_data()
    start = [parse_rule("act(X): true -> 1: q(X)")]
    r = _only(learn_rules(data, operators=["add_literals"], initial=start))
    assert r.context == _ctx("p(X)")
    assert r.outcomes == ((parse_literal("q(X)"),),)


def test_drop_rules_removes_a_useless_rule():
    data = [(s, a, s) for s, a, _ in _pq_data(extra=("r",))]  # the action does nothing
    start = [parse_rule("act(X): r(X) -> 1: no change")]
    assert learn_rules(data, operators=[], initial=start).rules  # kept without the operator
    rs = learn_rules(data, operators=["drop_rules"], initial=start)
    assert rs.rules == []


def test_split_on_literals_makes_two_rules():
    data = []
    for s, a, s2 in _pq_data():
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


def _stack_data(n=30, seed=0):
    """act(X) takes X off whatever it is on (a deictic reference)."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        objs = ["a", "b", "c", "d"]
        rng.shuffle(objs)
        state = {f"on({objs[0]},{objs[1]})", f"on({objs[2]},{objs[3]})"}
        x = objs[rng.choice([0, 2])]
        nxt = {s for s in state if not s.startswith(f"on({x},")}
        out.append((sorted(state), f"act({x})", sorted(nxt)))
    return out


def test_add_references_binds_a_deictic_variable():
    data = _stack_data()
    start = [parse_rule("act(X): true -> 1: noise")]
    r = _only(learn_rules(data, operators=["add_references"], initial=start))
    assert len(r.references) == 1
    v = r.references[0]
    assert r.context == _ctx(f"on(X,{v})")
    assert r.outcomes == ((parse_literal(f"-on(X,{v})"),),)


def test_drop_references_removes_a_needless_reference():
    data = _pq_data(extra=("r",))
    start = [parse_rule("act(X): p(X), r(Y) -> 1: q(X)")]  # r(Y): exactly one r-object
    r = _only(learn_rules(data, operators=["drop_references"], initial=start))
    assert r.context == _ctx("p(X)")
    assert r.references == ()


# --------------------------------------------------------------------------------------------
# Bad input and unseen situations


def test_unknown_predicate_with_signature_names_the_transition():
    data = [(["on(a,b)"], "grab(a)", ["inhand(a)"]), (["box(a)"], "grab(a)", [])]
    sig = Signature({"on": 2, "inhand": 1}, {"grab": 1})
    with pytest.raises(RelationalError, match=r"transition 1, state: unknown predicate 'box'"):
        learn_rules(data, signature=sig)
    with pytest.raises(RelationalError, match=r"transition 0, action: unknown action 'grab'"):
        learn_rules(data[:1], signature=Signature({"on": 2, "inhand": 1}, {"drop": 1}))


def test_arity_mismatch_names_the_transition():
    data = [(["on(a,b)"], "grab(a)", []), ([], "grab(a)", []), ([], "grab(a)", ["on(a)"])]
    with pytest.raises(RelationalError, match=r"transition 2, next_state: on\(a\) has 1"):
        learn_rules(data)
    with pytest.raises(RelationalError, match="transition 1, state"):
        learn_rules([([], "grab(a)", []), (["on(a,"], "grab(a)", [])])


def test_empty_and_bad_options():
    with pytest.raises(ValueError, match="no transitions"):
        learn_rules([])
    with pytest.raises(ValueError, match="unknown operators"):
        learn_rules(_pq_data(), operators=["explain"])
    with pytest.raises(ValueError, match="alpha"):
        learn_rules(_pq_data(), alpha=-1)


def test_no_rule_applies_gives_the_default():
    rs = learn_rules(_pq_data(), signature=Signature({"p": 1, "q": 1}, {"act": 1, "other": 2}))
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
