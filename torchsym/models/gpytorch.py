"""Any GPyTorch model as a :class:`~torchsym.models.base.LatentPosterior` (the adapter).

GPyTorch's dialect is ``model(X)`` in eval mode: a
:class:`~gpytorch.distributions.MultivariateNormal` over the latent ``f`` at ``X``.
:class:`GPyTorchPosterior` converts at the door: the marginals are that distribution's mean and
variance, the cross covariance of two sets of inputs the off-diagonal block of the joint
distribution at both, and ``posterior(X)`` the same distribution with its covariance held as a
:class:`~torchsym.models.posterior.PosteriorCovariance` (factorised with escalating jitter,
only when sampled). Only what is asked for is computed: the variances are the diagonal of the
lazy covariance, the cross-covariance the ``N x K`` block of the lazy joint covariance
(:func:`lazy_cross_block`), never the dense ``(N + K) x (N + K)`` matrix or its Cholesky.

The link (``Phi(f)`` or ``sigmoid(f)``) lives in a GPyTorch model's likelihood, which the model
does not hold: :class:`GPyTorchPosterior` reads it from a ``likelihood`` attribute where the model
has one (:func:`~torchsym.models.link.likelihood_link`) or a ``link`` attribute of the model,
else takes it from ``link=``. An
``ExactGP`` is a regression model (a Gaussian likelihood, no link): its latent ``f`` is scored as
a classifier's only with an explicit ``link=``. :func:`~torchsym.models.adapt.as_latent_posterior`
is the one door the acquisition functions call.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from gpytorch.distributions import MultivariateNormal
from torch import Tensor

from torchsym.errors import InputDataError
from torchsym.models.link import Link, likelihood_link, resolve_link
from torchsym.models.noise import model_label_noise
from torchsym.models.posterior import posterior_mvn

__all__ = ["GPyTorchPosterior", "lazy_cross_block"]


def lazy_cross_block(
    joint: Callable[[Tensor], MultivariateNormal],
    X1: Tensor,
    X2: Tensor,
    model_batch: torch.Size,
) -> Tensor:
    """``Cov[f(X1), f(X2)]`` as the off-diagonal block of the lazy joint posterior at both.

    When ``X2`` is unbatched and so is the model, a batch of ``X1`` (``b x q x d``, BoTorch's
    t-batches) is flattened into one set of ``b q`` inputs first, so that the reference side is
    evaluated once rather than ``b`` times.

    Args:
        joint: ``X -> MultivariateNormal`` over ``f(X)`` (the model's posterior).
        X1: ``batch x N x d`` (or ``N x d``).
        X2: ``batch x K x d`` (or ``K x d``).
        model_batch: The model's batch shape.

    Returns:
        ``batch x N x K``.
    """
    if X2.dim() == 2 and X1.dim() > 2 and len(model_batch) == 0:
        flat = lazy_cross_block(joint, X1.reshape(-1, X1.shape[-1]), X2, model_batch)
        return flat.reshape(*X1.shape[:-1], X2.shape[-2])
    batch = torch.broadcast_shapes(X1.shape[:-2], X2.shape[:-2], model_batch)
    n = X1.shape[-2]
    X1 = X1.expand(*batch, *X1.shape[-2:])
    X2 = X2.to(X1).expand(*batch, *X2.shape[-2:])
    with torch.no_grad():
        out = joint(torch.cat([X1, X2], dim=-2))  # batch x (N + K), lazy
        return out.lazy_covariance_matrix[..., :n, n:].to_dense()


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
        link: The link of its labels, where ``model.likelihood`` does not tell it. The
            attribute ``link`` is ``None`` when neither does; the acquisition functions refuse
            such a model (:class:`~torchsym.errors.UnknownLinkError`).

    Raises:
        UnknownLinkError: For a ``link`` not in :data:`~torchsym.models.link.LINKS`, or one that
            contradicts the model's likelihood (a ``ValueError``).

    Example:
        >>> import torch
        >>> from torchsym.models.gp_classifier import GPSymbolClassifier
        >>> X = torch.tensor([[0.0], [2.0]], dtype=torch.float64)
        >>> clf = GPSymbolClassifier(iterations=5).fit(X, torch.tensor([1.0, 0.0]).double())
        >>> post = GPyTorchPosterior(clf.gp)
        >>> post.cross_covariance(torch.zeros(3, 1).double(), torch.ones(4, 1).double()).shape
        torch.Size([3, 4])
    """

    def __init__(self, model: torch.nn.Module, link: Link | None = None) -> None:
        super().__init__()
        self.model = model
        found = getattr(model, "link", None) or likelihood_link(getattr(model, "likelihood", None))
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
        X = self._inputs()
        return None if X is None else int(X.shape[-1])

    @property
    def batch_shape(self) -> torch.Size:
        """The model's batch shape, where it reveals it (else ``()``).

        The broadcast of what its parts say: the inducing points (or training inputs), the
        variational distribution, the mean and the kernel, so that shared inducing points with
        a batched variational distribution read as batched.
        """
        X = self._inputs()
        shapes = [torch.Size(()) if X is None else X.shape[:-2]]
        strategy = getattr(self.model, "variational_strategy", None)
        parts = (
            getattr(strategy, "_variational_distribution", None),
            getattr(self.model, "mean_module", None),
            getattr(self.model, "covar_module", None),
        )
        for part in parts:
            shape = getattr(part, "batch_shape", None)
            if isinstance(shape, torch.Size):
                shapes.append(shape)
        return torch.broadcast_shapes(*shapes)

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
        return lazy_cross_block(self._posterior, X1, X2, self.batch_shape)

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
