"""Any GPyTorch model as a :class:`~torchsym.models.base.LatentPosterior` (the adapter).

GPyTorch's dialect is ``model(X)`` in eval mode: a
:class:`~gpytorch.distributions.MultivariateNormal` over the latent ``f`` at ``X``.
:class:`GPyTorchPosterior` converts at the door: the marginals are that distribution's mean and
variance, the cross covariance of two sets of inputs the off-diagonal block of the joint
distribution at both, and ``posterior(X)`` the same distribution with its covariance held as a
:class:`~torchsym.models.posterior.PosteriorCovariance` (factorised with escalating jitter,
only when sampled). :func:`as_latent_posterior` is what the acquisition functions call on
whatever model they are given.
"""

from __future__ import annotations

from typing import Any, cast

import gpytorch
import torch
from gpytorch.distributions import MultivariateNormal
from torch import Tensor

from torchsym.errors import InputDataError
from torchsym.models.base import LatentPosterior
from torchsym.models.posterior import posterior_mvn

__all__ = ["GPyTorchPosterior", "as_latent_posterior"]


class GPyTorchPosterior(torch.nn.Module):
    """Adapter giving a GPyTorch model the :class:`~torchsym.models.base.LatentPosterior` interface.

    ``marginals(X)`` reads the mean and variance of ``model(X)``; ``cross_covariance(X1, X2)``
    evaluates ``model`` once at the concatenated inputs ``[X1, X2]`` (``batch x (N + K) x d``)
    and returns the off-diagonal block of its covariance. The model must be in eval mode
    (``model.eval()``): in train mode GPyTorch returns a different distribution (the prior
    for an ``ExactGP``), so the adapter refuses rather than silently scoring the wrong thing.
    It sees the model's own input space: a
    :class:`~torchsym.models.gp_classifier.GPSymbolClassifier`'s ``gp`` works on standardised
    features when ``loc`` / ``scale`` are set.

    Args:
        model: A GPyTorch ``ApproximateGP`` or ``ExactGP`` (anything whose call returns a
            :class:`~gpytorch.distributions.MultivariateNormal` over the latent ``f``).

    Example:
        >>> import torch
        >>> from torchsym.models.gp_classifier import GPSymbolClassifier
        >>> X = torch.tensor([[0.0], [2.0]], dtype=torch.float64)
        >>> clf = GPSymbolClassifier(iterations=5).fit(X, torch.tensor([1.0, 0.0]).double())
        >>> post = GPyTorchPosterior(clf.gp)
        >>> post.cross_covariance(torch.zeros(3, 1).double(), torch.ones(4, 1).double()).shape
        torch.Size([3, 4])
    """

    def __init__(self, model: torch.nn.Module) -> None:
        super().__init__()
        self.model = model

    @property
    def dim(self) -> int | None:
        """The feature dimension ``d``, where the model reveals it (else ``None``)."""
        X = self._inputs()
        return None if X is None else int(X.shape[-1])

    @property
    def batch_shape(self) -> torch.Size:
        """The model's batch shape, where it reveals it (else ``()``)."""
        X = self._inputs()
        return torch.Size(()) if X is None else X.shape[:-2]

    def _inputs(self) -> Tensor | None:
        strategy = getattr(self.model, "variational_strategy", None)
        if strategy is not None and hasattr(strategy, "inducing_points"):
            return strategy.inducing_points
        train = getattr(self.model, "train_inputs", None)
        if train:
            return train[0]
        return None

    def _posterior(self, X: Tensor) -> MultivariateNormal:
        if self.model.training:
            raise InputDataError(
                "GPyTorchPosterior: the GPyTorch model is in train mode; call model.eval() "
                "so that model(X) is the posterior"
            )
        with torch.no_grad():
            return self.model(X)

    def marginals(self, X: Tensor) -> tuple[Tensor, Tensor]:
        """Posterior mean and variance of the latent ``f``.

        Args:
            X: Inputs, ``batch x N x d`` (or ``N x d``).

        Returns:
            ``(mean, variance)``, each ``batch x N``.

        Raises:
            InputDataError: If the model is in train mode (a ``ValueError``).
        """
        out = self._posterior(X)
        return out.mean, out.variance

    def cross_covariance(self, X1: Tensor, X2: Tensor) -> Tensor:
        """Posterior covariance of the latent values at two sets of inputs.

        Args:
            X1: Inputs, ``batch x N x d`` (or ``N x d``).
            X2: Inputs, ``batch x K x d`` (or ``K x d``).

        Returns:
            ``Cov[f(X1), f(X2)]``, ``batch x N x K``.

        Raises:
            InputDataError: If the model is in train mode (a ``ValueError``).
        """
        batch = torch.broadcast_shapes(X1.shape[:-2], X2.shape[:-2])
        n = X1.shape[-2]
        X1 = X1.expand(*batch, *X1.shape[-2:])
        X2 = X2.to(X1).expand(*batch, *X2.shape[-2:])
        joint = self._posterior(torch.cat([X1, X2], dim=-2))  # batch x (N + K)
        return joint.lazy_covariance_matrix[..., :n, n:].to_dense()

    def posterior(self, X: Tensor) -> MultivariateNormal:
        """The model's joint posterior at ``X``, its covariance factorised only when needed.

        Mean and variance are those of :meth:`marginals`; the ``N x N`` covariance is that of
        ``model(X)`` (GPyTorch's jitter on the diagonal included), densified and held as a
        :class:`~torchsym.models.posterior.PosteriorCovariance`, so that sampling a few
        thousand points factorises it exactly (Cholesky with escalating jitter) instead of
        GPyTorch's Lanczos approximation above 800 points.

        Args:
            X: Inputs, ``batch x N x d`` (or ``N x d``).

        Returns:
            A ``MultivariateNormal``, batch shape ``batch``, event shape ``N``.

        Raises:
            InputDataError: If the model is in train mode (a ``ValueError``).
        """
        out = self._posterior(X)
        with torch.no_grad():
            cov = out.lazy_covariance_matrix.to_dense()
        return posterior_mvn(out.mean, cov, out.variance)


def as_latent_posterior(model: Any) -> LatentPosterior:
    """``model`` itself if it has ``marginals`` and ``cross_covariance``, else wrapped.

    The acquisition functions need only those two methods, so an object that lacks the
    protocol's ``posterior`` is accepted as it is.

    Args:
        model: A :class:`~torchsym.models.gp_classifier.GPSymbolClassifier`, any
            :class:`~torchsym.models.base.LatentPosterior`, or a GPyTorch model (wrapped in
            :class:`GPyTorchPosterior`).

    Returns:
        The model as a latent posterior.

    Raises:
        TypeError: For anything else.
    """
    if hasattr(model, "marginals") and hasattr(model, "cross_covariance"):
        return cast(LatentPosterior, model)
    if isinstance(model, gpytorch.models.GP):
        return GPyTorchPosterior(model)
    raise TypeError(
        "model must provide marginals(X) and cross_covariance(X1, X2) or be a GPyTorch model, "
        f"got {type(model).__name__}"
    )
