"""Per-symbol kernel hyperparameters, calibrated once in simulation and then kept fixed.

A symbol's classifier sees every feature of its feature map (18 for a binary symbol), but a
symbol depends on few of them: ``close`` on the centre distance, ``on`` mostly on the
vertical offset, ``upright`` on the tilt. With one shared lengthscale the kernel spends its
similarity on the irrelevant dimensions and 20 labels are not enough (``close`` stays at the
majority class, about 0.65). Learning ARD hyperparameters from the teacher's 20 labels helps
but stays below fixed values calibrated beforehand and costs 5-35 times the fit time
(``benchmarks/hyperparameters.py``; ``docs/torchsym.md`` has the figures), so each symbol gets
fixed ARD lengthscales chosen *before* any teaching: type-II maximum likelihood (the
variational ELBO under the Gamma priors of
:class:`~torchsym.models.gp_classifier.GPSymbolClassifier`) on a calibration set of ``n`` situations from
the symbol's sampler, labelled by its oracle, with a seed no experiment uses.

:data:`SYMBOL_HYPERPARAMETERS` holds the result for the four symbols with an oracle, and
:func:`calibrate` reproduces it (``torchsym calibrate SYMBOL``, about 15 s per symbol).
:func:`symbol_classifier` makes the classifier a symbol is learned with. A new
symbol without an oracle (taught by a person) falls back to the default isotropic
lengthscale ``sqrt(d)``.
"""

from __future__ import annotations

import dataclasses

import torch

from torchsym.symbols.data import labelled
from torchsym.models.gp_classifier import GPSymbolClassifier

__all__ = [
    "CALIBRATION_SEED",
    "SYMBOL_HYPERPARAMETERS",
    "Hyperparameters",
    "calibrate",
    "symbol_classifier",
]

CALIBRATION_SEED = 777
"""Sampler seed of the calibration sets (experiments use 0 and up for banks and
``seed + 1000003`` for test sets)."""


@dataclasses.dataclass(frozen=True)
class Hyperparameters:
    """Fixed kernel hyperparameters of a symbol and where they came from.

    Attributes:
        lengthscale: ARD lengthscale per feature dimension (standardised units), ``d`` values.
        outputscale: Prior variance of the latent function.
        n: Size of the calibration set.
        seed: Its sampler seed.
    """

    lengthscale: tuple[float, ...]
    outputscale: float
    n: int
    seed: int

    def classifier(self, **kwargs: object) -> GPSymbolClassifier:
        """A :class:`~torchsym.models.gp_classifier.GPSymbolClassifier` with these fixed values."""
        return GPSymbolClassifier(
            lengthscale=torch.tensor(self.lengthscale, dtype=torch.float64),
            outputscale=self.outputscale,
            **kwargs,  # type: ignore[arg-type]
        )


# fmt: off
SYMBOL_HYPERPARAMETERS: dict[str, Hyperparameters] = {
    # x, y, z, size, sin_tilt, cos_tilt
    "upright": Hyperparameters((3.61, 3.16, 2.53, 3.74, 0.32, 1.69), 15.1, 400, CALIBRATION_SEED),
    # first argument: x, y, z, size, sin_tilt, cos_tilt; second: the same;
    # pair: dx, dy, dz, distance, dsize, sin_axes
    "on": Hyperparameters(
        (5.78, 4.85, 3.83, 2.31, 4.00, 4.00,
         5.80, 4.84, 2.83, 2.57, 5.07, 5.07,
         6.60, 5.93, 0.80, 5.08, 5.07, 5.24),
        15.25, 400, CALIBRATION_SEED,
    ),
    "close": Hyperparameters(
        (5.69, 4.52, 3.63, 4.89, 5.11, 5.11,
         5.56, 4.41, 4.29, 5.29, 5.21, 5.21,
         6.11, 6.13, 4.45, 0.31, 5.93, 5.11),
        15.06, 400, CALIBRATION_SEED,
    ),
    "inside": Hyperparameters(
        (5.35, 4.36, 3.07, 4.64, 5.29, 5.29,
         5.11, 4.08, 0.43, 4.93, 2.83, 2.83,
         6.16, 6.19, 0.39, 1.18, 5.52, 5.29),
        15.21, 400, CALIBRATION_SEED,
    ),
}
# fmt: on
"""Calibrated hyperparameters per symbol (``calibrate(symbol)``, rounded to 2 decimals).
Feature order: :data:`~torchsym.symbols.features.OBJECT_FEATURES` of the first argument, of the
second, then :data:`~torchsym.symbols.features.PAIR_FEATURES`."""


def symbol_classifier(symbol: str, **kwargs: object) -> GPSymbolClassifier:
    """The classifier a symbol is learned with: calibrated if known, else the default.

    Args:
        symbol: The symbol's name.
        **kwargs: Passed on to :class:`~torchsym.models.gp_classifier.GPSymbolClassifier` (e.g.
            ``iterations``).

    Returns:
        An unfitted classifier.
    """
    hp = SYMBOL_HYPERPARAMETERS.get(symbol)
    if hp is None:
        return GPSymbolClassifier(**kwargs)  # type: ignore[arg-type]
    return hp.classifier(**kwargs)


def calibrate(
    symbol: str,
    n: int = 400,
    seed: int = CALIBRATION_SEED,
    iterations: int = 300,
) -> Hyperparameters:
    """Type-II maximum likelihood of ARD lengthscales on an oracle-labelled calibration set.

    Fits a :class:`~torchsym.models.gp_classifier.GPSymbolClassifier` with learned hyperparameters (Gamma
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
        KeyError: For a symbol without an oracle and feature map.
        ValueError: If ``n < 2`` or the calibration set has only one class.
    """
    if n < 2:
        raise ValueError(f"calibrate(): n must be at least 2, got {n}")
    X, y = labelled(symbol, n, seed)
    if y.min() == y.max():
        raise ValueError(f"calibrate({symbol!r}): the calibration set has one class only")
    torch.manual_seed(seed)
    clf = GPSymbolClassifier(learn_hyperparameters=True, iterations=iterations).fit(X, y)
    kernel = clf.gp.covar_module  # type: ignore[union-attr]
    ls = kernel.base_kernel.lengthscale.detach().reshape(-1)
    return Hyperparameters(
        tuple(round(float(v), 2) for v in ls),
        round(float(kernel.outputscale.detach()), 2),
        n,
        seed,
    )
