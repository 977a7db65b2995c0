"""The acquisition-function base class and the input check.

:class:`AcquisitionFunction` follows BoTorch's ``botorch/acquisition/acquisition.py``: a
:class:`torch.nn.Module` whose only abstract method is :meth:`~AcquisitionFunction.forward`,
``batch x N x d`` candidates in, ``batch x N`` scores out (higher: more worth asking about),
where ``batch`` is the model's batch shape broadcast with that of the inputs. The model is any
:class:`~torchsym.models.base.LatentPosterior` (or a GPyTorch model, wrapped by
:func:`~torchsym.models.adapt.as_latent_posterior`); inputs are checked in one place,
:func:`check_inputs`, whose messages name the argument and print the actual and the expected
shape.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import torch
from gpytorch.models import GP
from torch import Tensor

from torchsym.errors import InputDataError
from torchsym.models.adapt import as_latent_posterior
from torchsym.models.base import LatentPosterior, model_dim
from torchsym.models.link import Link
from torchsym.models.noise import model_label_noise

__all__ = ["AcquisitionFunction", "check_inputs"]


def check_inputs(X: Tensor, name: str, d: int | None, what: str = "pool") -> Tensor:
    """Validate ``batch x N x d`` inputs: a tensor, at least 2-D, width ``d``, non-empty, finite.

    Args:
        X: The inputs.
        name: The argument's name, for the messages.
        d: The expected feature dimension (any if ``None``).
        what: What the set is, for the message on an empty one (``"empty pool"``).

    Returns:
        ``X``, converted to the default dtype if it is not floating point.

    Raises:
        TypeError: If ``X`` is not a tensor.
        InputDataError: Naming ``name``, with the actual and expected shape, for a wrong rank
            or width, NaN / inf entries, or an empty set (a ``ValueError``).
    """
    if not isinstance(X, Tensor):
        hint = f" (torch.as_tensor({name}))" if hasattr(X, "__array__") else ""
        raise TypeError(f"{name} must be a torch.Tensor{hint}, got {type(X).__name__}")
    if X.dim() < 2:
        raise InputDataError(
            f"{name} must have shape (batch x N x d) or (N x d), got {tuple(X.shape)}"
        )
    if d is not None and X.shape[-1] != d:
        raise InputDataError(
            f"{name} has shape {tuple(X.shape)}, expected (... x {X.shape[-2]} x {d}): "
            f"feature dimension {X.shape[-1]} instead of {d}"
        )
    if X.shape[-2] == 0 or X.numel() == 0:
        raise InputDataError(f"{name}: empty {what} (shape {tuple(X.shape)})")
    if not X.is_floating_point():
        X = X.to(torch.get_default_dtype())
    if not torch.isfinite(X).all():
        bad = (~torch.isfinite(X)).nonzero()[0].tolist()
        raise InputDataError(
            f"{name} contains NaN or inf (first at index {bad}, shape {tuple(X.shape)})"
        )
    return X


class AcquisitionFunction(torch.nn.Module, ABC):
    """Abstract base: scores a pool of candidate situations.

    Subclasses implement :meth:`forward`; :meth:`_check_X` is the one place where inputs are
    validated. The model is registered as a submodule when it is one.

    Args:
        model: A :class:`~torchsym.models.gp_classifier.GPSymbolClassifier`, any object with
            ``marginals`` and ``cross_covariance``
            (:class:`~torchsym.models.base.LatentPosterior`), a GPyTorch or BoTorch model, or a
            fitted scikit-learn ``GaussianProcessClassifier``: whatever
            :func:`~torchsym.models.adapt.as_latent_posterior` accepts. ``self.model`` is the
            probit latent posterior it returns.
        link: ``"probit"`` or ``"logistic"`` where the model does not tell (``None``: read it
            from the model; see :mod:`torchsym.models.link`).

    Raises:
        UnknownLinkError: If the link cannot be told or contradicts the model (a
            ``ValueError``).

    The entropy criteria score the teacher's answers under the model's label noise
    (:attr:`label_noise`).
    """

    def __init__(self, model: LatentPosterior | GP | Any, *, link: Link | None = None) -> None:
        super().__init__()
        self.model = as_latent_posterior(model, link)

    @property
    def label_noise(self) -> float | Tensor:
        """The flip rate of the teacher's answers: the model's, read at each call.

        :func:`~torchsym.models.noise.model_label_noise` of :attr:`model`: its
        ``label_noise`` (e.g.
        :attr:`~torchsym.models.gp_classifier.GPSymbolClassifier.label_noise`, a float or
        one per batch member), else its likelihood's; 0 for a model that declares none.
        """
        return model_label_noise(self.model)

    @abstractmethod
    def forward(self, X: Tensor) -> Tensor:
        """Score candidates.

        Args:
            X: Candidates, ``batch x N x d`` (or ``N x d``).

        Returns:
            Scores, ``batch x N`` (higher: more informative).
        """

    def _check_X(self, X: Tensor, name: str = "X", what: str = "pool") -> Tensor:  # noqa: N802
        """Validate ``batch x N x d`` inputs against the model's feature dimension.

        Raises:
            TypeError: If ``X`` is not a tensor.
            InputDataError: See :func:`check_inputs` (a ``ValueError``).
        """
        return check_inputs(X, name, model_dim(self.model), what)
