"""The link: probit exact, logistic through the probit approximation, with its stated errors.

The errors the module docstring of torchsym.models.link states are measured here against
Gauss-Hermite quadrature of the logistic integrals (200 nodes: exact to ~1e-12 on this grid).
"""

import math

import numpy as np
import pytest
import torch
from torch.testing import assert_close

from tests.torchsym.classifiers import fitted_classifier
from torchsym.acquisition import GlobalEntropyReduction, LocalEntropy
from torchsym.acquisition.entropy import binary_entropy, probit_mutual_information
from torchsym.errors import InputDataError, UnknownLinkError
from torchsym.models import LOGISTIC_PROBIT_SCALE, ProbitScaledPosterior, as_latent_posterior
from torchsym.models.link import check_link, likelihood_link, to_probit
from torchsym.testing import random_indexed_gaussian

F64 = torch.float64


def _logistic_predictive(m, v, nodes=200):
    x, w = np.polynomial.hermite_e.hermegauss(nodes)
    w = w / w.sum()
    f = m[..., None] + np.sqrt(v)[..., None] * x
    return (w / (1 + np.exp(-f))).sum(-1)


def _grid():
    m, v = np.meshgrid(np.linspace(-6, 6, 49), np.exp(np.linspace(-5, 3, 33)))
    return m.ravel(), v.ravel()


def test_the_scale_is_that_of_equal_slopes_at_zero():
    assert pytest.approx(math.sqrt(math.pi / 8)) == LOGISTIC_PROBIT_SCALE
    # d/dx sigmoid(0) = 1/4 = lambda * phi(0)
    assert LOGISTIC_PROBIT_SCALE / math.sqrt(2 * math.pi) == pytest.approx(0.25)


def test_stated_error_of_sigmoid_against_the_scaled_normal_cdf():
    x = torch.linspace(-12, 12, 100001, dtype=F64)
    err = (torch.sigmoid(x) - torch.special.ndtr(LOGISTIC_PROBIT_SCALE * x)).abs().max()
    assert 0.017 < float(err) <= 0.0177


def test_stated_error_of_the_predictive_probability_and_entropy():
    m, v = _grid()
    exact = _logistic_predictive(m, v)
    post = ProbitScaledPosterior(random_indexed_gaussian(1))
    mt, vt = torch.as_tensor(m) * post.scale, torch.as_tensor(v) * post.scale**2
    approx = torch.special.ndtr(mt / torch.sqrt(1 + vt))
    assert float((approx - torch.as_tensor(exact)).abs().max()) <= 0.0177
    h_exact = binary_entropy(torch.as_tensor(exact))
    ent_err = (binary_entropy(approx) - h_exact).abs()
    assert float(ent_err.max()) <= 0.06  # at confident predictions (|m| ~ 3.5, small v)
    assert float(ent_err[h_exact > 0.5].max()) <= 0.013  # where the local criterion ranks


def test_stated_error_of_the_mutual_information_of_two_logistic_labels():
    # I(y_c; y_r) for logistic labels by 2-D Gauss-Hermite quadrature, against the probit
    # closed form on the scaled Gaussian
    x, w = np.polynomial.hermite_e.hermegauss(80)
    w = w / w.sum()
    worst = 0.0
    for mc, mr, vc, vr, rho in [
        (0.0, 0.0, 1.0, 1.0, 0.9),
        (1.0, -0.5, 4.0, 2.0, 0.7),
        (0.3, 0.2, 0.2, 9.0, -0.8),
        (2.0, 2.0, 1.0, 1.0, 0.99),
        (-1.0, 0.5, 16.0, 16.0, 0.5),
    ]:
        c = rho * math.sqrt(vc * vr)
        a, b = np.meshgrid(x, x, indexing="ij")
        fc = mc + math.sqrt(vc) * a
        fr = mr + c / math.sqrt(vc) * a + math.sqrt(vr - c * c / vc) * b
        W = w[:, None] * w[None, :]
        sc, sr = 1 / (1 + np.exp(-fc)), 1 / (1 + np.exp(-fr))
        p11, p1_, p_1 = (W * sc * sr).sum(), (W * sc).sum(), (W * sr).sum()
        table = np.array([p11, p1_ - p11, p_1 - p11, 1 - p1_ - p_1 + p11])
        h = lambda p: -(p * np.log(p) + (1 - p) * np.log(1 - p))  # noqa: E731
        exact = h(p1_) + h(p_1) + (table * np.log(table)).sum()
        s2 = LOGISTIC_PROBIT_SCALE**2
        t = lambda z: torch.tensor([z], dtype=F64)  # noqa: E731
        approx = probit_mutual_information(
            t(mc * LOGISTIC_PROBIT_SCALE),
            t(vc * s2),
            t(mr * LOGISTIC_PROBIT_SCALE),
            t(vr * s2),
            t(c * s2),
        )
        worst = max(worst, abs(float(approx) - exact))
    assert worst <= 0.01


def test_probit_scaled_posterior_scales_means_and_covariances():
    base = random_indexed_gaussian(6, batch_shape=(2,), seed=3)
    post = ProbitScaledPosterior(base, 0.5)
    X = torch.arange(6, dtype=F64)[:, None]
    m0, v0 = base.marginals(X)
    m, v = post.marginals(X)
    assert_close(m, 0.5 * m0)
    assert_close(v, 0.25 * v0)
    assert_close(post.cross_covariance(X, X[:3]), 0.25 * base.cross_covariance(X, X[:3]))
    assert_close(post.cross_covariance_with(X[:3])(X), 0.25 * base.cross_covariance(X, X[:3]))
    assert_close(post.posterior(X).covariance_matrix, 0.25 * base.posterior(X).covariance_matrix)
    assert post.batch_shape == (2,) and post.link == "probit"
    with pytest.raises(InputDataError, match="scale must be > 0"):
        ProbitScaledPosterior(base, 0.0)


def test_a_logistic_model_is_scored_as_the_scaled_probit_one():
    clf = fitted_classifier(seed=1)

    class Logistic:  # the same Gaussian, declared logistic
        link = "logistic"
        marginals = staticmethod(clf.marginals)
        cross_covariance = staticmethod(clf.cross_covariance)

    X, ref = torch.rand(20, 2, dtype=F64), torch.rand(8, 2, dtype=F64)
    scaled = ProbitScaledPosterior(clf)
    assert_close(GlobalEntropyReduction(Logistic(), ref)(X), GlobalEntropyReduction(scaled, ref)(X))
    assert_close(LocalEntropy(Logistic())(X), LocalEntropy(scaled)(X))
    # what the model declares wins over nothing and must not be contradicted
    with pytest.raises(UnknownLinkError, match="contradicts"):
        LocalEntropy(Logistic(), link="probit")
    assert to_probit(clf, "probit") is clf
    assert isinstance(as_latent_posterior(Logistic()), ProbitScaledPosterior)


def test_unknown_link_names_are_refused_with_the_links_there_are():
    assert check_link("logistic") == "logistic"
    with pytest.raises(UnknownLinkError, match=r"link must be one of \['probit', 'logistic'\]"):
        check_link("cauchit")
    with pytest.raises(UnknownLinkError, match="cauchit"):
        LocalEntropy(fitted_classifier(), link="cauchit")


def test_likelihood_link_reads_gpytorch_likelihoods():
    import gpytorch

    assert likelihood_link(gpytorch.likelihoods.BernoulliLikelihood()) == "probit"
    assert likelihood_link(gpytorch.likelihoods.GaussianLikelihood()) is None
    assert likelihood_link(None) is None

    class Declared(gpytorch.likelihoods.GaussianLikelihood):
        link = "logistic"

    assert likelihood_link(Declared()) == "logistic"
