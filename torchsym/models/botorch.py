"""A BoTorch ``Model`` as a :class:`~torchsym.models.base.LatentPosterior`, passed as it is.

BoTorch's dialect is ``model.posterior(X)``: a ``botorch.posteriors.GPyTorchPosterior`` whose
``distribution`` is a GPyTorch ``MultivariateNormal`` over the latent ``f`` at ``X`` (input
transforms applied, eval mode set by BoTorch itself). :class:`BoTorchPosterior` reads the
marginals from it, and the cross-covariance of two sets of inputs as the off-diagonal block of
the posterior at both, sliced from the *lazy* covariance, so that only ``N x K`` numbers are
computed (never the dense ``(N + K) x (N + K)`` matrix or its Cholesky). The link is read
from ``model.likelihood`` (:func:`~torchsym.models.link.likelihood_link`: a
``BernoulliLikelihood`` is probit); a regression model such as ``SingleTaskGP`` (a Gaussian
likelihood) has none and needs ``link=`` to be scored as a classifier's latent.

Nothing here imports BoTorch: :func:`is_botorch_model` tells a BoTorch model by its classes.
The BoTorch *acquisition functions* built on our criteria are in
:mod:`torchsym.integrations.botorch`.
"""

from __future__ import annotations

from typing import Any

import torch
from gpytorch.distributions import MultivariateNormal
from torch import Tensor

from torchsym.errors import InputDataError
from torchsym.models.gpytorch import lazy_cross_block
from torchsym.models.link import Link, likelihood_link, resolve_link
from torchsym.models.noise import model_label_noise
from torchsym.models.posterior import posterior_mvn

__all__ = ["BoTorchPosterior", "is_botorch_model"]


def is_botorch_model(model: object) -> bool:
    """Whether ``model`` is a ``botorch.models.model.Model`` (by class, without importing it)."""
    return any(
        c.__name__ == "Model" and c.__module__ == "botorch.models.model"
        for c in type(model).__mro__
    )


class BoTorchPosterior(torch.nn.Module):
    """Adapter giving a BoTorch ``Model`` the :class:`~torchsym.models.base.LatentPosterior` calls.

    Args:
        model: A single-output BoTorch model (``num_outputs == 1``) whose posterior is a
            Gaussian over the latent ``f`` (e.g. ``SingleTaskVariationalGP`` with a
            ``BernoulliLikelihood``).
        link: The link, where the model's likelihood does not tell it (``None``: read it;
            the attribute ``link`` is ``None`` when it cannot be told, and
            :func:`~torchsym.models.adapt.as_latent_posterior` refuses such a model).

    Raises:
        InputDataError: For a multi-output model (a ``ValueError``).
        UnknownLinkError: For a ``link`` that contradicts the likelihood.
    """

    def __init__(self, model: Any, link: Link | None = None) -> None:
        super().__init__()
        outputs = getattr(model, "num_outputs", 1)
        if outputs != 1:
            raise InputDataError(
                f"{type(model).__name__} has num_outputs={outputs}; a symbol is one binary "
                "label: give one single-output model per symbol"
            )
        self.model = model
        found = likelihood_link(getattr(model, "likelihood", None))
        self.link: Link | None = (
            resolve_link(found, link, type(model).__name__) if link is not None else found
        )

    @property
    def label_noise(self) -> float | Tensor:
        """The wrapped model's flip rate (its ``label_noise``, else its likelihood's), else 0."""
        return model_label_noise(self.model)

    @property
    def dim(self) -> int | None:
        """The feature dimension ``d``, where the model reveals it (else ``None``)."""
        train = getattr(self.model, "train_inputs", None)
        if train:
            return int(train[0].shape[-1])
        inner = getattr(self.model, "model", None)
        strategy = getattr(inner, "variational_strategy", None)
        Z = getattr(strategy, "inducing_points", None)
        return None if Z is None else int(Z.shape[-1])

    @property
    def batch_shape(self) -> torch.Size:
        """The model's batch shape (BoTorch's ``batch_shape``; ``()`` where it has none)."""
        try:
            return torch.Size(self.model.batch_shape)
        except (AttributeError, NotImplementedError):
            return torch.Size(())

    def _joint(self, X: Tensor) -> MultivariateNormal:
        with torch.no_grad():
            return self.model.posterior(X).distribution

    def marginals(self, X: Tensor) -> tuple[Tensor, Tensor]:
        """Posterior mean and variance of ``f``.

        Args:
            X: ``batch x N x d`` (or ``N x d``).

        Returns:
            ``(mean, variance)``, each ``batch x N``.
        """
        with torch.no_grad():
            post = self.model.posterior(X)
            return post.mean.squeeze(-1), post.variance.squeeze(-1)

    def cross_covariance(self, X1: Tensor, X2: Tensor) -> Tensor:
        """``Cov[f(X1), f(X2)]``, ``batch x N x K``, from the lazy joint posterior.

        Args:
            X1: ``batch x N x d`` (or ``N x d``).
            X2: ``batch x K x d`` (or ``K x d``).
        """
        return lazy_cross_block(self._joint, X1, X2, self.batch_shape)

    def posterior(self, X: Tensor) -> MultivariateNormal:
        """The joint posterior at ``X``, its covariance held lazily factorised.

        Args:
            X: ``batch x N x d`` (or ``N x d``).

        Returns:
            A ``MultivariateNormal``, batch shape ``batch``, event shape ``N``.
        """
        out = self._joint(X)
        with torch.no_grad():
            return posterior_mvn(out.mean, out.lazy_covariance_matrix.to_dense(), out.variance)
