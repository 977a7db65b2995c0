r"""The joint latent posterior as a ``MultivariateNormal`` that is factorised only when needed.

``posterior(X)`` of a :class:`~torchsym.models.base.LatentPosterior` is a GPyTorch
:class:`~gpytorch.distributions.MultivariateNormal` over a :class:`PosteriorCovariance`, a
``linear_operator`` (as GPyTorch's own posteriors are) holding the dense ``batch x N x N``
covariance. Building it needs no factorisation: the mean, the variance and
``covariance_matrix`` are read directly. Only sampling and log densities factorise it, by
:func:`safe_cholesky`: a Cholesky factor with escalating jitter, as GPyTorch's
``psd_safe_cholesky``, but relative to the size of the diagonal, silent, and always exact
Cholesky (never Lanczos) whatever ``N``.

Why: the posterior covariance of a variational GP, ``k(X, X) + W^T (S - I) W`` (see
:mod:`torchsym.models.gp_classifier`), is positive definite in exact arithmetic, but its
smallest eigenvalues are round-off: in float32 on a few hundred points they reach ``-1e-5``
relative to the diagonal, and a plain Cholesky factorisation (``torch.distributions``, or a
GPyTorch ``MultivariateNormal`` over a dense tensor, which factorise at construction) fails.
A jitter of ``1e-6, 1e-5, ...`` times the mean diagonal (``1e-8, ...`` in float64) is added
only to the batch members whose factorisation fails, up to :data:`MAX_TRIES` times.
"""

from __future__ import annotations

from typing import Protocol

import gpytorch
import torch
from gpytorch.distributions import MultivariateNormal
from linear_operator.operators import (
    CholLinearOperator,
    DenseLinearOperator,
    TriangularLinearOperator,
)
from linear_operator.utils.memoize import cached
from torch import Tensor

from torchsym.errors import InputDataError, NumericalError

__all__ = [
    "MAX_TRIES",
    "PosteriorCovariance",
    "joint_posterior",
    "posterior_mvn",
    "safe_cholesky",
]

MAX_TRIES = 5
"""Jitter escalations in :func:`safe_cholesky` (relative jitter up to ``1e-2`` in float32)."""

_FIRST_JITTER = {torch.float64: 1e-8}
"""First jitter relative to the mean diagonal, by dtype; ``1e-6`` for the others."""


def safe_cholesky(A: Tensor, max_tries: int = MAX_TRIES) -> Tensor:
    """Lower Cholesky factor of symmetric ``A``, adding jitter to the diagonal where needed.

    Tries ``A`` itself first; a batch member whose factorisation fails gets
    ``j * mean(diag A)`` added to its diagonal, ``j = 1e-6, 1e-5, ...`` (``1e-8, ...`` in
    float64), until it succeeds.

    Args:
        A: Symmetric positive semi-definite matrices, ``batch x N x N``.
        max_tries: Jitter escalations before giving up.

    Returns:
        ``L`` with ``L L^T = A + diag(jitter)``, ``batch x N x N``.

    Raises:
        InputDataError: If ``A`` holds NaN or inf.
        NumericalError: If ``A`` is not positive definite even with the largest jitter.

    Example:
        >>> import torch
        >>> A = torch.ones(3, 3, dtype=torch.float64)  # rank one: plain Cholesky fails
        >>> L = safe_cholesky(A)
        >>> bool((L @ L.mT - A).abs().max() < 1e-6)
        True
    """
    L, info = torch.linalg.cholesky_ex(A)
    if not info.any():
        return L
    if not torch.isfinite(A).all():
        raise InputDataError("covariance contains NaN or inf: cannot factorise it")
    first = _FIRST_JITTER.get(A.dtype, 1e-6)
    scale = A.diagonal(dim1=-2, dim2=-1).abs().mean(-1)  # batch
    eye = torch.eye(A.shape[-1], dtype=A.dtype, device=A.device)
    jitter = torch.zeros_like(scale)
    for i in range(max_tries):
        jitter = torch.where(info > 0, first * 10**i * scale, jitter)  # only where it failed
        L, info = torch.linalg.cholesky_ex(A + jitter[..., None, None] * eye)
        if not info.any():
            return L
    largest = first * 10 ** (max_tries - 1)
    raise NumericalError(
        f"covariance is not positive definite even with a jitter of {largest:.0e} times its "
        "mean diagonal"
    )


class PosteriorCovariance(DenseLinearOperator):
    """A dense posterior covariance, ``batch x N x N``, factorised by :func:`safe_cholesky`.

    A :class:`~linear_operator.operators.DenseLinearOperator` whose Cholesky factor (cached),
    root decomposition (always that Cholesky factor, exact for any ``N``) and
    ``inv_quad_logdet`` (what ``log_prob`` calls; always through that factor) escalate jitter
    where the matrix is only positive semi-definite up to round-off.

    Args:
        tsr: The symmetric covariance, ``batch x N x N``.
    """

    def _choose_root_method(self) -> str:
        return "cholesky"

    @cached(name="cholesky")
    def _cholesky(self, upper: bool | None = False) -> TriangularLinearOperator:
        L = safe_cholesky(self.tensor)
        return TriangularLinearOperator(L.mT if upper else L, upper=bool(upper))

    def inv_quad_logdet(
        self,
        inv_quad_rhs: Tensor | None = None,
        logdet: bool | None = False,
        reduce_inv_quad: bool | None = True,
    ) -> tuple[Tensor | None, Tensor | None]:
        """``(R^T A^-1 R, log |A|)`` through the jittered Cholesky factor, for any ``N``."""
        return CholLinearOperator(self.cholesky()).inv_quad_logdet(
            inv_quad_rhs=inv_quad_rhs, logdet=logdet, reduce_inv_quad=reduce_inv_quad
        )


def posterior_mvn(
    mean: Tensor, covariance: Tensor, variance: Tensor | None = None
) -> MultivariateNormal:
    """A ``MultivariateNormal(mean, PosteriorCovariance(covariance))``, not factorised.

    The covariance is symmetrised, its diagonal replaced by ``variance`` when given (so that
    ``.variance`` is the model's own marginal variance), and the diagonal clamped at GPyTorch's
    ``settings.min_variance`` (which GPyTorch would otherwise do with a warning on every
    ``.variance``).

    Args:
        mean: ``batch x N``.
        covariance: ``batch x N x N``.
        variance: Optional marginal variances, ``batch x N``.

    Returns:
        The distribution, batch shape ``batch``, event shape ``N``.
    """
    C = (covariance + covariance.mT) / 2  # a new tensor: the diagonal may be written
    diag = C.diagonal(dim1=-2, dim2=-1)
    if variance is not None:
        diag.copy_(variance.expand_as(diag))
    diag.clamp_(min=gpytorch.settings.min_variance.value(C.dtype))
    return MultivariateNormal(mean, PosteriorCovariance(C))


class _MarginalsAndCovariance(Protocol):
    def marginals(self, X: Tensor) -> tuple[Tensor, Tensor]: ...

    def cross_covariance(self, X1: Tensor, X2: Tensor) -> Tensor: ...


def joint_posterior(model: _MarginalsAndCovariance, X: Tensor) -> MultivariateNormal:
    """``posterior(X)`` from a model's ``marginals`` and ``cross_covariance`` (one way to write it).

    The mean and the diagonal come from ``model.marginals(X)``, the rest of the covariance from
    ``model.cross_covariance(X, X)``: exactly the numbers the acquisition functions see. A
    plug-in model may implement ``posterior = joint_posterior`` this way.

    Args:
        model: Anything with ``marginals`` and ``cross_covariance``.
        X: Inputs, ``batch x N x d`` (or ``N x d``).

    Returns:
        A lazily factorised ``MultivariateNormal``, batch shape ``batch``, event shape ``N``
        (see :func:`posterior_mvn`).
    """
    mean, var = model.marginals(X)
    cov = model.cross_covariance(X, X)
    return posterior_mvn(mean, cov.expand(*mean.shape, mean.shape[-1]), var)
