"""Fast coverage equals NIDRule.substitution (torchsym.relational.rule_learning.coverage)."""

import random

from tests.torchsym.relational.benchmark import benchmark
from torchsym.relational import Atom, RelationalError, Transition, parse_literal, parse_rule
from torchsym.relational.rule_learning.coverage import (
    Coverage,
    Example,
    bits,
    canon,
    compile_context,
    unique_substitution,
)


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
        s, _ = benchmark().random_pair(rng)
        x = rng.choice(sorted({o for atom in s for o in atom.args}))
        t = Transition(s, Atom("a", (x,)), s)
        got = unique_substitution(compile_context(ctx, ("X",)), Example(t, ("X",)))
        assert got == rule.substitution(s, t.action), (ctx, sorted(map(str, s)), x)


def test_coverage_masks_and_assignment():
    a, b, c = (Atom("act", (x,)) for x in "abc")
    pb, rb = Atom("p", ("b",)), Atom("r", ("b",))
    data = [
        Transition(frozenset({Atom("p", ("a",))}), a, frozenset()),
        Transition(frozenset({pb, rb}), b, frozenset({pb})),
        Transition(frozenset(), c, frozenset()),
    ]
    cov = Coverage(data, ("X",))
    p, r = canon([parse_literal("p(X)")]), canon([parse_literal("r(X)")])
    assert bits(cov.mask(p)) == [0, 1]
    assert bits(cov.mask(r)) == [1]
    assert cov.same_mask == 0b100 and cov.full == 0b111
    owns, default = cov.assignment([p, r])
    assert owns == [0b001, 0]  # example 1 is covered twice: the default explains it
    assert default == 0b110
    assert cov.covered(p, 0b011) == [(0, {"X": "a"}), (1, {"X": "b"})]
