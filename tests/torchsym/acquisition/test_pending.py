"""The criteria given pending labels, against the closed forms and brute-force orthant sums.

The brute force below never uses the bivariate normal CDF or the pending module's conditioning:
it enumerates every sign pattern of ``u = f + eps`` at ``(S, c, r)`` and integrates each
orthant's probability by nested Gauss-Legendre quadrature over all variables but the last
(whose conditional probability is one ``Phi``), each variable's half line split at the
orthant boundary set by the ones before it. Checked itself against scipy's multivariate normal
CDF.
"""

import itertools

import numpy as np
import pytest
import torch
from scipy import stats
from torch.testing import assert_close

from tests.torchsym.classifiers import fitted_classifier
from torchsym.acquisition import GlobalEntropyReduction, LocalEntropy
from torchsym.acquisition import pending as pending_module
from torchsym.acquisition.pending import (
    conditional_scores,
    pending_global_entropy_reduction,
    pending_local_entropy,
    pending_scores,
)
from torchsym.errors import InputDataError
from torchsym.testing import index_inputs, random_indexed_gaussian

F64 = torch.float64
_TAIL = 9.5


def _half(b, bit, n):
    """Nodes and weights (standard normal weight) on ``xi > b`` (bit 1) or ``xi < b``."""
    x, w = np.polynomial.legendre.leggauss(n)
    e = b if bit else -b
    lo, hi = np.maximum(e, -_TAIL), np.sqrt(np.maximum(e, 0) ** 2 + _TAIL**2)
    t = lo[..., None] + (hi - lo)[..., None] * (x + 1) / 2
    ww = (hi - lo)[..., None] * w / 2 * np.exp(-t * t / 2) / np.sqrt(2 * np.pi)
    return (t if bit else -t), ww


def orthant(mu, A, bits, n):
    """P(u_i > 0 where bits_i = 1, < 0 elsewhere) for ``u ~ N(mu, A)``, nested quadrature."""
    L = np.linalg.cholesky(A)
    xis, W = [], np.ones(())
    for j in range(len(mu) - 1):
        acc = mu[j] + sum(L[j, i] * xis[i] for i in range(j)) if j else np.full((), mu[j])
        t, w = _half(-acc / L[j, j], bits[j], n)
        xis = [x[..., None] for x in xis] + [t]
        W = W[..., None] * w
    last = (mu[-1] + sum(L[-1, i] * xis[i] for i in range(len(mu) - 1))) / L[-1, -1]
    return float((W * stats.norm.cdf(last if bits[-1] else -last)).sum())


def orthant_table(mu, C, ids, n):
    """All ``2^len(ids)`` sign-pattern probabilities of the labels at the points ``ids``."""
    m, A = mu[ids], C[np.ix_(ids, ids)] + np.eye(len(ids))
    return {b: orthant(m, A, b, n) for b in itertools.product([0, 1], repeat=len(ids))}


def brute_information(mu, C, S, c, r, n):
    """``sum_s P(s) I(y_c; y_r | y_S = s)`` from the orthant probabilities."""
    P = orthant_table(mu, C, [*S, c, r], n)
    out = 0.0
    for s in itertools.product([0, 1], repeat=len(S)):
        ps = sum(P[(*s, a, b)] for a in (0, 1) for b in (0, 1))
        for a, b in itertools.product([0, 1], repeat=2):
            p = P[(*s, a, b)]
            pa, pb = P[(*s, a, 0)] + P[(*s, a, 1)], P[(*s, 0, b)] + P[(*s, 1, b)]
            out += p * np.log(p * ps / (pa * pb))
    return out


def brute_entropy(mu, C, S, c, n):
    """``H(y_c | y_S)`` from the orthant probabilities."""
    P = orthant_table(mu, C, [*S, c], n)
    out = 0.0
    for s in itertools.product([0, 1], repeat=len(S)):
        ps = P[(*s, 0)] + P[(*s, 1)]
        out -= sum(P[(*s, a)] * np.log(P[(*s, a)] / ps) for a in (0, 1))
    return out


def points(idx):
    return torch.tensor(idx, dtype=F64)[:, None]


@pytest.fixture(scope="module")
def mock():
    return random_indexed_gaussian(14, seed=3)


def test_brute_force_agrees_with_scipy(mock):
    mu, C = mock.mean.numpy(), mock.cov.numpy()
    ids = [0, 1, 9]
    P = orthant_table(mu, C, ids, 80)
    A = C[np.ix_(ids, ids)] + np.eye(3)
    for bits, p in P.items():
        sg = 2 * np.array(bits) - 1.0
        ref = stats.multivariate_normal.cdf(
            np.zeros(3), mean=-sg * mu[ids], cov=A * np.outer(sg, sg), rng=np.random.default_rng(0)
        )
        assert abs(p - ref) < 2e-5
    assert abs(sum(P.values()) - 1) < 1e-13


# --------------------------------------------------------------------------- m = 0
def test_no_pending_point_is_the_closed_form(mock):
    pool, ref = index_inputs(0, 8), index_inputs(8, 14)
    closed = GlobalEntropyReduction(mock, ref)(pool)
    for none in (None, torch.zeros(0, 1, dtype=F64)):
        assert_close(
            pending_global_entropy_reduction(mock, pool, ref, none), closed, atol=1e-12, rtol=0
        )
        assert_close(
            pending_local_entropy(mock, pool, none), LocalEntropy(mock)(pool), atol=1e-12, rtol=0
        )


def test_no_pending_point_on_a_batched_classifier():
    clf = fitted_classifier(R=2, n=6, seed=1, iterations=30)
    g = torch.Generator().manual_seed(0)
    pool = torch.rand(2, 9, 2, generator=g, dtype=F64) * 4 - 2
    ref = torch.rand(7, 2, generator=g, dtype=F64) * 4 - 2
    closed = GlobalEntropyReduction(clf, ref)(pool)
    assert_close(pending_global_entropy_reduction(clf, pool, ref), closed, atol=1e-12, rtol=0)


# --------------------------------------------------------------------------- m = 1
def test_one_pending_point_equals_brute_force(mock):
    mu, C = mock.mean.numpy(), mock.cov.numpy()
    S, cands, refs = [0], [0, 1, 2, 5], [9, 10, 11]
    got = pending_scores(mock, points(cands), points(refs), points(S))
    for i, c in enumerate(cands):
        info = np.mean([brute_information(mu, C, S, c, r, 120) for r in refs])
        assert abs(float(got.information[i]) - info) < 1e-10
        assert abs(float(got.entropy[i]) - brute_entropy(mu, C, S, c, 200)) < 1e-12


def test_one_pending_point_with_steep_slopes():
    # outputscale 30: |d h / d xi| up to about 3.7, the node count grows with it
    model = random_indexed_gaussian(8, seed=5, outputscale=30.0)
    mu, C = model.mean.numpy(), model.cov.numpy()
    got = pending_global_entropy_reduction(model, points([1, 2]), points([5, 6]), points([0]))
    for i, c in enumerate([1, 2]):
        info = np.mean([brute_information(mu, C, [0], c, r, 200) for r in (5, 6)])
        assert abs(float(got[i]) - info) < 1e-10


def test_a_pending_point_lowers_the_value_of_its_neighbours(mock):
    pool, ref = index_inputs(0, 8), index_inputs(8, 14)
    before = GlobalEntropyReduction(mock, ref)(pool)
    after = pending_global_entropy_reduction(mock, pool, ref, points([0]))
    assert after[0] < before[0]  # asking about the same point twice is worth less
    assert (after <= before + 1e-12).sum() >= 6


# --------------------------------------------------------------------------- m >= 2
def test_two_pending_points_by_sobol_within_its_measured_error(mock):
    mu, C = mock.mean.numpy(), mock.cov.numpy()
    S, cands, refs = [0, 5], [1, 3], [9, 11]
    got = pending_scores(mock, points(cands), points(refs), points(S))
    for i, c in enumerate(cands):
        info = np.mean([brute_information(mu, C, S, c, r, 40) for r in refs])
        assert abs(float(got.information[i]) - info) < 5e-3 * info  # measured: up to 2.4e-3
        ent = brute_entropy(mu, C, S, c, 60)
        assert abs(float(got.entropy[i]) - ent) < 5e-3 * ent


def test_sobol_is_fixed_by_its_seed(mock):
    pool, ref, S = index_inputs(0, 6), index_inputs(8, 14), points([0, 5, 7])
    a = pending_global_entropy_reduction(mock, pool, ref, S)
    assert_close(pending_global_entropy_reduction(mock, pool, ref, S), a, atol=0, rtol=0)
    b = pending_global_entropy_reduction(mock, pool, ref, S, seed=1)
    assert not torch.equal(a, b)
    assert_close(a, b, atol=1e-3, rtol=0)


# --------------------------------------------------------------------------- shapes
def test_chunks_do_not_change_the_result(mock, monkeypatch):
    pool, ref = index_inputs(0, 8), index_inputs(8, 14)
    for S in (points([0]), points([0, 5])):
        whole = pending_global_entropy_reduction(mock, pool, ref, S)
        monkeypatch.setattr(pending_module, "_ELEMENTS_PER_CHUNK", 50)
        chunked = pending_global_entropy_reduction(mock, pool, ref, S)
        monkeypatch.undo()
        assert_close(chunked, whole, atol=1e-14, rtol=0)


def test_batched_pending_points_equal_one_call_each(mock):
    pool, ref = index_inputs(0, 6), index_inputs(8, 14)
    S = torch.stack([points([0]), points([3])])  # 2 x 1 x 1
    got = pending_global_entropy_reduction(mock, pool, ref, S)  # 2 x N
    assert got.shape == (2, 6)
    for b in range(2):
        assert_close(
            got[b], pending_global_entropy_reduction(mock, pool, ref, S[b]), atol=1e-14, rtol=0
        )


def test_t_batches_of_candidates_are_one_pool(mock):
    pool, ref, S = index_inputs(0, 6), index_inputs(8, 14), points([2])
    flat = pending_global_entropy_reduction(mock, pool, ref, S)
    batched = pending_global_entropy_reduction(mock, pool.reshape(3, 2, 1), ref, S)
    assert_close(batched, flat.reshape(3, 2), atol=1e-14, rtol=0)


def test_float32_follows_the_model():
    model = random_indexed_gaussian(10, seed=2, dtype=torch.float32)
    X = index_inputs(0, 5, dtype=torch.float32)
    out = pending_global_entropy_reduction(
        model, X, index_inputs(5, 10, dtype=torch.float32), X[:1]
    )
    assert out.dtype == torch.float32 and torch.isfinite(out).all()
    model64 = random_indexed_gaussian(10, seed=2)
    ref64 = pending_global_entropy_reduction(
        model64, index_inputs(0, 5), index_inputs(5, 10), points([0])
    )
    assert_close(out.double(), ref64, atol=1e-5, rtol=0)


def test_moments_level_matches_the_model_level(mock):
    X, ref, S = index_inputs(0, 4), index_inputs(8, 14), points([1])
    mc, vc = mock.marginals(X)
    ms, _ = mock.marginals(S)
    mr, vr = mock.marginals(ref)
    got = conditional_scores(
        ms,
        mock.cross_covariance(S, S),
        mc,
        vc,
        mock.cross_covariance(X, S),
        mr,
        vr,
        mock.cross_covariance(ref, S),
        mock.cross_covariance(X, ref),
    )
    want = pending_scores(mock, X, ref, S)
    assert_close(got.information, want.information, atol=1e-15, rtol=0)
    assert_close(got.entropy, want.entropy, atol=1e-15, rtol=0)


# --------------------------------------------------------------------------- bad input
def test_bad_input_is_refused_naming_the_argument(mock):
    pool, ref = index_inputs(0, 4), index_inputs(8, 14)
    with pytest.raises(InputDataError, match="X_pending"):
        pending_global_entropy_reduction(mock, pool, ref, torch.zeros(2, 3, dtype=F64))
    with pytest.raises(InputDataError, match="X_ref"):
        pending_global_entropy_reduction(mock, pool, torch.zeros(2, 3, dtype=F64))
    with pytest.raises(InputDataError, match="at most 62"):
        pending_global_entropy_reduction(mock, pool, ref, torch.zeros(63, 1, dtype=F64))
    with pytest.raises(InputDataError, match="qmc_samples"):
        pending_global_entropy_reduction(mock, pool, ref, points([0, 1]), qmc_samples=0)


def test_label_noise_scores_by_the_flipped_closed_forms_and_refuses_pending_points():
    model = random_indexed_gaussian(30, batch_shape=(2,), seed=31)
    model.label_noise = torch.tensor([0.05, 0.2], dtype=torch.float64)
    X, ref, pend = index_inputs(0, 12), index_inputs(12, 30), index_inputs(0, 1)
    s = pending_scores(model, X, ref)
    assert_close(s.information, GlobalEntropyReduction(model, ref)(X), rtol=1e-12, atol=0)
    assert_close(s.entropy, LocalEntropy(model)(X), rtol=1e-12, atol=0)
    with pytest.raises(InputDataError, match="X_pending: the pending criteria do not model label"):
        pending_scores(model, X, ref, pend)
