"""scikit-learn's GaussianProcessClassifier as a latent posterior, against its own numbers."""

import numpy as np
import pytest
import torch
from torch.testing import assert_close

from torchsym.acquisition import GlobalEntropyReduction, LocalEntropy
from torchsym.errors import InputDataError, NotFittedError, UnknownLinkError
from torchsym.models import ProbitScaledPosterior, SklearnGPCPosterior, as_latent_posterior
from torchsym.models.sklearn import is_sklearn_gpc

gp = pytest.importorskip(
    "sklearn.gaussian_process", reason="the scikit-learn adapter needs scikit-learn (test extra)"
)

F64 = torch.float64


def _fitted(seed=0, n=25):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, size=(n, 2))
    y = (np.linalg.norm(X, axis=1) < 1.2).astype(int)
    return gp.GaussianProcessClassifier(random_state=seed).fit(X, y), X


def test_marginals_are_sklearns_latent_mean_and_variance():
    gpc, _ = _fitted()
    post = SklearnGPCPosterior(gpc)
    X = torch.rand(30, 2, generator=torch.Generator().manual_seed(1), dtype=F64) * 4 - 2
    mean, var = post.marginals(X)
    m0, v0 = gpc.latent_mean_and_variance(X.numpy())
    assert_close(mean, torch.as_tensor(m0), atol=1e-12, rtol=0)
    assert_close(var, torch.as_tensor(v0), atol=1e-12, rtol=0)
    # batched inputs are flattened for scikit-learn and restored
    mb, vb = post.marginals(X.reshape(3, 10, 2))
    assert_close(mb, mean.reshape(3, 10))
    assert_close(vb, var.reshape(3, 10))
    assert post.dim == 2 and post.batch_shape == ()


def test_cross_covariance_is_the_laplace_posterior_by_brute_force():
    gpc, Xt = _fitted(seed=2)
    post = SklearnGPCPosterior(gpc)
    g = torch.Generator().manual_seed(3)
    A = torch.rand(7, 2, generator=g, dtype=F64) * 4 - 2
    B = torch.rand(5, 2, generator=g, dtype=F64) * 4 - 2
    # Rasmussen & Williams eq. 3.24: Cov = k(A, B) - k(A, X) (K + W^-1)^-1 k(X, B)
    base = gpc.base_estimator_
    k = gpc.kernel_
    W = base.pi_ * (1 - base.pi_)
    M = np.linalg.inv(k(Xt) + np.diag(1 / W))
    want = k(A.numpy(), B.numpy()) - k(A.numpy(), Xt) @ M @ k(Xt, B.numpy())
    assert_close(post.cross_covariance(A, B), torch.as_tensor(want), atol=1e-10, rtol=0)
    assert_close(
        post.cross_covariance_with(B)(A.reshape(7, 1, 2)).squeeze(-2), post.cross_covariance(A, B)
    )
    # the diagonal of the joint posterior is the marginal variance
    assert_close(post.posterior(A).variance, post.marginals(A)[1])


def test_scored_as_logistic_through_the_probit_approximation():
    gpc, _ = _fitted(seed=4)
    assert is_sklearn_gpc(gpc) and not is_sklearn_gpc(object())
    post = as_latent_posterior(gpc)
    assert isinstance(post, ProbitScaledPosterior) and isinstance(post.base, SklearnGPCPosterior)
    X = torch.rand(40, 2, generator=torch.Generator().manual_seed(5), dtype=F64) * 4 - 2
    mean, var = post.marginals(X)
    p = torch.special.ndtr(mean / torch.sqrt(1 + var))
    # scikit-learn integrates the logistic by Williams & Barber's erf expansion; the probit
    # approximation agrees within its stated 0.0177
    want = torch.as_tensor(gpc.predict_proba(X.numpy())[:, 1])
    assert float((p - want).abs().max()) <= 0.0177
    s = GlobalEntropyReduction(gpc, X[:15])(X)
    assert s.shape == (40,) and (s >= 0).all()
    assert LocalEntropy(gpc)(X).shape == (40,)
    with pytest.raises(UnknownLinkError, match="contradicts"):
        LocalEntropy(gpc, link="probit")


def test_refuses_unfitted_multiclass_and_non_tensor_inputs():
    with pytest.raises(NotFittedError, match="not fitted"):
        SklearnGPCPosterior(gp.GaussianProcessClassifier())
    rng = np.random.default_rng(0)
    X3 = rng.normal(size=(30, 2))
    gpc3 = gp.GaussianProcessClassifier().fit(X3, np.arange(30) % 3)
    with pytest.raises(InputDataError, match="3 classes"):
        SklearnGPCPosterior(gpc3)
    gpc, _ = _fitted()
    with pytest.raises(TypeError, match=r"torch.as_tensor\(X\)"):
        LocalEntropy(gpc)(np.zeros((3, 2)))
    with pytest.raises(InputDataError, match="feature dimension 3"):
        SklearnGPCPosterior(gpc).marginals(torch.zeros(4, 3, dtype=F64))
