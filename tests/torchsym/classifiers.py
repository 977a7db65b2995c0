"""A small fitted GP classifier on a linearly separable 2-D problem, for the model tests."""

from __future__ import annotations

import torch

from torchsym.models import GPSymbolClassifier

F64 = torch.float64


def fitted_classifier(R=None, n=6, seed=0, iterations=150) -> GPSymbolClassifier:
    """``n`` points in ``[-2, 2]^2`` labelled by ``x0 + x1 / 2 > 0`` (both classes), fitted."""
    g = torch.Generator().manual_seed(seed)
    shape = (n, 2) if R is None else (R, n, 2)
    X = torch.rand(*shape, generator=g, dtype=F64) * 4 - 2
    y = (X[..., 0] + 0.5 * X[..., 1] > 0).to(F64)
    y[..., 0], y[..., 1] = 1.0, 0.0  # both classes present
    return GPSymbolClassifier(iterations=iterations).fit(X, y)
