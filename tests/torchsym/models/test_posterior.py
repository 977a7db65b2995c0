"""The lazily factorised posterior: safe_cholesky, PosteriorCovariance, posterior_mvn."""

import gpytorch
import pytest
import torch
from torch.testing import assert_close

from torchsym.errors import InputDataError, NumericalError
from torchsym.models import PosteriorCovariance, joint_posterior, posterior_mvn, safe_cholesky
from torchsym.testing import index_inputs, random_indexed_gaussian

F64 = torch.float64


def _low_rank(n, rank, batch=(), dtype=F64, seed=0):
    g = torch.Generator().manual_seed(seed)
    A = torch.randn(*batch, n, rank, generator=g, dtype=F64)
    return (A @ A.mT).to(dtype)


def test_safe_cholesky_is_plain_cholesky_on_a_positive_definite_matrix():
    A = _low_rank(6, 6) + torch.eye(6, dtype=F64)
    assert_close(safe_cholesky(A), torch.linalg.cholesky(A), atol=0, rtol=0)


@pytest.mark.parametrize("dtype", [torch.float32, F64])
def test_safe_cholesky_adds_jitter_only_where_needed(dtype):
    good = torch.eye(5, dtype=dtype) * 3
    bad = _low_rank(5, 2, dtype=dtype, seed=1)  # rank 2: plain Cholesky fails
    with pytest.raises(torch.linalg.LinAlgError):
        torch.linalg.cholesky(bad)
    L = safe_cholesky(torch.stack([good, bad]))
    assert_close(L[0], torch.linalg.cholesky(good), atol=0, rtol=0)  # untouched
    rel = 1e-2 if dtype == torch.float32 else 1e-5
    scale = float(bad.diagonal().mean())
    assert_close(L[1] @ L[1].mT, bad, atol=rel * scale, rtol=0)
    assert torch.isfinite(L).all()


def test_safe_cholesky_refuses_nan_and_indefinite_matrices():
    A = torch.eye(3, dtype=F64)
    A[2, 1] = float("nan")
    with pytest.raises(InputDataError, match="NaN"):
        safe_cholesky(A)
    with pytest.raises(NumericalError, match="not positive definite"):
        safe_cholesky(-torch.eye(3, dtype=F64))


def test_posterior_mvn_is_lazy_symmetric_and_keeps_the_given_variance():
    g = torch.Generator().manual_seed(2)
    C = _low_rank(7, 3, batch=(2,)) + 1e-3 * torch.randn(2, 7, 7, generator=g, dtype=F64)
    var = torch.diagonal(C, dim1=-2, dim2=-1).abs() + 0.5
    mean = torch.zeros(2, 7, dtype=F64)
    post = posterior_mvn(mean, C, var)
    assert isinstance(post, gpytorch.distributions.MultivariateNormal)
    cov = post.lazy_covariance_matrix
    assert isinstance(cov, PosteriorCovariance)
    assert not any("cholesky" in str(k) for k in getattr(cov, "_memoize_cache", {}))
    assert_close(post.variance, var, atol=0, rtol=0)
    dense = post.covariance_matrix
    assert_close(dense, dense.mT, atol=0, rtol=0)
    off = ~torch.eye(7, dtype=torch.bool)
    assert_close(dense[..., off], ((C + C.mT) / 2)[..., off], atol=0, rtol=0)
    assert post.rsample(torch.Size([4])).shape == (4, 2, 7)


def test_the_variance_is_clamped_silently_at_gpytorchs_minimum():
    post = posterior_mvn(torch.zeros(3, dtype=F64), torch.zeros(3, 3, dtype=F64))
    floor = gpytorch.settings.min_variance.value(F64)
    assert_close(post.variance, torch.full((3,), floor, dtype=F64), atol=0, rtol=0)


def test_root_and_log_prob_use_the_exact_factor_above_gpytorchs_cholesky_size():
    n = gpytorch.settings.max_cholesky_size.value() + 50  # where GPyTorch would use Lanczos / CG
    C = _low_rank(n, n // 2, seed=3) / n + 0.1 * torch.eye(n, dtype=F64)
    post = posterior_mvn(torch.zeros(n, dtype=F64), C)
    root = post.lazy_covariance_matrix.root_decomposition().root.to_dense()
    assert_close(root @ root.mT, C, atol=1e-10, rtol=0)
    x = torch.randn(n, generator=torch.Generator().manual_seed(4), dtype=F64)
    want = torch.distributions.MultivariateNormal(torch.zeros(n, dtype=F64), C).log_prob(x)
    assert_close(post.log_prob(x), want, atol=1e-8, rtol=1e-10)


def test_joint_posterior_of_the_mock():
    mock = random_indexed_gaussian(12, (3,), seed=5)
    X = index_inputs(2, 9)
    post = joint_posterior(mock, X)
    assert post.batch_shape == (3,) and post.event_shape == (7,)
    mean, var = mock.marginals(X)
    assert_close(post.mean, mean, atol=0, rtol=0)
    assert_close(post.variance, var, atol=0, rtol=0)
    assert_close(post.covariance_matrix, mock.cov[..., 2:9, 2:9], atol=1e-15, rtol=0)
