"""Learning NID rules from experience (Pasula, Zettlemoyer & Kaelbling, JAIR 2007).

:func:`learn_rules` runs Pasula et al.'s greedy search over rule sets, separately for every
action predicate (the score decomposes over actions). It starts from the default rule set, in
which every example is explained by its action's default rule ("no change" or noise), and
repeatedly applies the search operator whose resulting rule set scores best:

``explain_examples``
    Builds a rule from an example that the default rule explains: the action's arguments become
    variables, every changed object that is not an argument gets a deictic reference (a context
    literal that picks it out uniquely), the context is completed with every literal over the
    bound variables (and "nothing has p" literals such as ``-inhand(V)``) that holds in the
    example, then literals are dropped one by one while the score does not decrease.
``drop_context_literals``
    Drops one literal from a rule's context (generalises).
``add_literals``
    Adds one literal over the rule's variables, or a universally quantified negation such as
    ``-inhand(V)`` (specialises).
``drop_rules``
    Removes a rule (its examples go to the default rule).
``split_on_literals``
    Replaces a rule by two, one with a literal and one with its negation in the context.
``add_references``
    Adds a deictic reference: a positive literal with a new variable (``on(X,Y)``).
``drop_references``
    Removes a deictic reference and every literal that mentions it.

A new or changed rule replaces every rule that covers one of the same examples, so that each
example is covered by at most one rule. For every candidate rule set each example is assigned
to its unique covering rule (else to the default rule); each rule's outcomes are learned from its
examples (the distinct change sets expressible with the rule's bound variables; changes that
involve other objects can only be noise), then outcomes are greedily dropped or merged while
that improves the penalised score, and the probabilities are fitted by maximum likelihood under
the simplex constraint (:func:`fit_outcome_probabilities`). The score is

    ``sum of log P(s' | s, a) - alpha * sum of rule complexities``

where the noise outcome gives ``p_min`` to the observed next state and a rule's complexity is
its number of context and outcome literals (:attr:`~torchsym.relational.rules.NIDRule.complexity`).

Example:
    >>> data = [(["p(a)"], "act(a)", ["p(a)", "q(a)"]), (["p(b)"], "act(b)", ["p(b)", "q(b)"]),
    ...         ([], "act(a)", []), ([], "act(b)", [])] * 5
    >>> print(learn_rules(data).text().strip())
    act(X): p(X) -> 1: q(X)
    <BLANKLINE>
    act(X) [default]: true -> 1: no change
"""

from __future__ import annotations

import itertools
import logging
import math
import random
import time
from collections.abc import Iterable, Mapping, Sequence
from typing import NamedTuple

from torchsym.relational.atoms import (
    Atom,
    Literal,
    Signature,
    State,
    Transition,
    is_variable,
    parse_transition,
)
from torchsym.relational.rules import P_MIN, NIDRule, RuleSet, default_rule

__all__ = [
    "OPERATORS",
    "OutcomeFit",
    "fit_outcome_probabilities",
    "learn_rules",
    "next_state_tv",
    "rule_set_score",
]

logger = logging.getLogger(__name__)

OPERATORS = (
    "explain_examples",
    "drop_context_literals",
    "add_literals",
    "drop_rules",
    "split_on_literals",
    "add_references",
    "drop_references",
)
"""The search operators of :func:`learn_rules`, in the order their candidates are generated."""

_ACTION_VARS = ("X", "Y", "Z", "W")
_FRESH = ("Y", "Z", "U", "V", "W", "T", "S", "R", "Q")
_EPS = 1e-9

Outcome = tuple[Literal, ...]
Context = tuple[Literal, ...]


class OutcomeFit(NamedTuple):
    """Maximum-likelihood outcome probabilities of one rule.

    Attributes:
        probabilities: One per outcome, ``>= 0``.
        noise: The noise probability; ``sum(probabilities) + noise == 1``.
        log_likelihood: ``sum_i log(sum_{o covers i} p_o + noise * p_min)``.
    """

    probabilities: tuple[float, ...]
    noise: float
    log_likelihood: float


def fit_outcome_probabilities(
    covers: Sequence[Iterable[int]],
    n_outcomes: int,
    p_min: float = P_MIN,
    *,
    max_iter: int = 5000,
    tol: float = 1e-12,
) -> OutcomeFit:
    """Fit outcome and noise probabilities of a rule by maximum likelihood on the simplex.

    Example ``i`` has likelihood ``sum_{o in covers[i]} p_o + noise * p_min``; the log-likelihood
    is concave in ``(p, noise)``, so the fixed point of EM on this mixture (responsibilities over
    the covering outcomes and the noise outcome) is the global maximum. When every example is
    covered by at most one outcome the maximum has the closed form
    ``noise = n_0 / (N (1 - K p_min))``, ``p_o = n_o / N - noise * p_min`` (``n_0`` examples
    covered by no outcome, ``K`` outcomes that cover some example), used directly.

    Args:
        covers: Per example, the indices of the outcomes that produce its next state.
        n_outcomes: Number of outcomes ``K``.
        p_min: Probability the noise outcome gives to the observed next state.
        max_iter: EM iterations at most.
        tol: Stop when the log-likelihood improves by less than ``tol * N``.

    Returns:
        The fitted probabilities (outcomes that cover nothing get 0) and the log-likelihood.

    Example:
        >>> fit = fit_outcome_probabilities([[0], [0], [1], [0]], 2)
        >>> [round(p, 3) for p in fit.probabilities], fit.noise
        ([0.75, 0.25], 0.0)
    """
    counts: dict[tuple[int, ...], int] = {}
    for c in covers:
        pat = tuple(sorted(set(c)))
        if pat and (pat[0] < 0 or pat[-1] >= n_outcomes):
            raise ValueError(f"fit_outcome_probabilities: outcome index out of range in {pat}")
        counts[pat] = counts.get(pat, 0) + 1
    return _fit_patterns(counts, n_outcomes, p_min, max_iter, tol)


def _log(x: float) -> float:
    return math.log(x) if x > 1e-300 else math.log(1e-300)


def _fit_patterns(
    counts: Mapping[tuple[int, ...], int],
    k: int,
    eps: float,
    max_iter: int = 5000,
    tol: float = 1e-12,
) -> OutcomeFit:
    n = sum(counts.values())
    if n == 0:
        return OutcomeFit((0.0,) * k, 1.0, 0.0)
    items = sorted(counts.items())
    if all(len(p) <= 1 for p, _ in items):
        n_o = [0] * k
        for p, c in items:
            if p:
                n_o[p[0]] += c
        n0 = counts.get((), 0)
        used = sum(1 for x in n_o if x > 0)
        if used * eps < 1.0:
            q = n0 / (n * (1.0 - used * eps))
            ps = [x / n - q * eps if x > 0 else 0.0 for x in n_o]
            if q <= 1.0 and all(p >= 0.0 for p in ps):
                ll = sum(x * _log(x / n) for x in n_o if x > 0)
                ll += n0 * _log(q * eps) if n0 else 0.0
                return OutcomeFit(tuple(ps), max(0.0, 1.0 - sum(ps)), ll)
    # EM, started from splitting every example evenly over the outcomes that cover it.
    p = [0.0] * k
    q = 0.0
    for pat, c in items:
        if pat:
            for o in pat:
                p[o] += c / len(pat)
        else:
            q += c
    q = max(q, 1e-3 * n)
    z = sum(p) + q
    p = [x / z for x in p]
    q /= z
    prev = -math.inf
    for _ in range(max_iter):
        r = [0.0] * k
        rq = 0.0
        ll = 0.0
        for pat, c in items:
            lik = sum(p[o] for o in pat) + q * eps
            ll += c * _log(lik)
            f = c / lik if lik > 0.0 else 0.0
            for o in pat:
                r[o] += f * p[o]
            rq += f * q * eps
        p = [x / n for x in r]
        q = rq / n
        if ll - prev < tol * n:
            break
        prev = ll
    ll = sum(c * _log(sum(p[o] for o in pat) + q * eps) for pat, c in items)
    return OutcomeFit(tuple(p), max(0.0, 1.0 - sum(p)), ll)


def rule_set_score(
    rules: RuleSet, transitions: Iterable[Transition], *, alpha: float = 0.5
) -> float:
    """Pasula's score: log-likelihood minus ``alpha`` times the total rule complexity.

    Args:
        rules: A rule set (its ``p_min`` is used for the noise outcome).
        transitions: Parsed transitions.
        alpha: Penalty per context or outcome literal of a non-default rule.

    Returns:
        The score (higher is better).
    """
    return rules.log_likelihood(transitions) - alpha * sum(r.complexity for r in rules.rules)


def next_state_tv(
    reference: Mapping[State | None, float], other: Mapping[State | None, float]
) -> float:
    """Total variation between two next-state distributions, with the noise mass pooled.

    The distributions are those of :meth:`~torchsym.relational.rules.RuleSet.distribution`
    (``None`` is the noise outcome). The noise outcome is not a distribution over states, so both
    are compared on the partition {each explicit next state of ``reference``} + {everything
    else}: ``other``'s noise and its explicit states that ``reference`` does not predict
    explicitly fall in the "everything else" bucket, like ``reference``'s noise.

    Args:
        reference: E.g. the true dynamics.
        other: E.g. the learned rules.

    Returns:
        The total variation in ``[0, 1]``.

    Example:
        >>> s, s2 = frozenset(), frozenset({Atom("q", ("a",))})
        >>> round(next_state_tv({s2: 0.8, None: 0.2}, {s2: 0.7, s: 0.1, None: 0.2}), 6)
        0.1
    """
    support = [s for s in reference if s is not None]
    tv = sum(abs(reference[s] - other.get(s, 0.0)) for s in support)
    rest_ref = 1.0 - sum(reference[s] for s in support)
    rest_other = 1.0 - sum(other.get(s, 0.0) for s in support)
    return 0.5 * (tv + abs(rest_ref - rest_other))


# --------------------------------------------------------------------------------------------
# Internals


class _Example:
    """One transition of an action, with the indices the search needs."""

    __slots__ = ("by_pred", "dminus", "dplus", "next_state", "same", "sigma0", "state")

    def __init__(self, t: Transition, action_vars: Sequence[str]) -> None:
        self.state = t.state
        self.next_state = t.next_state
        self.dplus = t.next_state - t.state
        self.dminus = t.state - t.next_state
        self.same = not self.dplus and not self.dminus
        by_pred: dict[str, list[tuple[str, ...]]] = {}
        for a in sorted(t.state):
            by_pred.setdefault(a.predicate, []).append(a.args)
        self.by_pred = by_pred
        args = t.action.args
        self.sigma0 = (
            dict(zip(action_vars, args, strict=True)) if len(set(args)) == len(args) else None
        )


def _compile(ctx: Context, action_vars: Sequence[str]):
    """Split a context into positive literals (ordered for matching) and negated literals."""
    bound = set(action_vars)
    pos = [lit for lit in ctx if lit.positive]
    ordered = []
    while pos:
        # Literals with the fewest unbound variables first.
        pos.sort(key=lambda lit: sum(1 for a in set(lit.atom.args) if a not in bound))
        lit = pos.pop(0)
        ordered.append(lit.atom)
        bound.update(lit.atom.args)
    ground_neg = [lit.atom for lit in ctx if not lit.positive and set(lit.atom.args) <= bound]
    universal = [lit.atom for lit in ctx if not lit.positive and not set(lit.atom.args) <= bound]
    return ordered, ground_neg, universal


def _negatives_hold(ground_neg, universal, sigma, ex: _Example) -> bool:
    state = ex.state
    for atom in ground_neg:
        if atom.substitute(sigma) in state:
            return False
    if universal:
        used = set(sigma.values())
        for atom in universal:
            for args in ex.by_pred.get(atom.predicate, ()):
                free: dict[str, str] = {}
                ok = True
                for v, a in zip(atom.args, args, strict=True):
                    b = sigma.get(v)
                    if b is not None:
                        if b != a:
                            ok = False
                            break
                    else:
                        f = free.get(v)
                        if f is None:
                            if a in used or a in free.values():
                                ok = False
                                break
                            free[v] = a
                        elif f != a:
                            ok = False
                            break
                if ok:
                    return False
    return True


def _unique_substitution(compiled, ex: _Example) -> dict[str, str] | None:
    """The unique substitution of a compiled context in an example (as NIDRule.substitution)."""
    if ex.sigma0 is None:
        return None
    pos, ground_neg, universal = compiled
    found: list[dict[str, str]] = []
    sigma = dict(ex.sigma0)
    used = set(sigma.values())

    def rec(i: int) -> None:
        if len(found) > 1:
            return
        if i == len(pos):
            if _negatives_hold(ground_neg, universal, sigma, ex):
                found.append(dict(sigma))
            return
        atom = pos[i]
        for args in ex.by_pred.get(atom.predicate, ()):
            new: list[str] = []
            ok = True
            for v, a in zip(atom.args, args, strict=True):
                if not is_variable(v):
                    if v != a:
                        ok = False
                        break
                    continue
                b = sigma.get(v)
                if b is None:
                    if a in used:
                        ok = False
                        break
                    sigma[v] = a
                    used.add(a)
                    new.append(v)
                elif b != a:
                    ok = False
                    break
            if ok:
                rec(i + 1)
            for v in new:
                used.discard(sigma.pop(v))
            if len(found) > 1:
                return

    rec(0)
    return found[0] if len(found) == 1 else None


def _references(ctx: Context, action_vars: Sequence[str]) -> list[str]:
    seen: dict[str, None] = {}
    for lit in ctx:
        if lit.positive:
            for v in lit.atom.args:
                if is_variable(v) and v not in action_vars:
                    seen.setdefault(v, None)
    return list(seen)


def _fresh(ctx: Context, action_vars: Sequence[str]) -> str:
    used = set(action_vars) | {a for lit in ctx for a in lit.atom.args}
    for v in _FRESH:
        if v not in used:
            return v
    i = 1
    while f"V{i}" in used:
        i += 1
    return f"V{i}"


def _canon(lits: Iterable[Literal]) -> Context:
    return tuple(sorted(set(lits)))


def _bits(mask: int) -> list[int]:
    out = []
    i = 0
    while mask:
        if mask & 1:
            out.append(i)
        mask >>= 1
        i += 1
    return out


def _contradictory(o: Outcome) -> bool:
    pos = {lit.atom for lit in o if lit.positive}
    return any(not lit.positive and lit.atom in pos for lit in o)


class _Fit(NamedTuple):
    outcomes: tuple[Outcome, ...]
    probabilities: tuple[float, ...]
    noise: float
    score: float  # log-likelihood - alpha * complexity (context + outcomes)


class _ActionLearner:
    """Greedy search over the rules of one action predicate."""

    def __init__(
        self,
        name: str,
        arity: int,
        transitions: Sequence[Transition],
        predicates: Mapping[str, int],
        *,
        alpha: float,
        p_min: float,
        rng: random.Random,
        max_steps: int,
        explain_limit: int,
        min_coverage: int,
        operators: Sequence[str],
    ) -> None:
        self.avars = (
            _ACTION_VARS[:arity]
            if arity <= len(_ACTION_VARS)
            else tuple(f"X{i}" for i in range(1, arity + 1))
        )
        self.action = Atom(name, self.avars)
        self.examples = [_Example(t, self.avars) for t in transitions]
        self.n = len(self.examples)
        self.full = (1 << self.n) - 1
        self.same_mask = sum(1 << i for i, e in enumerate(self.examples) if e.same)
        self.predicates = sorted(predicates.items())
        self.alpha = alpha
        self.p_min = p_min
        self.rng = rng
        self.max_steps = max_steps
        self.explain_limit = explain_limit
        self.min_coverage = max(1, min_coverage)
        self.operators = tuple(operators)
        self._cov: dict[Context, tuple[int, list[dict[str, str] | None]]] = {}
        self._fits: dict[tuple[Context, int], _Fit] = {}
        self._defaults: dict[int, OutcomeFit] = {}
        self.evaluations = 0

    # -- coverage and fitting ------------------------------------------------------------------

    def coverage(self, ctx: Context) -> tuple[int, list[dict[str, str] | None]]:
        """Bit mask of the covered examples and the unique substitution per example."""
        hit = self._cov.get(ctx)
        if hit is None:
            compiled = _compile(ctx, self.avars)
            subs = [_unique_substitution(compiled, e) for e in self.examples]
            mask = sum(1 << i for i, s in enumerate(subs) if s is not None)
            hit = self._cov[ctx] = (mask, subs)
        return hit

    def mask(self, ctx: Context) -> int:
        return self.coverage(ctx)[0]

    def fit_default(self, mask: int) -> OutcomeFit:
        hit = self._defaults.get(mask)
        if hit is None:
            same = (mask & self.same_mask).bit_count()
            other = mask.bit_count() - same
            counts = {k: c for k, c in (((0,), same), ((), other)) if c}
            hit = self._defaults[mask] = _fit_patterns(counts, 1, self.p_min)
        return hit

    def fit_rule(self, ctx: Context, mask: int) -> _Fit:
        """Learn the outcomes of a rule from the examples in ``mask``."""
        key = (ctx, mask)
        hit = self._fits.get(key)
        if hit is not None:
            return hit
        subs = self.coverage(ctx)[1]
        idx = _bits(mask)
        exs = [self.examples[i] for i in idx]
        sigmas = [subs[i] for i in idx]
        changes: set[Outcome] = set()
        for e, s in zip(exs, sigmas, strict=True):
            assert s is not None
            inv = {o: v for v, o in s.items()}
            lits = []
            for atoms, positive in ((e.dplus, True), (e.dminus, False)):
                for a in atoms:
                    if not all(x in inv for x in a.args):
                        break
                    lits.append(Literal(a.substitute(inv), positive))
                else:
                    continue
                break
            else:
                changes.add(tuple(sorted(lits)))
        cur = [(o, self._outcome_cover(o, exs, sigmas)) for o in sorted(changes)]
        base = -self.alpha * len(ctx)
        best = self._score_outcomes(cur, len(exs), base)
        while True:
            cands = []
            for k in range(len(cur)):
                cands.append(cur[:k] + cur[k + 1 :])
            for a, b in itertools.combinations(range(len(cur)), 2):
                union = tuple(sorted(set(cur[a][0]) | set(cur[b][0])))
                if _contradictory(union):
                    continue
                rest = [c for k, c in enumerate(cur) if k not in (a, b) and c[0] != union]
                cands.append([*rest, (union, self._outcome_cover(union, exs, sigmas))])
            top = None
            for c in cands:
                s = self._score_outcomes(c, len(exs), base)
                if s[0] > best[0] + _EPS:
                    top, best = c, s
            if top is None:
                break
            cur = sorted(top)
        score, fit = best
        outs, probs = [], []
        noise = fit.noise
        for (o, _), p in zip(cur, fit.probabilities, strict=True):
            if p > 1e-12:
                outs.append(o)
                probs.append(p)
            else:
                noise += p
        res = self._fits[key] = _Fit(tuple(outs), tuple(probs), noise, score)
        return res

    @staticmethod
    def _outcome_cover(o: Outcome, exs: Sequence[_Example], sigmas) -> frozenset[int]:
        """Positions of the examples whose next state the outcome produces."""
        out = []
        for j, (e, s) in enumerate(zip(exs, sigmas, strict=True)):
            add = set()
            rem = set()
            for lit in o:
                (add if lit.positive else rem).add(lit.atom.substitute(s))
            nxt = e.next_state
            if (
                e.dplus <= add
                and e.dminus <= rem
                and all(a in nxt for a in add)
                and not any(a in nxt for a in rem)
            ):
                out.append(j)
        return frozenset(out)

    def _score_outcomes(self, cur, n: int, base: float) -> tuple[float, OutcomeFit]:
        pats: dict[tuple[int, ...], int] = {}
        members = [[k for k, (_, cov) in enumerate(cur) if j in cov] for j in range(n)]
        for m in members:
            t = tuple(m)
            pats[t] = pats.get(t, 0) + 1
        fit = _fit_patterns(pats, len(cur), self.p_min, max_iter=500, tol=1e-10)
        penalty = self.alpha * sum(len(o) for o, _ in cur)
        return fit.log_likelihood - penalty + base, fit

    def score(self, rules: tuple[Context, ...]) -> float:
        """The penalised score of the action's examples under a candidate rule set."""
        self.evaluations += 1
        masks = [self.mask(c) for c in rules]
        seen = multi = 0
        for m in masks:
            multi |= seen & m
            seen |= m
        total = 0.0
        for c, m in zip(rules, masks, strict=True):
            own = m & ~multi
            if own.bit_count() < self.min_coverage:
                return -math.inf
            total += self.fit_rule(c, own).score
        total += self.fit_default(self.full & ~(seen & ~multi)).log_likelihood
        return total

    def assignment(self, rules: tuple[Context, ...]) -> tuple[list[int], int]:
        masks = [self.mask(c) for c in rules]
        seen = multi = 0
        for m in masks:
            multi |= seen & m
            seen |= m
        return [m & ~multi for m in masks], self.full & ~(seen & ~multi)

    # -- operators -----------------------------------------------------------------------------

    def insert(
        self, rules: tuple[Context, ...], drop: int | None, new: Sequence[Context]
    ) -> tuple[Context, ...] | None:
        """Replace rule ``drop`` by ``new``; rules overlapping a new rule are removed."""
        new = [c for c in dict.fromkeys(new) if self.mask(c)]
        union = 0
        for c in new:
            union |= self.mask(c)
        keep = [
            c
            for k, c in enumerate(rules)
            if k != drop and not (self.mask(c) & union) and c not in new
        ]
        out = tuple(sorted(keep + new))
        return out

    def literals(self, ctx: Context) -> tuple[list[Atom], list[Atom], list[Atom]]:
        """Atoms over the bound variables, with one fresh variable and bound ones."""
        bound = list(self.avars) + _references(ctx, self.avars)
        fresh = _fresh(ctx, self.avars)
        over, with_fresh = [], []
        for p, k in self.predicates:
            for args in itertools.permutations(bound, k):
                over.append(Atom(p, args))
            for pos in range(k):
                for rest in itertools.permutations(bound, k - 1):
                    args = (*rest[:pos], fresh, *rest[pos:])
                    with_fresh.append(Atom(p, args))
        return over, with_fresh, [Atom(p, ()) for p, k in self.predicates if k == 0]

    def candidates(self, rules: tuple[Context, ...]) -> list[tuple[str, tuple[Context, ...]]]:
        out: list[tuple[str, tuple[Context, ...] | None]] = []
        ops = self.operators
        if "explain_examples" in ops:
            for ctx in self.explain(rules):
                out.append(("explain_examples", self.insert(rules, None, [ctx])))
        for k, ctx in enumerate(rules):
            have = {lit.atom for lit in ctx}
            over, with_fresh, _ = self.literals(ctx)
            if "drop_context_literals" in ops:
                for lit in ctx:
                    new = tuple(x for x in ctx if x != lit)
                    out.append(("drop_context_literals", self.insert(rules, k, [new])))
            if "add_literals" in ops:
                for atom in over:
                    if atom in have:
                        continue
                    for positive in (True, False):
                        new = _canon((*ctx, Literal(atom, positive)))
                        out.append(("add_literals", self.insert(rules, k, [new])))
                for atom in with_fresh:
                    new = _canon((*ctx, Literal(atom, False)))
                    out.append(("add_literals", self.insert(rules, k, [new])))
            if "drop_rules" in ops:
                out.append(("drop_rules", rules[:k] + rules[k + 1 :]))
            if "split_on_literals" in ops:
                for atom in over:
                    if atom in have:
                        continue
                    a = _canon((*ctx, Literal(atom, True)))
                    b = _canon((*ctx, Literal(atom, False)))
                    out.append(("split_on_literals", self.insert(rules, k, [a, b])))
            if "add_references" in ops:
                for atom in with_fresh:
                    new = _canon((*ctx, Literal(atom, True)))
                    out.append(("add_references", self.insert(rules, k, [new])))
            if "drop_references" in ops:
                for ref in _references(ctx, self.avars):
                    new = tuple(x for x in ctx if ref not in x.atom.args)
                    out.append(("drop_references", self.insert(rules, k, [new])))
        seen: set[tuple[Context, ...]] = {rules}
        res = []
        for op, r in out:
            if r is None or r in seen:
                continue
            seen.add(r)
            res.append((op, r))
        return res

    def explain(self, rules: tuple[Context, ...]) -> list[Context]:
        """ExplainExamples: one trimmed rule per representative default-covered example."""
        _, default = self.assignment(rules)
        groups: dict[str, list[int]] = {}
        for i in _bits(default):
            e = self.examples[i]
            if e.sigma0 is None or e.same:
                continue
            inv = {o: v for v, o in e.sigma0.items()}
            key = " ".join(
                sorted(
                    ("+" if a in e.dplus else "-")
                    + a.predicate
                    + "("
                    + ",".join(inv.get(x, "*") for x in a.args)
                    + ")"
                    for a in e.dplus | e.dminus
                )
            )
            groups.setdefault(key, []).append(i)
        order = sorted(groups.items(), key=lambda kv: (-len(kv[1]), kv[0]))
        out = []
        for _, members in order[: self.explain_limit]:
            i = self.rng.choice(members)
            ctx = self._explain_one(i, rules)
            if ctx is not None:
                out.append(ctx)
        return out

    def _reference_for(
        self, e: _Example, obj: str, inv: Mapping[str, str], refs: Sequence[Literal]
    ) -> tuple[Literal, str] | None:
        """A literal that picks ``obj`` out uniquely given the bound objects ``inv``.

        Among the true atoms of ``obj`` whose other arguments are bound, the one that, across the
        action's examples, most often binds an object that takes part in an expressible change.
        """
        v = _fresh(tuple(refs), self.avars)
        best: tuple[int, Literal] | None = None
        for a in sorted(e.state):
            if obj not in a.args or not all(x == obj or x in inv for x in a.args):
                continue
            lit = Literal(a.substitute({**inv, obj: v}))
            ctx = _canon((*refs, lit))
            sub = _unique_substitution(_compile(ctx, self.avars), e)
            if sub is None or sub.get(v) != obj:
                continue
            mask, subs = self.coverage(ctx)
            n = 0
            for i in _bits(mask):
                s = subs[i]
                assert s is not None
                ex, o, bound = self.examples[i], s[v], set(s.values())
                if any(o in c.args and set(c.args) <= bound for c in ex.dplus | ex.dminus):
                    n += 1
            if best is None or n > best[0]:
                best = (n, lit)
        return None if best is None else (best[1], v)

    def _explain_one(self, i: int, rules: tuple[Context, ...]) -> Context | None:
        e = self.examples[i]
        assert e.sigma0 is not None
        inv = {o: v for v, o in e.sigma0.items()}
        refs: list[Literal] = []
        changed = sorted(e.dplus | e.dminus)
        todo = sorted({x for a in changed for x in a.args} - set(inv))
        progress = True
        while todo and progress:
            # Objects related to bound ones only through other changed objects get a reference
            # in a later pass.
            progress = False
            for obj in list(todo):
                found = self._reference_for(e, obj, inv, refs)
                if found is not None:
                    refs.append(found[0])
                    inv[obj] = found[1]
                    todo.remove(obj)
                    progress = True
        sigma = {v: o for o, v in inv.items()}
        bound = sorted(sigma)
        lits = set(refs)
        fresh = _fresh(tuple(refs), self.avars)
        for p, k in self.predicates:
            for args in itertools.permutations(bound, k):
                atom = Atom(p, args)
                lits.add(Literal(atom, atom.substitute(sigma) in e.state))
            for pos in range(k):
                for rest in itertools.permutations(bound, k - 1):
                    atom = Atom(p, (*rest[:pos], fresh, *rest[pos:]))
                    lit = Literal(atom, False)
                    if _negatives_hold([], [atom], sigma, e):
                        lits.add(lit)
        ctx = _canon(lits)
        if not self.mask(ctx) >> i & 1:
            return None
        best_score = self.score(self.insert(rules, None, [ctx]))
        for lit in ctx:
            cand = tuple(x for x in ctx if x != lit)
            if not self.mask(cand):
                continue
            s = self.score(self.insert(rules, None, [cand]))
            if s >= best_score - _EPS:
                ctx, best_score = cand, s
        return ctx

    # -- search --------------------------------------------------------------------------------

    def search(self, initial: Sequence[Context] = ()) -> tuple[tuple[Context, ...], float]:
        rules: tuple[Context, ...] = tuple(sorted(c for c in set(initial) if self.mask(c)))
        best = self.score(rules)
        logger.debug("%s: initial score %.3f with %d rules", self.action, best, len(rules))
        for step in range(self.max_steps):
            top = None
            for op, cand in self.candidates(rules):
                s = self.score(cand)
                if s > best + 1e-6:
                    top, best = (op, cand), s
            if top is None:
                break
            rules = top[1]
            logger.debug(
                "%s: step %d, %s -> score %.3f, %d rules",
                self.action,
                step,
                top[0],
                best,
                len(rules),
            )
        return rules, best

    def rules(self, contexts: tuple[Context, ...]) -> tuple[list[NIDRule], NIDRule]:
        owns, default = self.assignment(contexts)
        out = []
        for c, m in zip(contexts, owns, strict=True):
            if not m:
                continue
            f = self.fit_rule(c, m)
            out.append(NIDRule(self.action, c, f.outcomes, f.probabilities, f.noise))
        d = self.fit_default(default)
        if default:
            p = d.probabilities[0]
            drule = NIDRule(self.action, (), ((),), (p,), max(0.0, 1.0 - p), default=True)
        else:
            drule = default_rule(self.action)
        return out, drule


def learn_rules(
    transitions: Iterable[
        Transition | tuple[Iterable[str | Atom], str | Atom, Iterable[str | Atom]]
    ],
    *,
    alpha: float = 0.5,
    p_min: float = P_MIN,
    signature: Signature | None = None,
    seed: int = 0,
    max_steps: int = 100,
    explain_limit: int = 4,
    min_coverage: int = 3,
    operators: Iterable[str] = OPERATORS,
    initial: RuleSet | Iterable[NIDRule] = (),
) -> RuleSet:
    """Learn NID rules from transitions by Pasula et al.'s greedy search (module docstring).

    Args:
        transitions: :class:`~torchsym.relational.atoms.Transition` objects or
            ``(state, action, next_state)`` triples of atom strings.
        alpha: Penalty per context or outcome literal in the score.
        p_min: Probability the noise outcome gives to the observed next state (also the learned
            rule set's ``p_min``).
        signature: If given, every transition must use only its predicates, actions and arities;
            otherwise the signature is inferred (an arity clash is an error).
        seed: Seeds the choice of the examples that ExplainExamples explains.
        max_steps: Search steps (accepted operator applications) per action at most.
        explain_limit: ExplainExamples candidates per step (one per group of default-covered
            examples with the same kind of change, largest groups first).
        min_coverage: A rule must be the unique covering rule of at least this many examples
            (otherwise a rule can "explain" a single noisy example at a gain of about
            ``-log(noise * p_min)``, far more than its complexity penalty).
        operators: The search operators to use (a subset of :data:`OPERATORS`).
        initial: Rules to start the search from instead of the default rules (only their
            actions and contexts are used; outcomes are re-learned).

    Returns:
        The learned rules with one fitted default rule per action (actions of the signature
        without examples get :func:`~torchsym.relational.rules.default_rule`).

    Raises:
        ValueError: If there are no transitions or an option is out of range.
        RelationalError: If a transition is malformed or does not fit the signature (the message
            names the transition and its part).
    """
    if alpha < 0.0 or not math.isfinite(alpha):
        raise ValueError(f"learn_rules: alpha must be finite and >= 0, got {alpha}")
    if not 0.0 < p_min < 1.0:
        raise ValueError(f"learn_rules: p_min must be in (0, 1), got {p_min}")
    operators = tuple(operators)
    unknown = sorted(set(operators) - set(OPERATORS))
    if unknown:
        raise ValueError(f"learn_rules: unknown operators {unknown}; known: {list(OPERATORS)}")
    data: list[Transition] = []
    for i, t in enumerate(transitions):
        where = f"transition {i}"
        tr = parse_transition(t, where=where)
        if signature is not None:
            signature.check(tr, where=where)
        data.append(tr)
    if not data:
        raise ValueError("learn_rules: no transitions to learn from")
    sig = signature if signature is not None else Signature.infer(data)
    start_rules = list(initial.rules if isinstance(initial, RuleSet) else initial)
    t0 = time.perf_counter()
    rng = random.Random(seed)
    by_action: dict[str, list[Transition]] = {}
    for t in data:
        by_action.setdefault(t.action.predicate, []).append(t)
    rules: list[NIDRule] = []
    defaults: dict[str, NIDRule] = {}
    for name in sorted(set(sig.actions) | set(by_action)):
        arity = sig.actions.get(name, 0)
        exs = by_action.get(name, [])
        if not exs:
            defaults[name] = default_rule(
                Atom(
                    name,
                    _ACTION_VARS[:arity]
                    if arity <= 4
                    else tuple(f"X{i}" for i in range(1, arity + 1)),
                )
            )
            continue
        learner = _ActionLearner(
            name,
            arity,
            exs,
            sig.predicates,
            alpha=alpha,
            p_min=p_min,
            rng=rng,
            max_steps=max_steps,
            explain_limit=explain_limit,
            min_coverage=min_coverage,
            operators=operators,
        )
        init = [_rename(r, learner.avars) for r in start_rules if r.action.predicate == name]
        contexts, score = learner.search([c for c in init if c is not None])
        learned, default = learner.rules(contexts)
        rules.extend(learned)
        defaults[name] = default
        logger.info(
            "learn_rules: %s: %d examples, %d rules, score %.3f, %d evaluations",
            name,
            len(exs),
            len(learned),
            score,
            learner.evaluations,
        )
    logger.info(
        "learn_rules: %d transitions, %d rules in %.2f s",
        len(data),
        len(rules),
        time.perf_counter() - t0,
    )
    return RuleSet(rules, defaults, p_min=p_min)


def _rename(rule: NIDRule, avars: Sequence[str]) -> Context | None:
    """A rule's context with its action variables renamed to the learner's."""
    if rule.default or rule.action.arity != len(avars):
        return None
    sigma = dict(zip(rule.action.args, avars, strict=True))
    taken = set(avars) | {a for lit in rule.context for a in lit.atom.args}
    for v in sorted({a for lit in rule.context for a in lit.atom.args} - set(sigma)):
        if v in avars:  # another variable of the rule has this name in the learner
            sigma[v] = next(f"V{i}" for i in itertools.count(1) if f"V{i}" not in taken)
            taken.add(sigma[v])
    return _canon(lit.substitute(sigma) for lit in rule.context)
