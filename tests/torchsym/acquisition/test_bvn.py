"""The bivariate normal CDF and its dependence term against SciPy and the limits."""

import itertools
import math

import numpy as np
import torch
from scipy import stats
from torch.testing import assert_close

from torchsym.acquisition.bvn import (
    RULE_NODES,
    bivariate_normal_cdf,
    bvn_delta,
    gauss_legendre_01,
    hermite_functions,
)

F64 = torch.float64


def test_bivariate_normal_cdf_matches_scipy_on_a_grid():
    hs = [-6.0, -3.0, -1.5, -0.4, 0.0, 0.3, 1.0, 2.5, 5.0]
    rs = [-0.999, -0.99, -0.95, -0.925, -0.8, -0.5, -0.1, 0.0, 0.2, 0.6, 0.9, 0.93, 0.99, 0.999]
    H, K, Rho = (np.array(v) for v in zip(*itertools.product(hs, hs, rs), strict=True))
    ref = np.array(
        [
            stats.multivariate_normal(mean=[0, 0], cov=[[1, r], [r, 1]]).cdf([h, k])
            for h, k, r in zip(H, K, Rho, strict=True)
        ]
    )
    got = bivariate_normal_cdf(torch.tensor(H), torch.tensor(K), torch.tensor(Rho))
    # achieved: max abs error ~4e-16 (scipy's Genz bvn is itself ~1e-15 accurate)
    assert_close(got, torch.tensor(ref), atol=1e-12, rtol=0)


def test_bivariate_normal_cdf_limits():
    h = torch.tensor([0.3, -1.0, 2.0, 0.5, math.inf, -math.inf], dtype=F64)
    k = torch.tensor([-0.2, 0.7, 2.0, 0.5, 0.4, 0.4], dtype=F64)
    n = torch.special.ndtr
    # rho = 1: Phi(min(h, k)); rho = -1: max(0, Phi(h) - Phi(-k)); rho = 0: product
    assert_close(bivariate_normal_cdf(h, k, torch.ones(6, dtype=F64)), n(torch.minimum(h, k)))
    assert_close(bivariate_normal_cdf(h, k, -torch.ones(6, dtype=F64)), (n(h) - n(-k)).clamp(min=0))
    assert_close(bivariate_normal_cdf(h, k, torch.zeros(6, dtype=F64)), n(h) * n(k))


def test_dependence_term_is_the_cdf_minus_the_product_and_odd_in_rho():
    g = torch.Generator().manual_seed(0)
    h, k = torch.randn(2, 500, generator=g, dtype=F64)
    rho = torch.rand(500, generator=g, dtype=F64) * 2 - 1
    n = torch.special.ndtr
    assert_close(
        bvn_delta(h, k, rho), bivariate_normal_cdf(h, k, rho) - n(h) * n(k), atol=1e-15, rtol=0
    )
    # Phi2(h, -k; -rho) = Phi(h) - Phi2(h, k; rho), so delta(h, -k, -rho) = -delta(h, k, rho)
    assert_close(bvn_delta(h, -k, -rho), -bvn_delta(h, k, rho), atol=1e-15, rtol=0)
    assert_close(bvn_delta(h, k, torch.zeros_like(rho)), torch.zeros_like(h), atol=0, rtol=0)


def test_tetrachoric_series_of_hermite_functions_matches_the_quadrature_at_small_rho():
    g = torch.Generator().manual_seed(1)
    h, k = torch.randn(2, 300, generator=g, dtype=F64)
    rho = (torch.rand(300, generator=g, dtype=F64) * 2 - 1) * 0.25
    gh, gk = hermite_functions(h, 20), hermite_functions(k, 20)
    series = sum(rho ** (j + 1) / (j + 1) * gh[j] * gk[j] for j in range(20))
    assert_close(series, bvn_delta(h, k, rho), atol=3e-15, rtol=0)


def test_gauss_legendre_rules_on_the_unit_interval_and_given_rules_are_used():
    for n in RULE_NODES:
        u, w = gauss_legendre_01(n)
        assert u.shape == w.shape == (n,) and u.min() > 0 and u.max() < 1
        assert abs(w.sum() - 1) < 1e-15
        assert abs((w * u ** (2 * n - 1)).sum() - 1 / (2 * n)) < 1e-14  # exact to degree 2n - 1
    rules = {n: tuple(torch.as_tensor(a) for a in gauss_legendre_01(n)) for n in RULE_NODES}
    h = torch.linspace(-2, 2, 9, dtype=F64)
    rho = torch.linspace(-0.99, 0.99, 9, dtype=F64)
    assert_close(
        bivariate_normal_cdf(h, h, rho, rules), bivariate_normal_cdf(h, h, rho), atol=0, rtol=0
    )
