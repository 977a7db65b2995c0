"""The classifier's prior before any label: closed-form moments and the criteria on it."""

import math

import pytest
import torch

from torchsym.acquisition import GlobalEntropyReduction, LocalEntropy
from torchsym.errors import InputDataError
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.models.prior import PriorPosterior

F64 = torch.float64


def _kernel(A, B, ls, s2):
    """Brute force: ``s2 exp(-sum_j (a_j - b_j)^2 / (2 ls_j^2))``, one pair at a time."""
    out = torch.empty(A.shape[0], B.shape[0], dtype=F64)
    for i in range(A.shape[0]):
        for j in range(B.shape[0]):
            out[i, j] = s2 * math.exp(-0.5 * float((((A[i] - B[j]) / ls) ** 2).sum()))
    return out


def test_prior_moments_are_zero_mean_and_the_kernel():
    g = torch.Generator().manual_seed(0)
    ls = torch.tensor([0.7, 1.3, 2.0], dtype=F64)
    loc = torch.tensor([0.5, -1.0, 0.0], dtype=F64)
    scale = torch.tensor([2.0, 1.0, 0.5], dtype=F64)
    clf = GPSymbolClassifier(lengthscale=ls, outputscale=3.0, loc=loc, scale=scale)
    prior = PriorPosterior.of(clf, (4,))
    A = torch.randn(5, 3, generator=g, dtype=F64)
    B = torch.randn(6, 3, generator=g, dtype=F64)
    mean, var = prior.marginals(A)
    assert mean.shape == (4, 5) and not bool(mean.any())
    torch.testing.assert_close(var, torch.full((4, 5), 3.0 + 1e-6, dtype=F64))
    want = _kernel((A - loc) / scale, (B - loc) / scale, ls, 3.0)
    cov = prior.cross_covariance(A, B)
    assert cov.shape == (4, 5, 6)
    torch.testing.assert_close(cov, want.expand(4, 5, 6))
    mvn = prior.posterior(A)
    torch.testing.assert_close(mvn.variance, var)
    torch.testing.assert_close(mvn.mean, mean)
    # unbatched, with the classifier's default lengthscale sqrt(d)
    single = PriorPosterior.of(GPSymbolClassifier(outputscale=2.0))
    torch.testing.assert_close(
        single.cross_covariance(A, B), _kernel(A, B, torch.full((3,), 3**0.5, dtype=F64), 2.0)
    )
    assert single.predict(A).shape == (5,) and not bool(single.predict(A).any())
    torch.testing.assert_close(single.predict_proba(A), torch.full((5,), 0.5, dtype=F64))
    assert single.label_noise == 0.0 and not single.fitted


def test_prior_takes_the_classifiers_set_flip_rate_and_refuses_bad_values():
    assert PriorPosterior.of(GPSymbolClassifier(label_noise=0.1)).label_noise == 0.1
    assert PriorPosterior.of(GPSymbolClassifier(label_noise="learn")).label_noise == 0.0
    with pytest.raises(InputDataError, match="outputscale"):
        PriorPosterior(outputscale=0.0)
    with pytest.raises(InputDataError, match="lengthscale"):
        PriorPosterior(lengthscale=-1.0)
    with pytest.raises(InputDataError, match="batch shape"):
        PriorPosterior(batch_shape=(2, 3))
    with pytest.raises(InputDataError, match="2 lengthscales"):
        PriorPosterior(lengthscale=torch.ones(2)).cross_covariance(
            torch.zeros(1, 3), torch.zeros(1, 3)
        )


def test_criteria_at_the_prior_match_their_closed_forms():
    """At zero mean both labels are fair coins and ``P(y_c = y_r = 1) = 1/4 + asin(rho) / 2 pi``."""
    g = torch.Generator().manual_seed(1)
    s2 = 4.0
    prior = PriorPosterior(lengthscale=0.8, outputscale=s2, batch_shape=(2,))
    cand = torch.randn(7, 2, generator=g, dtype=F64)
    refs = torch.randn(9, 2, generator=g, dtype=F64)
    local = LocalEntropy(prior)(cand)
    torch.testing.assert_close(local, torch.full((2, 7), math.log(2.0), dtype=F64))
    got = GlobalEntropyReduction(prior, refs)(cand)
    k = _kernel(cand, refs, torch.tensor([0.8], dtype=F64), s2)
    rho = k / (1.0 + s2 + 1e-6)
    p11 = 0.25 + torch.asin(rho) / (2 * math.pi)
    p10 = 0.5 - p11
    mi = 2 * p11 * torch.log(4 * p11) + 2 * p10 * torch.log(4 * p10)
    torch.testing.assert_close(got, mi.mean(-1).expand(2, 7), rtol=1e-9, atol=1e-12)
