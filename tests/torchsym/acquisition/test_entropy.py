"""Entropy acquisition functions: closed forms against numerical references, shapes, bad input.

Most tests use torchsym.testing's IndexedGaussian, a mock posterior with a fixed, known joint
Gaussian over ``M`` points: an input ``x`` (``d = 1``) is the index of a point, so candidates and
references are rows of one covariance matrix and no GP is fitted. It supports any batch shape
(``R1 x R2`` included); GPSymbolClassifier supports ``batch = (R,)``.
"""

import itertools

import numpy as np
import pytest
import torch
from scipy import integrate, stats
from torch.testing import assert_close

from tests.torchsym.classifiers import fitted_classifier
from torchsym.acquisition import (
    GlobalEntropyReduction,
    LocalEntropy,
    RandomScore,
    binary_entropy,
    global_entropy_reduction,
    local_entropy,
    probit_mutual_information,
)
from torchsym.errors import InputDataError
from torchsym.models import GPSymbolClassifier
from torchsym.testing import (
    IndexedGaussian,
    MinimalPosterior,
    index_inputs,
    random_indexed_gaussian,
)

F64 = torch.float64


# --------------------------------------------------------------------------- closed form
def mi_by_quadrature(mc, vc, mr, vr, c):
    """I(y_c; y_r) by adaptive quadrature over f_c, without any bivariate normal CDF.

    Given f_c, P(y_r = 1 | f_c) = Phi((mr + b (f_c - mc)) / sqrt(1 + vr - b c)), b = c / vc,
    so p11 = E[Phi(f_c) P(y_r = 1 | f_c)], p1c = E[Phi(f_c)] and p1r = E[P(y_r = 1 | f_c)]
    are 1-D integrals over f_c ~ N(mc, vc), done by scipy's adaptive quad.
    """
    b = c / vc
    s = np.sqrt(max(1 + vr - b * c, 1e-300))

    def expect(fn):
        sd = np.sqrt(vc)
        val, _ = integrate.quad(
            lambda z: stats.norm.pdf(z) * fn(mc + sd * z),
            -12,
            12,
            epsabs=1e-14,
            epsrel=1e-12,
            limit=500,
            points=[-mc / sd],
        )
        return val

    def pr_given(f):
        return stats.norm.cdf((mr + b * (f - mc)) / s)

    p11 = expect(lambda f: stats.norm.cdf(f) * pr_given(f))
    p1c, p1r = expect(stats.norm.cdf), expect(pr_given)
    table = np.array([[p11, p1c - p11], [p1r - p11, 1 - p1c - p1r + p11]])
    prod = np.outer([p1c, 1 - p1c], [p1r, 1 - p1r])
    return float(np.where(table > 0, table * np.log(table / prod), 0.0).sum())


def test_closed_form_mi_matches_numerical_integration():
    rng = np.random.default_rng(0)
    rows = []
    for _ in range(60):
        vc, vr = rng.uniform(0.01, 6.0, 2)
        lat_rho = rng.uniform(-0.999, 0.999)
        rows.append(
            (*rng.normal(0, 2, 1), vc, *rng.normal(0, 2, 1), vr, lat_rho * np.sqrt(vc * vr))
        )
    # large variances push the probit correlation above 0.925 (Genz's second regime)
    rows += [(0.5, 400.0, -0.3, 300.0, 0.995 * np.sqrt(400 * 300)), (0.0, 50, 0.0, 50, -49.0)]
    mc, vc, mr, vr, c = (torch.tensor(v, dtype=F64) for v in zip(*rows, strict=True))
    got = probit_mutual_information(mc, vc, mr, vr, c)
    ref = torch.tensor([mi_by_quadrature(*r) for r in rows], dtype=F64)
    # achieved: max abs error ~1e-13 (the quadrature reference is the limit)
    assert_close(got, ref, atol=1e-10, rtol=0)
    assert (got >= 0).all()


def test_global_score_is_mean_mutual_information_over_references():
    model = random_indexed_gaussian(20, seed=1)
    acq = GlobalEntropyReduction(model, index_inputs(12, 20))
    got = acq(index_inputs(0, 12))
    mean, var = model.mean, torch.diagonal(model.cov)
    rows = []
    for c in range(12):
        mis = [
            mi_by_quadrature(
                mean[c].item(), var[c].item(), mean[r].item(), var[r].item(), model.cov[c, r].item()
            )
            for r in range(12, 20)
        ]
        rows.append(np.mean(mis))
    assert_close(got, torch.tensor(rows, dtype=F64), atol=1e-4, rtol=0)


def test_results_do_not_depend_on_chunk_size():
    model = random_indexed_gaussian(80, batch_shape=(3,), seed=2)
    X, ref = index_inputs(0, 50), index_inputs(50, 80)
    full = GlobalEntropyReduction(model, ref, chunk_size=1000)(X)
    for method in ("closed_form", "adf"):
        a = GlobalEntropyReduction(model, ref, method=method, chunk_size=7)(X)
        b = GlobalEntropyReduction(model, ref, method=method, chunk_size=1000)(X)
        assert_close(a, b)
    assert_close(GlobalEntropyReduction(model, ref)(X), full)


def test_closed_form_and_adf_rank_candidates_alike():
    for seed in range(5):
        model = random_indexed_gaussian(300, seed=10 + seed)
        X, ref = index_inputs(0, 150), index_inputs(150, 300)
        cf = global_entropy_reduction(model, X, ref)
        adf = global_entropy_reduction(model, X, ref, method="adf")
        rho = stats.spearmanr(cf.numpy(), adf.numpy()).statistic
        assert rho >= 0.95, (seed, rho)


def test_values_are_never_negative():
    for seed in range(4):
        model = random_indexed_gaussian(120, batch_shape=(2,), seed=20 + seed, outputscale=9.0)
        X, ref = index_inputs(0, 60), index_inputs(60, 120)
        assert (GlobalEntropyReduction(model, ref)(X) >= 0).all()
        assert (LocalEntropy(model)(X) >= 0).all()
    # independent candidates and references: zero information
    model = IndexedGaussian(torch.zeros(4, dtype=F64), torch.eye(4, dtype=F64))
    assert_close(
        global_entropy_reduction(model, index_inputs(0, 2), index_inputs(2, 4)),
        torch.zeros(2, dtype=F64),
    )


def test_local_entropy_is_binary_entropy_of_predictive_probability():
    model = random_indexed_gaussian(30, seed=3)
    X = index_inputs(0, 30)
    mean, var = model.marginals(X)
    p = torch.special.ndtr(mean / torch.sqrt(1 + var))
    expected = -(p * p.log() + (1 - p) * (1 - p).log())
    assert_close(LocalEntropy(model)(X), expected)
    assert_close(local_entropy(model, X), expected)
    assert_close(binary_entropy(p), expected)


# --------------------------------------------------------------------------- shapes
@pytest.mark.parametrize("batch", [(), (3,), (2, 3)])
def test_shapes_with_the_mock_at_zero_one_and_two_batch_dims(batch):
    model = random_indexed_gaussian(50, batch_shape=batch, seed=4)
    X, ref = index_inputs(0, 20), index_inputs(20, 50)
    for method in ("closed_form", "adf"):
        s = GlobalEntropyReduction(model, ref, method=method)(X)
        assert s.shape == (*batch, 20)
    assert LocalEntropy(model)(X).shape == (*batch, 20)
    assert RandomScore(model)(X).shape == (*batch, 20)  # the baseline, same contract
    if batch:  # batched inputs and references as well
        Xb = X.expand(*batch, 20, 1)
        s = GlobalEntropyReduction(model, ref.expand(*batch, 30, 1))(Xb)
        assert_close(s, GlobalEntropyReduction(model, ref)(X))


def test_batched_mock_equals_separate_models():
    model = random_indexed_gaussian(50, batch_shape=(2, 3), seed=5)
    X, ref = index_inputs(0, 20), index_inputs(20, 50)
    s = GlobalEntropyReduction(model, ref)(X)
    for i, j in itertools.product(range(2), range(3)):
        one = IndexedGaussian(model.mean[i, j], model.cov[i, j])
        assert_close(s[i, j], GlobalEntropyReduction(one, ref)(X))


def test_float32_smoke():
    model = random_indexed_gaussian(60, seed=6, dtype=torch.float32)
    X, ref = index_inputs(0, 30, torch.float32), index_inputs(30, 60, torch.float32)
    s32 = GlobalEntropyReduction(model, ref)(X)
    assert s32.dtype == torch.float32 and torch.isfinite(s32).all() and (s32 >= 0).all()
    s64 = GlobalEntropyReduction(random_indexed_gaussian(60, seed=6), index_inputs(30, 60))(
        index_inputs(0, 30)
    )
    assert_close(s32.double(), s64, atol=1e-5, rtol=1e-4)
    assert LocalEntropy(model)(X).dtype == torch.float32


def test_shapes_with_the_classifier_unbatched_and_batched():
    X = torch.rand(12, 2, dtype=F64)
    ref = torch.rand(9, 2, dtype=F64)
    clf = fitted_classifier(iterations=30)
    for method in ("closed_form", "adf", "refit"):
        assert global_entropy_reduction(clf, X, ref, method=method).shape == (12,)
    clf = fitted_classifier(R=3, iterations=30)
    for method in ("closed_form", "adf", "refit"):
        s = global_entropy_reduction(clf, X, ref, method=method)
        assert s.shape == (3, 12)
    assert local_entropy(clf, X).shape == (3, 12)
    assert global_entropy_reduction(clf, X.expand(3, 12, 2), ref.expand(3, 9, 2)).shape == (3, 12)


# --------------------------------------------------------------------------- refit
def test_closed_form_best_candidate_is_near_the_top_of_refit():
    # N = 60 so that refit's top 5% are 3 candidates
    clf = fitted_classifier(n=6, seed=1)
    g = torch.Generator().manual_seed(11)
    X = torch.rand(60, 2, generator=g, dtype=F64) * 4 - 2
    ref = torch.rand(50, 2, generator=g, dtype=F64) * 4 - 2
    cf = global_entropy_reduction(clf, X, ref)
    refit = global_entropy_reduction(clf, X, ref, method="refit")
    top = torch.argsort(refit, descending=True)[:3]
    assert int(cf.argmax()) in top.tolist()
    assert stats.spearmanr(cf.numpy(), refit.numpy()).statistic > 0.8


# --------------------------------------------------------------------------- bad input
def test_bad_inputs_raise_input_data_errors_naming_the_argument():
    model = random_indexed_gaussian(10)
    acq = GlobalEntropyReduction(model, index_inputs(5, 10))
    X = index_inputs(0, 5)
    bad = X.clone()
    bad[2, 0] = float("nan")
    with pytest.raises(InputDataError, match=r"X contains NaN or inf"):
        acq(bad)
    bad[2, 0] = float("inf")
    with pytest.raises(InputDataError, match=r"X contains NaN or inf"):
        LocalEntropy(model)(bad)
    with pytest.raises(InputDataError, match=r"X has shape \(5, 2\), expected \(\.\.\. x 5 x 1\)"):
        acq(torch.zeros(5, 2, dtype=F64))
    with pytest.raises(InputDataError, match="empty pool"):
        acq(torch.zeros(0, 1, dtype=F64))
    with pytest.raises(InputDataError, match="empty pool"):
        RandomScore(model)(torch.zeros(3, 0, 1))
    with pytest.raises(InputDataError, match=r"X must have shape"):
        acq(torch.zeros(5, dtype=F64))
    with pytest.raises(InputDataError, match=r"reference_X has shape \(4, 3\)"):
        GlobalEntropyReduction(model, torch.zeros(4, 3, dtype=F64))
    with pytest.raises(InputDataError, match="reference_X: empty reference set"):
        global_entropy_reduction(model, X, torch.zeros(0, 1, dtype=F64))
    with pytest.raises(InputDataError, match="reference_X contains NaN"):
        global_entropy_reduction(model, X, torch.full((3, 1), float("nan"), dtype=F64))
    with pytest.raises(InputDataError, match="method must be"):
        GlobalEntropyReduction(model, index_inputs(5, 10), method="exact")  # type: ignore[arg-type]
    with pytest.raises(InputDataError, match="refit"):
        GlobalEntropyReduction(model, index_inputs(5, 10), method="refit")
    with pytest.raises(TypeError, match="marginals"):
        local_entropy(object(), X)
    clf = fitted_classifier(iterations=5)
    with pytest.raises(InputDataError, match=r"X has shape \(4, 3\)"):
        local_entropy(clf, torch.zeros(4, 3, dtype=F64))
    with pytest.raises(InputDataError, match="reference_X"):
        global_entropy_reduction(clf, torch.zeros(4, 2, dtype=F64), torch.zeros(4, 5, dtype=F64))


def test_global_score_same_with_and_without_the_reference_side_shortcut():
    g = torch.Generator().manual_seed(4)
    X = torch.randn(2, 12, 3, generator=g, dtype=torch.float64)
    y = (X[..., 0] > 0).double()
    clf = GPSymbolClassifier(iterations=30).fit(X, y)

    cand = torch.randn(2, 40, 3, generator=g, dtype=torch.float64)
    ref = torch.randn(25, 3, generator=g, dtype=torch.float64)
    fast = GlobalEntropyReduction(clf, ref, chunk_size=7)(cand)
    plain = GlobalEntropyReduction(MinimalPosterior(clf), ref, chunk_size=7)(cand)
    torch.testing.assert_close(fast, plain, atol=1e-12, rtol=0)
    want = clf.cross_covariance(cand, ref)
    torch.testing.assert_close(clf.cross_covariance_with(ref)(cand), want)


# --------------------------------------------------------------------------- label noise
def flipped_mi_by_quadrature(mc, vc, mr, vr, c, eps, nodes=120):
    """I of two labels each flipped with probability eps, by 2-D Gauss-Hermite quadrature.

    ``P(y_c = a, y_r = b) = E[pi_a(f_c) pi_b(f_r)]`` with ``pi_1(f) = eps + (1 - 2 eps) Phi(f)``
    over the bivariate latent ``(f_c, f_r) = mean + L z``, ``z`` on a product rule; no bivariate
    normal CDF and no flip-channel algebra.
    """
    z, w = np.polynomial.hermite_e.hermegauss(nodes)
    w = w / w.sum()
    L = np.linalg.cholesky(np.array([[vc, c], [c, vr]]) + 1e-300 * np.eye(2))
    zc, zr = np.meshgrid(z, z, indexing="ij")
    ww = np.outer(w, w)
    fc = mc + L[0, 0] * zc
    fr = mr + L[1, 0] * zc + L[1, 1] * zr
    pc = eps + (1 - 2 * eps) * stats.norm.cdf(fc)
    pr = eps + (1 - 2 * eps) * stats.norm.cdf(fr)
    table = np.array(
        [[(ww * a * b).sum() for b in (pr, 1 - pr)] for a in (pc, 1 - pc)]
    )  # rows y_c = 1, 0; columns y_r = 1, 0
    prod = np.outer(table.sum(1), table.sum(0))
    return float((table * np.log(table / prod)).sum())


@pytest.mark.parametrize("eps", [0.05, 0.2])
def test_the_flip_likelihoods_gain_equals_quadrature(eps):
    """The closed form of two flipped labels (flipped margins, (1 - 2 eps)^2 delta) against a
    2-D Gauss-Hermite quadrature of the mutual information over the bivariate latent."""
    rng = np.random.default_rng(5)
    rows = []
    for _ in range(40):
        vc, vr = rng.uniform(0.01, 3.0, 2)
        lat_rho = rng.uniform(-0.98, 0.98)
        rows.append((rng.normal(0, 1.5), vc, rng.normal(0, 1.5), vr, lat_rho * np.sqrt(vc * vr)))
    rows += [(0.2, 2.0, -0.1, 2.0, 1.99), (0.0, 1.0, 0.0, 1.0, 0.01)]  # |rho| near 1 and near 0
    mc, vc, mr, vr, c = (torch.tensor(v, dtype=F64) for v in zip(*rows, strict=True))
    got = probit_mutual_information(mc, vc, mr, vr, c, label_noise=eps)
    ref = torch.tensor([flipped_mi_by_quadrature(*r, eps) for r in rows], dtype=F64)
    assert_close(got, ref, atol=1e-10, rtol=1e-7)
    # the channels lose information (data processing), all of it at eps -> 1/2
    clean = probit_mutual_information(mc, vc, mr, vr, c)
    assert (got <= clean + 1e-15).all() and (got < clean).any()
    near_half = probit_mutual_information(mc, vc, mr, vr, c, label_noise=0.4999)
    assert_close(near_half, torch.zeros_like(got), atol=1e-7, rtol=0)
    assert torch.equal(probit_mutual_information(mc, vc, mr, vr, c, label_noise=0.0), clean)


class _NoisyMock(IndexedGaussian):
    """A plug-in posterior that declares a flip rate (a float or one per batch member)."""

    def __init__(self, base, label_noise):
        super().__init__(base.mean, base.cov)
        self.label_noise = label_noise


def test_a_plug_in_models_label_noise_is_picked_up_and_zero_changes_nothing():
    base = random_indexed_gaussian(40, batch_shape=(3,), seed=7)
    X, ref = index_inputs(0, 25), index_inputs(25, 40)
    rates = torch.tensor([0.0, 0.1, 0.3], dtype=F64)
    noisy = _NoisyMock(base, rates)
    zero = _NoisyMock(base, 0.0)
    for method in ("closed_form", "adf"):
        clean = GlobalEntropyReduction(base, ref, method=method)(X)
        assert torch.equal(GlobalEntropyReduction(zero, ref, method=method)(X), clean)
        got = GlobalEntropyReduction(noisy, ref, method=method)(X)
        for r, eps in enumerate(rates.tolist()):  # each member at its own rate
            one = GlobalEntropyReduction(_NoisyMock(base, eps), ref, method=method)(X)[r]
            assert_close(got[r], one, rtol=1e-12, atol=1e-15)
        assert_close(got[0], clean[0], rtol=1e-12, atol=1e-15)
        assert (got[1:] < clean[1:]).all()
    assert torch.equal(LocalEntropy(zero)(X), LocalEntropy(base)(X))
    mean, var = base.marginals(X)
    p = rates[:, None] + (1 - 2 * rates[:, None]) * torch.special.ndtr(mean / torch.sqrt(1 + var))
    assert_close(LocalEntropy(noisy)(X), binary_entropy(p), rtol=1e-12, atol=1e-15)


def test_global_score_of_a_noisy_classifier_is_its_mean_flipped_mutual_information():
    g = torch.Generator().manual_seed(12)
    X = torch.rand(2, 10, 2, generator=g, dtype=F64) * 4 - 2
    y = (X[..., 0] > 0).to(F64)
    y[:, 0], y[:, 1] = 1 - y[:, 0], 1.0  # a wrong answer, and both classes
    clf = GPSymbolClassifier(label_noise="learn").fit(X, y)
    eps = clf.label_noise  # one per member
    pool = torch.rand(15, 2, generator=g, dtype=F64) * 4 - 2
    ref = torch.rand(12, 2, generator=g, dtype=F64) * 4 - 2
    mc, vc = clf.marginals(pool)
    mr, vr = clf.marginals(ref)
    cov = clf.cross_covariance(pool, ref)
    e = eps[:, None, None]
    want = probit_mutual_information(
        mc[..., None], vc[..., None], mr[:, None], vr[:, None], cov, label_noise=e
    ).mean(-1)
    assert_close(global_entropy_reduction(clf, pool, ref), want, rtol=1e-12, atol=1e-15)
    p = eps[:, None] + (1 - 2 * eps[:, None]) * clf.predict_proba(pool)
    assert_close(local_entropy(clf, pool), binary_entropy(p), rtol=1e-12, atol=1e-15)


def test_noisy_adf_and_refit_rank_candidates_like_the_noisy_closed_form():
    g = torch.Generator().manual_seed(13)
    X = torch.rand(8, 2, generator=g, dtype=F64) * 4 - 2
    y = (X[:, 0] + 0.5 * X[:, 1] > 0).to(F64)
    y[0], y[1] = 1.0, 0.0
    clf = GPSymbolClassifier(label_noise=0.15).fit(X, y)
    pool = torch.rand(40, 2, generator=g, dtype=F64) * 4 - 2
    ref = torch.rand(40, 2, generator=g, dtype=F64) * 4 - 2
    cf = global_entropy_reduction(clf, pool, ref)
    for method, least in (("adf", 0.95), ("refit", 0.8)):
        other = global_entropy_reduction(clf, pool, ref, method=method)
        assert stats.spearmanr(cf.numpy(), other.numpy()).statistic > least, method
    # flipped answers carry less information than exact ones
    plain = GPSymbolClassifier().fit(X, y)
    assert cf.sum() < global_entropy_reduction(plain, pool, ref).sum()
