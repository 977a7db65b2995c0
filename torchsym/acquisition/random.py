"""Random scores: the baseline learner of the paper's experiments (Kulick et al., 2013, Sec. 4).

Every candidate gets an i.i.d. ``U(0, 1)`` score, so the best-scored one is a uniform choice
from the pool. The draws are reproducible through a :class:`torch.Generator`, and a batch of
``R`` runs can be given one generator per run: run ``r`` then draws exactly what an unbatched
:class:`RandomScore` with generator ``r`` would, so a batched learner makes the same choices as
``R`` separate ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from gpytorch.models import GP
from torch import Tensor

from torchsym.acquisition.base import AcquisitionFunction, check_inputs
from torchsym.errors import InputDataError, UnknownLinkError
from torchsym.models.adapt import as_latent_posterior
from torchsym.models.base import LatentPosterior, model_batch_shape

__all__ = ["RandomScore", "random_score"]

Generators = torch.Generator | Sequence[torch.Generator] | None
"""One generator, one per member of the leading batch dimension, or none (the global one)."""


class RandomScore(AcquisitionFunction):
    """I.i.d. ``U(0, 1)`` scores: the random learner of the paper's experiments.

    Args:
        model: The model (only its batch shape is used; may be ``None``).
        generator: Optional :class:`torch.Generator` for reproducible draws (drawn on the
            generator's device, then moved to that of ``X``), or a sequence of ``R``
            generators, one per member of the leading batch dimension ``R`` of the scores
            (see :func:`random_score`).

    Example:
        >>> import torch
        >>> g = torch.Generator().manual_seed(0)
        >>> RandomScore(None, g)(torch.zeros(4, 3)).shape
        torch.Size([4])
        >>> gs = [torch.Generator().manual_seed(r) for r in range(2)]
        >>> RandomScore(None, gs)(torch.zeros(2, 4, 3)).shape
        torch.Size([2, 4])
    """

    def __init__(
        self,
        model: LatentPosterior | GP | None = None,
        generator: Generators = None,
    ) -> None:
        torch.nn.Module.__init__(self)
        self.model = None if model is None else _batch_reader(model)
        self.generator = generator

    def forward(self, X: Tensor) -> Tensor:
        """Uniform scores, ``batch x N`` (``batch``: model's broadcast with ``X``'s).

        Args:
            X: Candidates, ``batch x N x d`` (or ``N x d``).

        Returns:
            Scores in ``[0, 1)``, ``batch x N``.
        """
        X = self._check_X(X)
        batch = torch.broadcast_shapes(X.shape[:-2], model_batch_shape(self.model))
        return random_score(X.expand(*batch, *X.shape[-2:]), self.generator)


def _batch_reader(model: LatentPosterior | GP | Any) -> Any:
    """The model as the criteria read it, or as it is where its link cannot be told.

    Random scores need only the batch shape, so a model whose link is unknown (an ``ExactGP``)
    is taken as it is rather than refused.
    """
    try:
        return as_latent_posterior(model)
    except UnknownLinkError:
        return model


def random_score(X: Tensor, generator: Generators = None) -> Tensor:
    """I.i.d. ``U(0, 1)`` scores for ``batch x N x d`` candidates: ``batch x N``.

    With a sequence of ``R`` generators, ``X`` must be ``R x ... x N x d``: row ``r`` is drawn
    from generator ``r`` exactly as ``random_score(X[r], generator[r])`` would draw it.

    Args:
        X: Candidates (only the shape, dtype and device are used).
        generator: Optional generator (the draw happens on its device), or one per row.

    Returns:
        Scores in ``[0, 1)``, ``batch x N``, dtype and device of ``X``.

    Raises:
        InputDataError: For a sequence of generators that does not match the leading batch
            dimension of ``X`` (a ``ValueError``).
    """
    X = check_inputs(X, "X", None)
    shape = X.shape[:-1]
    if generator is None:
        return torch.rand(shape, dtype=X.dtype, device=X.device)
    if isinstance(generator, torch.Generator):
        s = torch.rand(shape, generator=generator, dtype=X.dtype, device=generator.device)
        return s.to(X.device)
    gens = list(generator)
    if X.dim() < 3 or X.shape[0] != len(gens):
        raise InputDataError(
            f"{len(gens)} generators need X of shape ({len(gens)} x ... x N x d), one row per "
            f"generator; got {tuple(X.shape)}"
        )
    return torch.stack([random_score(X[r], g) for r, g in enumerate(gens)])
