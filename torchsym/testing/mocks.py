"""Mock latent posteriors with a known joint Gaussian: test acquisition functions without GPs.

As BoTorch's ``MockModel`` / ``MockPosterior`` (``botorch/utils/testing.py``): the acquisition
functions see only ``marginals`` and ``cross_covariance``, so a fixed Gaussian whose mean and
covariance the test knows lets values be checked against hand-computed closed forms.

:class:`IndexedGaussian` holds ``f(x_i) ~ N(mean[..., i], cov[..., i, j])`` over ``M`` points;
an input ``x`` (``d = 1``) is the index of a point, so candidates and references are rows of one
covariance matrix. It supports any batch shape (``R1 x R2`` included).
:func:`random_indexed_gaussian` draws one that looks like a GP posterior after a few noisy
observations; :func:`index_inputs` makes the inputs; :class:`MinimalPosterior` hides everything
but the two methods the acquisition functions need (to test their fallbacks).
"""

from __future__ import annotations

import torch
from gpytorch.distributions import MultivariateNormal
from torch import Tensor

from torchsym.models.base import LatentPosterior
from torchsym.models.posterior import joint_posterior

__all__ = ["IndexedGaussian", "MinimalPosterior", "index_inputs", "random_indexed_gaussian"]


class IndexedGaussian:
    """Mock latent posterior: ``f(x_i) ~ N(mean[..., i], cov[..., i, j])`` for index inputs.

    Args:
        mean: Means of the ``M`` points, ``batch x M``.
        cov: Their covariance, ``batch x M x M`` (symmetric positive semi-definite).

    Example:
        >>> import torch
        >>> mock = IndexedGaussian(torch.zeros(3), torch.eye(3))
        >>> mock.cross_covariance(index_inputs(0, 2), index_inputs(1, 3))
        tensor([[0., 0.],
                [1., 0.]])
    """

    dim = 1
    """Inputs are ``... x N x 1``: the index of a point, as a float."""

    def __init__(self, mean: Tensor, cov: Tensor) -> None:
        self.mean, self.cov = mean, cov

    @property
    def batch_shape(self) -> torch.Size:
        """The batch shape of ``mean``."""
        return self.mean.shape[:-1]

    def _idx(self, X: Tensor) -> Tensor:
        return X[..., 0].round().long().to(self.mean.device)

    def marginals(self, X: Tensor) -> tuple[Tensor, Tensor]:
        """Means and variances at the indexed points, each ``batch x N``."""
        i = self._idx(X)
        b = torch.broadcast_shapes(i.shape[:-1], self.batch_shape)
        i = i.expand(*b, i.shape[-1])
        mean = self.mean.expand(*b, self.mean.shape[-1])
        var = torch.diagonal(self.cov, dim1=-2, dim2=-1).expand_as(mean)
        return mean.gather(-1, i), var.gather(-1, i)

    def cross_covariance(self, X1: Tensor, X2: Tensor) -> Tensor:
        """Rows ``X1`` and columns ``X2`` of the covariance, ``batch x N x K``."""
        i1, i2 = self._idx(X1), self._idx(X2)
        b = torch.broadcast_shapes(i1.shape[:-1], i2.shape[:-1], self.batch_shape)
        M = self.cov.shape[-1]
        cov = self.cov.expand(*b, M, M)
        i1 = i1.expand(*b, i1.shape[-1])
        i2 = i2.expand(*b, i2.shape[-1])
        rows = cov.gather(-2, i1[..., :, None].expand(*b, i1.shape[-1], M))
        return rows.gather(-1, i2[..., None, :].expand(*b, i1.shape[-1], i2.shape[-1]))

    def posterior(self, X: Tensor) -> MultivariateNormal:
        """The joint Gaussian at the indexed points (lazily factorised), ``batch x N``."""
        return joint_posterior(self, X)


class MinimalPosterior:
    """Only ``marginals`` and ``cross_covariance`` of another model, nothing else.

    No ``dim``, ``batch_shape``, ``cross_covariance_with`` or ``posterior``: what the
    acquisition functions must cope with at the least.

    Args:
        model: The model whose two methods are forwarded.
    """

    def __init__(self, model: LatentPosterior) -> None:
        self._model = model

    def marginals(self, X: Tensor) -> tuple[Tensor, Tensor]:
        """``model.marginals(X)``."""
        return self._model.marginals(X)

    def cross_covariance(self, X1: Tensor, X2: Tensor) -> Tensor:
        """``model.cross_covariance(X1, X2)``."""
        return self._model.cross_covariance(X1, X2)


def random_indexed_gaussian(
    M: int,
    batch_shape: tuple[int, ...] = (),
    seed: int = 0,
    dtype: torch.dtype = torch.float64,
    device: torch.device | str | None = None,
    n_obs: int = 5,
    outputscale: float = 4.0,
) -> IndexedGaussian:
    """A GP posterior on ``M`` random 2-D points after ``n_obs`` noisy pseudo-observations.

    RBF kernel (lengthscale 1, variance ``outputscale``) on points uniform in ``[-2, 2]^2``,
    conditioned on ``n_obs`` of them observed with unit noise at values ``N(0, 4)``; a jitter of
    ``1e-9`` on the diagonal. Computed in float64 from a seeded generator, then converted.

    Args:
        M: Number of points.
        batch_shape: Independent posteriors, each on its own points.
        seed: Seeds the points, the observed subset and the values.
        dtype: The mock's dtype.
        device: The mock's device.
        n_obs: Observed points (at most ``M``).
        outputscale: Prior variance.

    Returns:
        The mock, batch shape ``batch_shape``, over ``M`` points.
    """
    f64 = torch.float64
    n_obs = min(n_obs, M)
    g = torch.Generator().manual_seed(seed)
    P = torch.rand(*batch_shape, M, 2, generator=g, dtype=f64) * 4 - 2
    Kxx = outputscale * torch.exp(-0.5 * torch.cdist(P, P).square())
    idx = torch.randperm(M, generator=g)[:n_obs]
    Koo = Kxx[..., idx, :][..., :, idx] + torch.eye(n_obs, dtype=f64)
    Kxo = Kxx[..., :, idx]
    z = torch.randn(*batch_shape, n_obs, generator=g, dtype=f64) * 2
    A = torch.linalg.solve(Koo, Kxo.transpose(-1, -2)).transpose(-1, -2)  # M x n_obs
    mean = (A @ z.unsqueeze(-1)).squeeze(-1)
    cov = Kxx - A @ Kxo.transpose(-1, -2) + 1e-9 * torch.eye(M, dtype=f64)
    return IndexedGaussian(mean.to(dtype=dtype, device=device), cov.to(dtype=dtype, device=device))


def index_inputs(
    start: int,
    stop: int,
    dtype: torch.dtype = torch.float64,
    device: torch.device | str | None = None,
) -> Tensor:
    """Inputs ``start, ..., stop - 1`` for :class:`IndexedGaussian`, ``(stop - start) x 1``."""
    return torch.arange(start, stop, dtype=dtype, device=device)[:, None]
