"""Per-symbol kernel hyperparameters, calibrated once in simulation and then kept fixed.

A symbol's classifier sees every feature of its feature map (18 for a binary symbol), but a
symbol depends on few of them: ``close`` on the centre distance, ``on`` mostly on the
vertical offset, ``upright`` on the tilt. With one shared lengthscale the kernel spends its
similarity on the irrelevant dimensions and 20 labels are not enough (``close`` stays at the
majority class, about 0.65). Learning ARD hyperparameters from the teacher's 20 labels helps
but stays below fixed values calibrated beforehand and costs 5-35 times the fit time
(``benchmarks/hyperparameters.py``; ``docs/guide/symbols.md`` has the figures), so each symbol gets
fixed ARD lengthscales chosen *before* any teaching: type-II maximum likelihood (the
variational ELBO under the Gamma priors of
:class:`~torchsym.models.GPSymbolClassifier`) on a calibration set of ``n`` situations from the
symbol's sampler, labelled by its oracle, with a seed no experiment uses.

The result for the four symbols with an oracle is part of each symbol's spec in
:data:`~torchsym.symbols.registry.SYMBOLS`, and :func:`calibrate` reproduces it
(``torchsym calibrate SYMBOL``, about 15 s per symbol). A new symbol without an oracle (taught
by a person) falls back to the default isotropic lengthscale ``sqrt(d)``.
"""

from __future__ import annotations

import torch

from torchsym.errors import InputDataError
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.seeds import CALIBRATION_SEED
from torchsym.symbols.data import labelled
from torchsym.symbols.registry import Hyperparameters

__all__ = ["calibrate"]


def calibrate(
    symbol: str,
    n: int = 400,
    seed: int = CALIBRATION_SEED,
    iterations: int = 300,
) -> Hyperparameters:
    """Type-II maximum likelihood of ARD lengthscales on an oracle-labelled calibration set.

    Fits a :class:`~torchsym.models.GPSymbolClassifier` with learned hyperparameters (Gamma
    priors centred on the defaults) to ``n`` sampled situations and returns its lengthscales
    and output scale.

    Args:
        symbol: ``upright``, ``on``, ``close`` or ``inside``.
        n: Calibration set size.
        seed: Its sampler seed.
        iterations: Adam steps of the fit.

    Returns:
        The hyperparameters (rounded to 2 decimals).

    Raises:
        UnknownSymbolError: For a symbol that is not registered or has no oracle.
        InputDataError: If ``n < 2`` or the calibration set has only one class.
    """
    if n < 2:
        raise InputDataError(f"calibrate(): n must be at least 2, got {n}")
    X, y = labelled(symbol, n, seed)
    if y.min() == y.max():
        raise InputDataError(f"calibrate({symbol!r}): the calibration set has one class only")
    torch.manual_seed(seed)
    clf = GPSymbolClassifier(learn_hyperparameters=True, iterations=iterations).fit(X, y)
    kernel = clf.gp.covar_module  # type: ignore[union-attr]
    ls = kernel.base_kernel.lengthscale.detach().reshape(-1)
    return Hyperparameters(
        lengthscale=tuple(round(float(v), 2) for v in ls),
        outputscale=round(float(kernel.outputscale.detach()), 2),
        n=n,
        seed=seed,
    )
