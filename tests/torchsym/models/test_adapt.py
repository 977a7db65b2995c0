"""as_latent_posterior: the one door, and where each kind of model's link comes from."""

import gpytorch
import pytest
import torch
from torch.testing import assert_close

from tests.torchsym.classifiers import fitted_classifier
from torchsym.acquisition import GlobalEntropyReduction
from torchsym.errors import UnknownLinkError
from torchsym.models import (
    GPyTorchPosterior,
    ProbitScaledPosterior,
    as_latent_posterior,
    model_link,
)
from torchsym.testing import MinimalPosterior, random_indexed_gaussian

F64 = torch.float64


class _PlainGP(gpytorch.models.ApproximateGP):
    def __init__(self, Z):
        dist = gpytorch.variational.CholeskyVariationalDistribution(Z.shape[-2])
        super().__init__(gpytorch.variational.VariationalStrategy(self, Z, dist))
        self.mean_module = gpytorch.means.ZeroMean()
        self.covar_module = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel())

    def forward(self, x):
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))


def test_protocol_objects_pass_through_and_are_probit_by_definition():
    mock = random_indexed_gaussian(4)
    assert as_latent_posterior(mock) is mock and model_link(mock) == "probit"
    minimal = MinimalPosterior(mock)
    assert as_latent_posterior(minimal) is minimal
    clf = fitted_classifier()
    assert clf.link == "probit" and as_latent_posterior(clf) is clf
    assert isinstance(as_latent_posterior(clf, link="probit"), type(clf))


def test_a_plain_gpytorch_model_needs_its_link_told():
    torch.manual_seed(0)
    gp = _PlainGP(torch.rand(6, 2, dtype=F64)).double().eval()
    with pytest.raises(UnknownLinkError, match="link of _PlainGP is unknown"):
        as_latent_posterior(gp)
    assert isinstance(as_latent_posterior(gp, link="probit"), GPyTorchPosterior)
    assert isinstance(as_latent_posterior(gp, link="logistic"), ProbitScaledPosterior)
    gp.likelihood = gpytorch.likelihoods.BernoulliLikelihood()  # the user's habit
    assert model_link(gp) == "probit"
    with pytest.raises(UnknownLinkError, match="contradicts"):
        as_latent_posterior(gp, link="logistic")
    # our own classifier's GPyTorch model says it is probit
    clf = fitted_classifier(seed=1)
    X, ref = torch.rand(9, 2, dtype=F64), torch.rand(4, 2, dtype=F64)
    assert_close(GlobalEntropyReduction(clf.gp, ref)(X), GlobalEntropyReduction(clf, ref)(X))


def test_anything_else_is_a_type_error_naming_what_is_accepted():
    with pytest.raises(TypeError, match="GPyTorch or BoTorch model, or a fitted scikit-learn"):
        as_latent_posterior(object())


def test_lazy_cross_covariance_never_builds_the_joint_matrix():
    """The data side of the kernel is evaluated on the N x K block only, never (N+K) x (N+K)."""
    torch.manual_seed(1)
    gp = _PlainGP(torch.rand(5, 2, dtype=F64)).double().eval()
    post = GPyTorchPosterior(gp, link="probit")
    X1, X2 = torch.rand(300, 2, dtype=F64), torch.rand(200, 2, dtype=F64)
    rbf = gp.covar_module.base_kernel
    forward, shapes = rbf.forward, []

    def spy(x1, x2, **kwargs):
        shapes.append((x1.shape[-2], x2.shape[-2]))
        return forward(x1, x2, **kwargs)

    rbf.forward = spy
    try:
        cov = post.cross_covariance(X1, X2)
    finally:
        del rbf.forward
    assert cov.shape == (300, 200)
    assert (300, 200) in shapes and max(a * b for a, b in shapes) <= 300 * 200, shapes
    with torch.no_grad():
        want = gp(torch.cat([X1, X2])).covariance_matrix[:300, 300:]
    assert_close(cov, want)


def test_a_posterior_that_says_nothing_of_its_link_takes_the_callers():
    mock = random_indexed_gaussian(4)  # no link attribute: probit unless told
    assert not hasattr(mock, "link")
    scaled = as_latent_posterior(mock, link="logistic")
    assert isinstance(scaled, ProbitScaledPosterior) and scaled.base is mock
    assert as_latent_posterior(mock, link="probit") is mock


def test_random_scores_take_a_model_whose_link_is_unknown():
    from torchsym.acquisition import RandomScore

    torch.manual_seed(2)
    gp = _PlainGP(torch.rand(6, 2, dtype=F64)).double().eval()  # no likelihood, no link
    g = torch.Generator().manual_seed(0)
    assert RandomScore(gp, g)(torch.rand(5, 2, dtype=F64)).shape == (5,)


def test_shared_inducing_points_with_a_batched_variational_distribution_read_as_batched():
    """Batched t-inputs of such a model are scored per member, not flattened as unbatched."""

    class SharedZ(gpytorch.models.ApproximateGP):
        def __init__(self, Z):
            dist = gpytorch.variational.CholeskyVariationalDistribution(
                Z.shape[-2], batch_shape=torch.Size([2])
            )
            super().__init__(gpytorch.variational.VariationalStrategy(self, Z, dist))
            self.mean_module = gpytorch.means.ZeroMean()
            self.covar_module = gpytorch.kernels.RBFKernel()

        def forward(self, x):
            return gpytorch.distributions.MultivariateNormal(
                self.mean_module(x), self.covar_module(x)
            )

    torch.manual_seed(3)
    gp = SharedZ(torch.rand(5, 2, dtype=F64)).double().eval()
    with torch.no_grad():
        gp.variational_strategy._variational_distribution.variational_mean.normal_()
    post = GPyTorchPosterior(gp, link="probit")
    assert post.batch_shape == (2,)
    X, ref = torch.rand(2, 7, 2, dtype=F64), torch.rand(4, 2, dtype=F64)
    s = GlobalEntropyReduction(gp, ref, link="probit")(X)
    assert s.shape == (2, 7)
    # the same as scoring through an object that says nothing of its batch (never flattened)
    assert_close(s, GlobalEntropyReduction(MinimalPosterior(post), ref)(X))
