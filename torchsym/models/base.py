"""What torchsym needs of a model: the Gaussian posterior of the latent ``f``, and input checks.

A symbol model is ``P(y = 1 | x) = Phi(f(x))`` with a Gaussian posterior over the latent ``f``
given the labels ``D`` (``ARCHITECTURE.md``, *Symbol model*). Everything downstream (the
acquisition functions of :mod:`torchsym.acquisition`, the learner) talks to a model through
:class:`LatentPosterior`: the marginals of ``f``, the covariance between two sets of inputs, and
the joint posterior as a :class:`~gpytorch.distributions.MultivariateNormal`.

Shapes (glossary letters): inputs ``batch x N x d`` (or ``N x d``, shared by every batch member),
``batch`` the model's batch shape broadcast with that of the inputs; a model with
``batch_shape = (R,)`` holds ``R`` independent posteriors.

Besides the three methods, a model may reveal (read through the helpers below, with fallbacks):

* ``dim``: the feature dimension ``d`` (or ``train_X`` of shape ``... x n x d``), so that inputs
  of the wrong width are refused with a message rather than a shape error deep inside;
* ``batch_shape``: its batch shape (default ``()``);
* ``cross_covariance_with(X2)``: a function ``X1 -> Cov[f(X1), f(X2)]`` with the ``X2`` side done
  once, which the global criterion uses to score many chunks of candidates against one reference
  set.

:class:`~torchsym.models.gp_classifier.GPSymbolClassifier` implements all of it;
:class:`~torchsym.models.gpytorch.GPyTorchPosterior` adapts any GPyTorch model; the mock posteriors
and the conformance test case of :mod:`torchsym.testing` check a third party's model by the same
cases as ours.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import torch
from gpytorch.distributions import MultivariateNormal
from torch import Tensor

from torchsym.errors import InputDataError

__all__ = [
    "LatentPosterior",
    "check_features",
    "check_labels",
    "cross_covariance_fn",
    "joint_moments",
    "model_batch_shape",
    "model_dim",
    "reveals_unbatched",
]


@runtime_checkable
class LatentPosterior(Protocol):
    """The Gaussian posterior of the latent ``f`` of a probit classifier (or ``R`` of them).

    The acquisition functions call :meth:`marginals` and :meth:`cross_covariance` only (and
    ``cross_covariance_with`` where a model has it); :meth:`posterior` is the joint distribution
    for everything else (samples, log densities). The three must describe the same Gaussian:
    ``posterior(X).mean`` and ``.variance`` equal :meth:`marginals`, and ``posterior(X)``'s
    covariance equals ``cross_covariance(X, X)`` off the diagonal (a model may add a jitter on
    the diagonal, as GPyTorch does); :class:`torchsym.testing.LatentPosteriorTestCase` checks it.
    """

    def marginals(self, X: Tensor) -> tuple[Tensor, Tensor]:
        """Posterior mean and variance of ``f`` at each input.

        Args:
            X: Inputs, ``batch x N x d`` (or ``N x d``).

        Returns:
            ``(mean, variance)``, each ``batch x N``.
        """
        ...

    def cross_covariance(self, X1: Tensor, X2: Tensor) -> Tensor:
        """Posterior covariance of ``f`` between two sets of inputs.

        Args:
            X1: Inputs, ``batch x N x d`` (or ``N x d``).
            X2: Inputs, ``batch x K x d`` (or ``K x d``).

        Returns:
            ``Cov[f(X1), f(X2)]``, ``batch x N x K``.
        """
        ...

    def posterior(self, X: Tensor) -> MultivariateNormal:
        """The joint posterior of ``f`` at the inputs, factorised only when needed.

        Args:
            X: Inputs, ``batch x N x d`` (or ``N x d``).

        Returns:
            A ``MultivariateNormal`` with batch shape ``batch`` and event shape ``N``.
        """
        ...


def model_dim(model: object) -> int | None:
    """The feature dimension ``d`` a model reveals (``dim``, else ``train_X``), or ``None``."""
    d = getattr(model, "dim", None)
    if isinstance(d, int):
        return d
    X = getattr(model, "train_X", None)
    if isinstance(X, Tensor):
        return int(X.shape[-1])
    return None


def model_batch_shape(model: object) -> torch.Size:
    """The batch shape a model reveals (``batch_shape``), ``()`` if none or not yet known."""
    try:
        return torch.Size(getattr(model, "batch_shape", ()))
    except RuntimeError:  # e.g. an unfitted classifier (NotFittedError is a RuntimeError)
        return torch.Size(())


def joint_moments(model: LatentPosterior, X: Tensor) -> tuple[Tensor, Tensor]:
    """Mean and covariance of ``f(X)``, the model's own marginal variances on the diagonal.

    Args:
        model: The posterior.
        X: Inputs, ``batch x N x d`` (or ``N x d``).

    Returns:
        ``(mean, covariance)``: ``batch x N`` and ``batch x N x N`` (a new tensor).
    """
    mean, var = model.marginals(X)
    cov = model.cross_covariance(X, X).clone()
    cov.diagonal(dim1=-2, dim2=-1).copy_(var.expand(cov.shape[:-1]))
    return mean, cov


def reveals_unbatched(model: object) -> bool:
    """Whether a model says its batch shape is ``()`` (so batched inputs may be flattened).

    One that does not say may be batched (e.g. :class:`~torchsym.testing.MinimalPosterior`
    around a batched classifier): its inputs' batch dimensions are left as they are.
    """
    return hasattr(model, "batch_shape") and len(model_batch_shape(model)) == 0


def cross_covariance_fn(model: LatentPosterior, X2: Tensor) -> Callable[[Tensor], Tensor]:
    """``X1 -> Cov[f(X1), f(X2)]`` (``batch x N x K``), through ``cross_covariance_with`` if any.

    Args:
        model: The posterior.
        X2: The fixed side, ``batch x K x d`` (or ``K x d``).

    Returns:
        A function of ``X1`` (``batch x N x d`` or ``N x d``).
    """
    with_ref = getattr(model, "cross_covariance_with", None)
    if with_ref is not None:
        return with_ref(X2)
    return lambda X1: model.cross_covariance(X1, X2)


def check_features(X: Tensor, name: str = "X", d: int | None = None) -> Tensor:
    """Validate a feature tensor ``... x n x d``: finite, at least 2-D, width ``d``.

    Args:
        X: The features.
        name: The argument's name, for the messages.
        d: The expected feature dimension (any if ``None``).

    Returns:
        ``X`` itself.

    Raises:
        TypeError: If ``X`` is not a tensor.
        InputDataError: Naming the argument, with the shape found and expected (a
            ``ValueError``).
    """
    if not isinstance(X, Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(X).__name__}")
    if X.dim() < 2:
        raise InputDataError(f"{name} must have shape (... x n x d), got {tuple(X.shape)}")
    if X.shape[-1] == 0:
        raise InputDataError(f"{name} has no features (shape {tuple(X.shape)})")
    if d is not None and X.shape[-1] != d:
        raise InputDataError(
            f"{name} has feature dimension {X.shape[-1]}, expected {d} (shape {tuple(X.shape)})"
        )
    if not torch.isfinite(X).all():
        bad = (~torch.isfinite(X)).nonzero()[0].tolist()
        raise InputDataError(f"{name} contains NaN or inf (first at index {bad})")
    return X


def check_labels(y: Tensor, X: Tensor, name: str = "y") -> Tensor:
    """Validate labels ``... x n`` in {0, 1} matching ``X`` (``... x n x d``).

    Args:
        y: The labels.
        X: The features they label.
        name: The argument's name, for the messages.

    Returns:
        ``y`` itself.

    Raises:
        TypeError: If ``y`` is not a tensor.
        InputDataError: Naming the argument (a ``ValueError``).
    """
    if not isinstance(y, Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(y).__name__}")
    if y.shape != X.shape[:-1]:
        raise InputDataError(f"{name} has shape {tuple(y.shape)}, expected {tuple(X.shape[:-1])}")
    if not ((y == 0) | (y == 1)).all():
        vals = sorted({float(v) for v in y.flatten().tolist()} - {0.0, 1.0})[:5]
        raise InputDataError(f"{name} must contain only labels 0 and 1, found {vals}")
    return y
