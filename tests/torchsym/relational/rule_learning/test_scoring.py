"""Outcome probabilities and the score (torchsym.relational.rule_learning.scoring)."""

import itertools
import math

import pytest
import torch

from torchsym.errors import InputDataError
from torchsym.relational import (
    Atom,
    fit_outcome_probabilities,
    learn_rules,
    next_state_tv,
    parse_rules,
    parse_transition,
    rule_set_score,
)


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


def test_fit_rejects_unknown_outcomes():
    with pytest.raises(InputDataError, match="out of range"):
        fit_outcome_probabilities([[0], [2]], 2)


def test_no_examples_is_all_noise():
    fit = fit_outcome_probabilities([], 2)
    assert (fit.probabilities, fit.noise, fit.log_likelihood) == ((0.0, 0.0), 1.0, 0.0)


def test_score_is_likelihood_minus_penalty():
    rules = parse_rules("act(X): p(X) -> 0.5: q(X) | 0.5: noise")
    data = [parse_transition((["p(a)"], "act(a)", ["p(a)", "q(a)"]))] * 3
    ll = rules.log_likelihood(data)
    torch.testing.assert_close(
        torch.tensor(ll, dtype=torch.float64),
        torch.tensor(3 * math.log(0.5 + 0.5 * rules.p_min), dtype=torch.float64),
    )
    torch.testing.assert_close(
        torch.tensor(rule_set_score(rules, data, alpha=0.25), dtype=torch.float64),
        torch.tensor(ll - 0.25 * 2, dtype=torch.float64),
    )


def test_next_state_tv_pools_the_noise():
    s, s2 = frozenset(), frozenset({Atom("q", ("a",))})
    assert next_state_tv({s2: 1.0}, {s2: 1.0}) == 0.0
    assert next_state_tv({s2: 1.0}, {s: 1.0}) == 1.0
    # Noise and unpredicted explicit states fall in one bucket.
    assert next_state_tv({s2: 0.5, None: 0.5}, {s2: 0.5, s: 0.25, None: 0.25}) == 0.0
