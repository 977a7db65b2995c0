"""The one strategy registry: a strategy's name and the acquisition function it makes.

A strategy is a name (:data:`Strategy`, the choices in :data:`STRATEGIES`) that
:func:`make_acquisition` turns into an acquisition function for the current model:
``"random"`` (:class:`~torchsym.acquisition.random.RandomScore`, the baseline), ``"local"``
(:class:`~torchsym.acquisition.entropy.LocalEntropy`, the paper's eq. 4) and ``"global"``
(:class:`~torchsym.acquisition.entropy.GlobalEntropyReduction`, eqs. 2-3).
:func:`check_strategy` validates a name (from the command line, a session file).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, get_args

import torch
from gpytorch.models import GP
from torch import Tensor

from torchsym.acquisition.base import AcquisitionFunction
from torchsym.acquisition.entropy import GlobalEntropyReduction, LocalEntropy, Method
from torchsym.acquisition.random import RandomScore
from torchsym.errors import InputDataError, UnknownStrategyError
from torchsym.models.base import LatentPosterior

__all__ = ["STRATEGIES", "Strategy", "check_strategy", "make_acquisition"]

Strategy = Literal["random", "local", "global"]
"""The name of a query strategy."""

STRATEGIES: tuple[Strategy, ...] = get_args(Strategy)
"""The strategies :func:`make_acquisition` knows, in that order."""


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
    strategy = check_strategy(strategy)
    if strategy == "random":
        return RandomScore(model, generator=generator)
    if strategy == "local":
        return LocalEntropy(model)
    if reference_X is None:
        raise InputDataError("make_acquisition(): 'global' needs reference_X")
    return GlobalEntropyReduction(model, reference_X, method=method)
