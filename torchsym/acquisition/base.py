"""The acquisition-function base class, the input check, and the one strategy registry.

:class:`AcquisitionFunction` follows BoTorch's ``botorch/acquisition/acquisition.py``: a
:class:`torch.nn.Module` whose only abstract method is :meth:`~AcquisitionFunction.forward`,
``batch x N x d`` candidates in, ``batch x N`` scores out (higher: more worth asking about),
where ``batch`` is the model's batch shape broadcast with that of the inputs. The model is any
:class:`~torchsym.models.base.LatentPosterior` (or a GPyTorch model, wrapped by
:func:`~torchsym.models.gpytorch.as_latent_posterior`); inputs are checked in one place,
:func:`check_inputs`, whose messages name the argument and print the actual and the expected
shape.

The strategy registry: a strategy is a name (:data:`Strategy`, the choices in
:data:`STRATEGIES`) that :func:`make_acquisition` turns into an acquisition function for the
current model: ``"random"`` (:class:`~torchsym.acquisition.random.RandomScore`, the baseline),
``"local"`` (:class:`~torchsym.acquisition.entropy.LocalEntropy`, the paper's eq. 4) and
``"global"`` (:class:`~torchsym.acquisition.entropy.GlobalEntropyReduction`, eqs. 2-3).
:func:`check_strategy` validates a name from the command line.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import TYPE_CHECKING, Literal, get_args

import torch
from gpytorch.models import GP
from torch import Tensor

from torchsym.errors import InputDataError, UnknownStrategyError
from torchsym.models.base import LatentPosterior, model_dim
from torchsym.models.gpytorch import as_latent_posterior

if TYPE_CHECKING:
    from torchsym.acquisition.entropy import Method

__all__ = [
    "STRATEGIES",
    "AcquisitionFunction",
    "Strategy",
    "check_inputs",
    "check_strategy",
    "make_acquisition",
]

Strategy = Literal["random", "local", "global"]
"""The name of a query strategy."""

STRATEGIES: tuple[Strategy, ...] = get_args(Strategy)
"""The strategies :func:`make_acquisition` knows, in that order."""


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
        raise TypeError(f"{name} must be a torch.Tensor, got {type(X).__name__}")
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
            (:class:`~torchsym.models.base.LatentPosterior`), or a GPyTorch model (wrapped in
            :class:`~torchsym.models.gpytorch.GPyTorchPosterior`).
    """

    def __init__(self, model: LatentPosterior | GP) -> None:
        super().__init__()
        self.model = as_latent_posterior(model)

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


def check_strategy(name: str) -> Strategy:
    """``name`` as a :data:`Strategy`, if it is one.

    Args:
        name: A strategy name, e.g. from the command line.

    Returns:
        The name.

    Raises:
        UnknownStrategyError: Naming the choices (a ``ValueError``).

    Example:
        >>> check_strategy("global")
        'global'
    """
    for s in STRATEGIES:
        if name == s:
            return s
    raise UnknownStrategyError(f"unknown strategy {name!r}; expected one of {STRATEGIES}")


def make_acquisition(
    strategy: Strategy,
    model: LatentPosterior | GP,
    reference_X: Tensor | None = None,
    generator: torch.Generator | Sequence[torch.Generator] | None = None,
    method: Method = "closed_form",
) -> AcquisitionFunction:
    """The acquisition function of a named strategy for the current model.

    Args:
        strategy: ``"random"``, ``"local"`` or ``"global"`` (:data:`STRATEGIES`).
        model: The current model (batch shape ``batch``).
        reference_X: References for ``"global"``, ``K x d`` (or ``batch x K x d``).
        generator: Random generator for ``"random"``: one, or one per batch member (see
            :class:`~torchsym.acquisition.random.RandomScore`).
        method: The :class:`~torchsym.acquisition.entropy.GlobalEntropyReduction` method.

    Returns:
        The acquisition function.

    Raises:
        UnknownStrategyError: For an unknown strategy, naming the choices (a ``ValueError``).
        InputDataError: For ``"global"`` without references (a ``ValueError``).
    """
    # imported here: the implementations import this module for their base class
    from torchsym.acquisition.entropy import GlobalEntropyReduction, LocalEntropy
    from torchsym.acquisition.random import RandomScore

    strategy = check_strategy(strategy)
    if strategy == "random":
        return RandomScore(model, generator=generator)
    if strategy == "local":
        return LocalEntropy(model)
    if reference_X is None:
        raise InputDataError("make_acquisition(): 'global' needs reference_X")
    return GlobalEntropyReduction(model, reference_X, method=method)
