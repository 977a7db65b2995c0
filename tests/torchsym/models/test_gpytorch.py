"""GPyTorchPosterior: a GPyTorch model as a LatentPosterior, against the classifier's own numbers.

Its LatentPosterior contract at large (shapes, consistency, a few thousand points) is checked by
the conformance case on a plain ApproximateGP (tests/torchsym/testing/test_conformance.py).
"""

import gpytorch
import pytest
import torch
from torch.testing import assert_close

from tests.torchsym.classifiers import fitted_classifier
from torchsym.acquisition import global_entropy_reduction, local_entropy
from torchsym.errors import InputDataError, UnknownLinkError
from torchsym.models import (
    GPyTorchPosterior,
    PosteriorCovariance,
    as_latent_posterior,
)
from torchsym.testing import random_indexed_gaussian

F64 = torch.float64


def test_gpytorch_adapter_equals_the_classifiers_own_posterior():
    clf = fitted_classifier(seed=2)
    assert clf.loc is None and clf.scale is None
    g = torch.Generator().manual_seed(3)
    X = torch.rand(15, 2, generator=g, dtype=F64) * 4 - 2
    ref = torch.rand(9, 2, generator=g, dtype=F64) * 4 - 2
    post = GPyTorchPosterior(clf.gp)
    assert isinstance(as_latent_posterior(clf.gp), GPyTorchPosterior)
    assert post.dim == 2 and post.batch_shape == ()
    mean, var = post.marginals(X)
    m0, v0 = clf.marginals(X)
    assert_close(mean, m0)
    assert_close(var, v0)
    assert_close(post.cross_covariance(X, ref), clf.cross_covariance(X, ref))
    assert_close(global_entropy_reduction(post, X, ref), global_entropy_reduction(clf, X, ref))
    # a raw GPyTorch model is wrapped automatically
    assert_close(global_entropy_reduction(clf.gp, X, ref), global_entropy_reduction(clf, X, ref))
    assert_close(local_entropy(clf.gp, X), local_entropy(clf, X))
    clf.gp.train()
    with pytest.raises(InputDataError, match="eval"):
        post.marginals(X)
    clf.gp.eval()


def test_gpytorch_adapter_on_a_batched_classifier():
    clf = fitted_classifier(R=2, iterations=40)
    X, ref = torch.rand(7, 2, dtype=F64), torch.rand(4, 2, dtype=F64)
    post = GPyTorchPosterior(clf.gp)
    assert post.batch_shape == (2,)
    assert_close(post.cross_covariance(X, ref), clf.cross_covariance(X, ref))


def test_gpytorch_adapter_on_an_exact_gp():
    class ExactGP(gpytorch.models.ExactGP):
        def __init__(self, x, y):
            super().__init__(x, y, gpytorch.likelihoods.GaussianLikelihood())
            self.mean_module = gpytorch.means.ZeroMean()
            self.covar_module = gpytorch.kernels.RBFKernel()

        def forward(self, x):
            return gpytorch.distributions.MultivariateNormal(
                self.mean_module(x), self.covar_module(x)
            )

    x = torch.linspace(-1, 1, 8, dtype=F64)[:, None]
    gp = ExactGP(x, torch.sin(3 * x[:, 0])).double().eval()
    X, ref = torch.rand(6, 1, dtype=F64), torch.rand(5, 1, dtype=F64)
    with pytest.raises(UnknownLinkError, match="ExactGP, a regression model"):
        global_entropy_reduction(gp, X, ref)
    s = global_entropy_reduction(gp, X, ref, link="probit")
    assert s.shape == (6,) and (s >= 0).all()
    post = GPyTorchPosterior(gp)
    with torch.no_grad():
        joint = gp(torch.cat([X, ref]))
    assert_close(post.cross_covariance(X, ref), joint.covariance_matrix[:6, 6:])


def test_adapter_posterior_is_the_models_joint_distribution_factorised_lazily():
    clf = fitted_classifier(R=2, iterations=30)
    X = torch.rand(9, 2, generator=torch.Generator().manual_seed(5), dtype=F64)
    post = GPyTorchPosterior(clf.gp).posterior(X)
    assert isinstance(post.lazy_covariance_matrix, PosteriorCovariance)
    with torch.no_grad():
        ref = clf.gp(X)
    assert post.batch_shape == (2,) and post.event_shape == (9,)
    assert_close(post.mean, ref.mean, atol=0, rtol=0)
    assert_close(post.covariance_matrix, ref.covariance_matrix, atol=1e-12, rtol=0)
    assert_close(post.variance, ref.variance, atol=0, rtol=0)
    assert post.rsample(torch.Size([2])).shape == (2, 2, 9)


def test_adapter_refuses_a_model_in_train_mode_with_input_data_error():
    clf = fitted_classifier(iterations=5)
    post = GPyTorchPosterior(clf.gp)
    clf.gp.train()
    try:
        for call in (
            lambda: post.posterior(torch.zeros(2, 2, dtype=F64)),
            lambda: post.cross_covariance(
                torch.zeros(2, 2, dtype=F64), torch.zeros(1, 2, dtype=F64)
            ),
        ):
            with pytest.raises(InputDataError, match=r"model\.eval\(\)"):
                call()
    finally:
        clf.gp.eval()


def test_as_latent_posterior_passes_latent_posteriors_through_and_refuses_the_rest():
    mock = random_indexed_gaussian(4)
    assert as_latent_posterior(mock) is mock
    with pytest.raises(TypeError, match="marginals"):
        as_latent_posterior(object())
