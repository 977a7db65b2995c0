"""The conformance cases of torchsym.testing, run on our models and acquisition functions.

The same cases a plug-in author runs: GPSymbolClassifier (batch () and (R,)), a plain GPyTorch
ApproximateGP through GPyTorchPosterior (no, one and two batch dimensions), the IndexedGaussian
mock; RandomScore, LocalEntropy and GlobalEntropyReduction on the mock.
"""

import functools
import unittest

import gpytorch
import torch

from torchsym.acquisition import GlobalEntropyReduction, LocalEntropy, RandomScore
from torchsym.models import GPSymbolClassifier, GPyTorchPosterior
from torchsym.testing import (
    AcquisitionFunctionTestCase,
    IndexedGaussian,
    LatentPosteriorTestCase,
    random_indexed_gaussian,
)

F64 = torch.float64


@functools.cache
def fitted_classifier(batch_shape, dtype, device):
    g = torch.Generator().manual_seed(5)
    X = torch.randn(*batch_shape, 12, 2, generator=g, dtype=F64)
    y = (X[..., 0] + 0.5 * X[..., 1] > 0).to(F64)
    y[..., 0], y[..., 1] = 1.0, 0.0
    X, y = X.to(dtype=dtype, device=device), y.to(dtype=dtype, device=device)
    return GPSymbolClassifier(iterations=30).fit(X, y)


class TestGPSymbolClassifier(LatentPosteriorTestCase):
    d = 2
    batch_shapes = ((), (3,))

    def make_model(self, batch_shape, dtype, device):
        return fitted_classifier(tuple(batch_shape), dtype, device)


class _PlainApproximateGP(gpytorch.models.ApproximateGP):
    """A GPyTorch ApproximateGP as a user would write it, with set variational parameters."""

    def __init__(self, Z, batch_shape):
        dist = gpytorch.variational.CholeskyVariationalDistribution(
            Z.shape[-2], batch_shape=batch_shape
        )
        strategy = gpytorch.variational.VariationalStrategy(
            self, Z, dist, learn_inducing_locations=False
        )
        super().__init__(strategy)
        self.mean_module = gpytorch.means.ZeroMean(batch_shape=batch_shape)
        self.covar_module = gpytorch.kernels.ScaleKernel(
            gpytorch.kernels.RBFKernel(batch_shape=batch_shape), batch_shape=batch_shape
        )

    def forward(self, x):
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))


def plain_gp(batch_shape, dtype, device, n=15, d=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    Z = torch.randn(*batch_shape, n, d, generator=g, dtype=F64)
    gp = _PlainApproximateGP(Z, torch.Size(batch_shape)).to(F64)
    vd = gp.variational_strategy._variational_distribution
    with torch.no_grad():
        vd.variational_mean.copy_(torch.randn(*batch_shape, n, generator=g, dtype=F64))
        chol = 0.3 * torch.randn(*batch_shape, n, n, generator=g, dtype=F64).tril(-1)
        vd.chol_variational_covar.copy_(chol + 0.5 * torch.eye(n, dtype=F64))
        gp.covar_module.outputscale = torch.tensor(4.0, dtype=F64)
    gp.variational_strategy.variational_params_initialized.fill_(1)
    return gp.to(dtype=dtype, device=device).eval()


class TestGPyTorchPosteriorOnAPlainApproximateGP(LatentPosteriorTestCase):
    d = 2
    batch_shapes = ((), (2,), (2, 3))

    def make_model(self, batch_shape, dtype, device):
        return GPyTorchPosterior(plain_gp(batch_shape, dtype, device), link="probit")


class TestIndexedGaussian(LatentPosteriorTestCase):
    d = 1

    def make_model(self, batch_shape, dtype, device):
        return random_indexed_gaussian(40, tuple(batch_shape), seed=2, dtype=dtype, device=device)

    def make_inputs(self, n, batch_shape, dtype, device, seed=0):
        g = torch.Generator().manual_seed(seed)
        return torch.randint(40, (*batch_shape, n, 1), generator=g).to(dtype=dtype, device=device)


class TestRandomScore(AcquisitionFunctionTestCase):
    def make_acquisition(self, model, dtype, device):
        return RandomScore(model, torch.Generator().manual_seed(0))


class TestLocalEntropy(AcquisitionFunctionTestCase):
    def make_acquisition(self, model, dtype, device):
        return LocalEntropy(model)


class TestGlobalEntropyReduction(AcquisitionFunctionTestCase):
    def make_acquisition(self, model, dtype, device):
        ref = torch.arange(20, 30, dtype=dtype, device=device)[:, None]
        return GlobalEntropyReduction(model, ref)


class TestGlobalEntropyReductionADF(AcquisitionFunctionTestCase):
    def make_acquisition(self, model, dtype, device):
        ref = torch.arange(20, 30, dtype=dtype, device=device)[:, None]
        return GlobalEntropyReduction(model, ref, method="adf")


class TestTheCaseAsAUnittestTestCase(AcquisitionFunctionTestCase, unittest.TestCase):
    """The same mixin under unittest (pytest collects unittest.TestCase subclasses too)."""

    batch_shapes = ((2,),)

    def make_acquisition(self, model, dtype, device):
        return LocalEntropy(model)


class _Inconsistent(IndexedGaussian):
    """Marginals shifted and cross covariance doubled against its own posterior."""

    def marginals(self, X):
        mean, var = super().marginals(X)
        return mean + 1, var

    def cross_covariance(self, X1, X2):
        return 2 * super().cross_covariance(X1, X2)

    def posterior(self, X):
        return IndexedGaussian(self.mean, self.cov).posterior(X)


def test_the_case_fails_on_an_inconsistent_model():
    class Broken(TestIndexedGaussian):
        def make_model(self, batch_shape, dtype, device):
            model = super().make_model(batch_shape, dtype, device)
            return _Inconsistent(model.mean, model.cov)

    case = Broken()
    for test in (
        case.test_marginals_agree_with_posterior,
        case.test_covariance_agrees_with_cross_covariance,
    ):
        try:
            test()
        except AssertionError:
            continue
        raise AssertionError(f"{test.__name__} passed on an inconsistent model")
