"""Inducing points for many labels: a fixed-size subset of the inputs by greedy variance.

With few labels the classifier's inducing points are its training inputs (exact). Beyond
``max_inducing`` labels the fit and the posterior would grow with the cube of the labels, so
:func:`greedy_variance` picks ``M`` of the inputs by the pivoted Cholesky rule (Fine &
Scheinberg, 2001; Burt et al., 2020): each next point is the one whose prior variance the points
already chosen explain least. The residual variances it returns bound what the subset misses:
the trace of ``K - Q`` (``Q`` the Nystrom approximation) is their sum.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
from torch import Tensor

from torchsym.models.variational import rbf

__all__ = ["greedy_inducing", "greedy_variance"]


def greedy_variance(
    X: Tensor, kernel: Callable[[Tensor, Tensor], Tensor], M: int, jitter: float = 0.0
) -> tuple[Tensor, Tensor]:
    """Choose ``M`` of the inputs by largest residual prior variance (pivoted Cholesky).

    Deterministic: ties go to the lowest index, so the first choice is input 0 for a
    stationary kernel.

    Args:
        X: Inputs, ``batch x n x d``.
        kernel: ``(A, B) -> k(A, B)`` for ``batch x a x d`` and ``batch x b x d`` inputs,
            giving ``batch x a x b``.
        M: How many to choose, ``1 <= M <= n``.
        jitter: Added to the diagonal of the kernel.

    Returns:
        ``(index, residual)``: the chosen indices in the order chosen (``batch x M``, long)
        and the residual variance of every input once all ``M`` are chosen (``batch x n``).
    """
    batch, n = X.shape[:-2], X.shape[-2]
    if not 1 <= M <= n:
        raise ValueError(f"M must lie in [1, {n}], got {M}")
    diag = torch.diagonal(kernel(X[..., :1, :], X[..., :1, :]), dim1=-2, dim2=-1)
    residual = diag.expand(*batch, n).clone() + jitter  # stationary kernel: k(x, x) is constant
    rows = X.new_zeros(*batch, M, n)
    index = torch.zeros(*batch, M, dtype=torch.long, device=X.device)
    for j in range(M):
        pick = residual.argmax(-1)  # batch
        index[..., j] = pick
        xj = torch.gather(X, -2, pick[..., None, None].expand(*batch, 1, X.shape[-1]))
        kj = kernel(xj, X).squeeze(-2)  # batch x n
        kj = kj + jitter * (torch.arange(n, device=X.device) == pick[..., None])
        prev = rows[..., :j, :]  # batch x j x n
        pj = torch.gather(prev, -1, pick[..., None, None].expand(*batch, j, 1))  # batch x j x 1
        row = (kj - (pj * prev).sum(-2)) / torch.gather(residual, -1, pick[..., None]).sqrt()
        rows[..., j, :] = row
        residual = (residual - row * row).clamp(min=0.0)
        residual.scatter_(-1, pick[..., None], 0.0)
    return index, residual


def greedy_inducing(
    Z: Tensor, lengthscale: Tensor, outputscale: float, M: int, jitter: float
) -> Tensor:
    """``M`` of the inputs by :func:`greedy_variance` under the RBF kernel, ``batch x M x d``.

    Args:
        Z: Standardised inputs, ``batch x n x d``.
        lengthscale: The kernel's lengthscale, a number or one per dimension (``d``).
        outputscale: Its prior variance.
        M: How many to keep.
        jitter: Added to the prior variances.

    Returns:
        The chosen inputs, in the order chosen.
    """
    log_s2 = torch.tensor(math.log(outputscale), dtype=Z.dtype, device=Z.device)

    def kern(A: Tensor, B: Tensor) -> Tensor:
        return rbf(A / lengthscale, B / lengthscale, log_s2)

    index, _ = greedy_variance(Z, kern, M, jitter)
    return torch.gather(Z, -2, index.unsqueeze(-1).expand(*index.shape, Z.shape[-1]))
