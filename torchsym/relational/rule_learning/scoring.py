"""The learning score: fitted outcomes, likelihood and complexity penalty (Pasula et al. 2007).

The score of a rule set on transitions is

    ``sum of log P(s' | s, a) - alpha * sum of rule complexities``

where the noise outcome gives ``p_min`` to the observed next state and a rule's complexity is its
number of context and outcome literals (:attr:`~torchsym.relational.rules.NIDRule.complexity`;
:func:`rule_set_score`). While searching, a rule's outcomes are learned from the examples it owns
(:class:`Scorer`): the distinct change sets expressible with the rule's bound variables (changes
that involve other objects can only be noise), greedily dropped or merged while that improves the
penalised score, with probabilities fitted by maximum likelihood on the simplex
(:func:`fit_outcome_probabilities`).

:func:`next_state_tv` compares the next-state distributions of two rule sets (e.g. learned
against true dynamics).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Iterable, Mapping, Sequence

from torchsym.errors import InputDataError
from torchsym.relational.atoms import Atom, Literal, State, Transition
from torchsym.relational.rule_learning.coverage import Context, Coverage, Example
from torchsym.relational.rules import P_MIN, RuleSet

__all__ = [
    "SCORE_TOLERANCE",
    "OutcomeFit",
    "RuleFit",
    "Scorer",
    "fit_outcome_probabilities",
    "fit_pattern_counts",
    "next_state_tv",
    "rule_set_score",
]

SCORE_TOLERANCE = 1e-9
"""Score gains below this are ties (outcome search, ExplainExamples trimming)."""

Outcome = tuple[Literal, ...]


@dataclasses.dataclass(frozen=True, kw_only=True)
class OutcomeFit:
    """Maximum-likelihood outcome probabilities of one rule.

    Attributes:
        probabilities: One per outcome, ``>= 0``.
        noise: The noise probability; ``sum(probabilities) + noise == 1``.
        log_likelihood: ``sum_i log(sum_{o covers i} p_o + noise * p_min)``.
    """

    probabilities: tuple[float, ...]
    noise: float
    log_likelihood: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class RuleFit:
    """The learned outcomes of a rule on the examples it owns.

    Attributes:
        outcomes: The kept outcomes (literal changes over the rule's variables).
        probabilities: One per outcome.
        noise: The noise probability.
        score: Log-likelihood minus ``alpha`` times the complexity (context and outcomes).
    """

    outcomes: tuple[Outcome, ...]
    probabilities: tuple[float, ...]
    noise: float
    score: float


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

    Raises:
        InputDataError: If an outcome index is not in ``[0, n_outcomes)``.

    Example:
        >>> fit = fit_outcome_probabilities([[0], [0], [1], [0]], 2)
        >>> [round(p, 3) for p in fit.probabilities], fit.noise
        ([0.75, 0.25], 0.0)
    """
    counts: dict[tuple[int, ...], int] = {}
    for c in covers:
        pat = tuple(sorted(set(c)))
        if pat and (pat[0] < 0 or pat[-1] >= n_outcomes):
            raise InputDataError(f"fit_outcome_probabilities: outcome index out of range in {pat}")
        counts[pat] = counts.get(pat, 0) + 1
    return fit_pattern_counts(counts, n_outcomes, p_min, max_iter, tol)


def _log(x: float) -> float:
    return math.log(x) if x > 1e-300 else math.log(1e-300)


def fit_pattern_counts(
    counts: Mapping[tuple[int, ...], int],
    k: int,
    eps: float,
    max_iter: int = 5000,
    tol: float = 1e-12,
) -> OutcomeFit:
    """:func:`fit_outcome_probabilities` on counted cover patterns.

    Args:
        counts: Sorted tuple of covering outcomes -> number of examples with that pattern.
        k: Number of outcomes.
        eps: ``p_min``.
        max_iter: EM iterations at most.
        tol: Stop when the log-likelihood improves by less than ``tol * N``.

    Returns:
        The fit (no examples: every outcome 0, noise 1, log-likelihood 0).
    """
    n = sum(counts.values())
    if n == 0:
        return OutcomeFit(probabilities=(0.0,) * k, noise=1.0, log_likelihood=0.0)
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
                return OutcomeFit(
                    probabilities=tuple(ps), noise=max(0.0, 1.0 - sum(ps)), log_likelihood=ll
                )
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
    return OutcomeFit(probabilities=tuple(p), noise=max(0.0, 1.0 - sum(p)), log_likelihood=ll)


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


def _contradictory(o: Outcome) -> bool:
    pos = {lit.atom for lit in o if lit.positive}
    return any(not lit.positive and lit.atom in pos for lit in o)


class Scorer:
    """The penalised score of candidate rule sets of one action, with fitted outcomes.

    Args:
        coverage: The action's examples and the contexts' coverage.
        alpha: Penalty per context or outcome literal.
        p_min: Probability the noise outcome gives to the observed next state.
        min_coverage: A rule must own at least this many examples (else the score is
            ``-inf``).

    Attributes:
        evaluations: How many rule sets :meth:`score` has scored.
    """

    def __init__(
        self, coverage: Coverage, *, alpha: float, p_min: float, min_coverage: int
    ) -> None:
        self.coverage = coverage
        self.alpha = alpha
        self.p_min = p_min
        self.min_coverage = max(1, min_coverage)
        self._fits: dict[tuple[Context, int], RuleFit] = {}
        self._defaults: dict[int, OutcomeFit] = {}
        self.evaluations = 0

    def fit_default(self, mask: int) -> OutcomeFit:
        """The default rule's fit ("no change" and noise) on the examples in ``mask``."""
        hit = self._defaults.get(mask)
        if hit is None:
            same = (mask & self.coverage.same_mask).bit_count()
            other = mask.bit_count() - same
            counts = {k: c for k, c in (((0,), same), ((), other)) if c}
            hit = self._defaults[mask] = fit_pattern_counts(counts, 1, self.p_min)
        return hit

    def fit_rule(self, ctx: Context, mask: int) -> RuleFit:
        """Learn the outcomes of a rule from the examples in ``mask`` (covered by ``ctx``)."""
        key = (ctx, mask)
        hit = self._fits.get(key)
        if hit is not None:
            return hit
        pairs = self.coverage.covered(ctx, mask)
        exs = [self.coverage.examples[i] for i, _ in pairs]
        sigmas = [s for _, s in pairs]
        changes: set[Outcome] = set()
        for e, s in zip(exs, sigmas, strict=True):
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
                if s[0] > best[0] + SCORE_TOLERANCE:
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
        res = self._fits[key] = RuleFit(
            outcomes=tuple(outs), probabilities=tuple(probs), noise=noise, score=score
        )
        return res

    @staticmethod
    def _outcome_cover(
        o: Outcome, exs: Sequence[Example], sigmas: Sequence[Mapping[str, str]]
    ) -> frozenset[int]:
        """Positions of the examples whose next state the outcome produces."""
        out = []
        for j, (e, s) in enumerate(zip(exs, sigmas, strict=True)):
            add: set[Atom] = set()
            rem: set[Atom] = set()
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

    def _score_outcomes(
        self, cur: Sequence[tuple[Outcome, frozenset[int]]], n: int, base: float
    ) -> tuple[float, OutcomeFit]:
        pats: dict[tuple[int, ...], int] = {}
        members = [[k for k, (_, cov) in enumerate(cur) if j in cov] for j in range(n)]
        for m in members:
            t = tuple(m)
            pats[t] = pats.get(t, 0) + 1
        fit = fit_pattern_counts(pats, len(cur), self.p_min, max_iter=500, tol=1e-10)
        penalty = self.alpha * sum(len(o) for o, _ in cur)
        return fit.log_likelihood - penalty + base, fit

    def score(self, rules: Sequence[Context]) -> float:
        """The penalised score of the action's examples under a candidate rule set.

        Args:
            rules: The contexts of the candidate's rules.

        Returns:
            The sum of the rules' fitted scores and the default rule's log-likelihood, or
            ``-inf`` if a rule owns fewer than ``min_coverage`` examples.
        """
        self.evaluations += 1
        owns, default = self.coverage.assignment(rules)
        total = 0.0
        for c, own in zip(rules, owns, strict=True):
            if own.bit_count() < self.min_coverage:
                return -math.inf
            total += self.fit_rule(c, own).score
        total += self.fit_default(default).log_likelihood
        return total
