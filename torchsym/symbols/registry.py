"""The one registry of symbols: name, arity, feature map, kernel hyperparameters, oracle, domain.

Everything torchsym knows about a symbol by its name is one :class:`SymbolSpec` in
:data:`SYMBOLS`: which feature map it sees, the calibrated kernel hyperparameters its classifier
is made with (:mod:`torchsym.symbols.calibration` measured them), its geometric oracle (the
simulated teacher, from :mod:`scenegen.oracles`; ``None`` for a symbol only a person can
teach) and its domain (the argument tuples it applies to). :func:`symbol_spec` looks one up
and raises :class:`~torchsym.errors.UnknownSymbolError` (a ``KeyError``) for any other name, the
same everywhere; :func:`register_symbol` adds one.

Example:
    >>> spec = symbol_spec("on")
    >>> spec.arity, spec.features, spec.has_oracle
    (2, 'binary', True)
    >>> sym = spec.symbol()  # a Symbol with an unfitted, calibrated classifier
    >>> sym.name, sym.features.dim
    ('on', 18)
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import torch

from scenegen.oracles import ORACLES, Oracle
from scenegen.scene import Scene
from torchsym.errors import InputDataError, UnknownSymbolError
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.seeds import CALIBRATION_SEED
from torchsym.symbols.features import FeatureMap, feature_map
from torchsym.symbols.symbol import Domain, Symbol

__all__ = [
    "SYMBOLS",
    "Hyperparameters",
    "SymbolSpec",
    "oracle_domain",
    "oracle_symbols",
    "register_symbol",
    "symbol_classifier",
    "symbol_spec",
]


@dataclasses.dataclass(frozen=True, kw_only=True)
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
        """A :class:`~torchsym.models.GPSymbolClassifier` with these fixed values."""
        return GPSymbolClassifier(
            lengthscale=torch.tensor(self.lengthscale, dtype=torch.float64),
            outputscale=self.outputscale,
            **kwargs,  # type: ignore[arg-type]
        )


def oracle_domain(oracle: Oracle) -> Domain | None:
    """An oracle's domain (e.g. ``upright``: objects with a main axis) as a symbol's domain."""
    domain = oracle.domain
    if domain is None:
        return None

    def applies(scene: Scene, args: tuple[str, ...]) -> bool:
        return bool(domain(scene, *args))

    return applies


@dataclasses.dataclass(frozen=True, kw_only=True)
class SymbolSpec:
    """What torchsym knows about a symbol by name.

    Attributes:
        name: The predicate, e.g. ``"on"``.
        arity: 1 or 2.
        features: Name of its feature map (:func:`~torchsym.symbols.features.feature_map`).
        hyperparameters: Calibrated kernel hyperparameters, or ``None`` for the classifier's
            defaults.
        oracle: The geometric ground truth (the simulated teacher), or ``None``.
        domain: Which argument tuples the symbol applies to (``None``: every object, or every
            ordered pair of distinct objects); default: the oracle's domain, if it has one.
    """

    name: str
    arity: Literal[1, 2]
    features: str
    hyperparameters: Hyperparameters | None = None
    oracle: Oracle | None = None
    domain: Domain | None = None

    def __post_init__(self) -> None:
        if self.domain is None and self.oracle is not None:  # the oracle's, if it has one
            object.__setattr__(self, "domain", oracle_domain(self.oracle))
        fmap = self.feature_map()
        if fmap.arity != self.arity:
            raise InputDataError(
                f"symbol {self.name!r} has arity {self.arity} but its feature map "
                f"{self.features!r} has arity {fmap.arity}"
            )
        if self.oracle is not None and self.oracle.arity != self.arity:
            raise InputDataError(
                f"symbol {self.name!r} has arity {self.arity} but its oracle has arity "
                f"{self.oracle.arity}"
            )
        if self.hyperparameters is not None and len(self.hyperparameters.lengthscale) not in (
            1,
            fmap.dim,
        ):
            raise InputDataError(
                f"symbol {self.name!r}: {len(self.hyperparameters.lengthscale)} lengthscales "
                f"for {fmap.dim} features"
            )

    @property
    def has_oracle(self) -> bool:
        """Whether the simulated teacher knows the symbol."""
        return self.oracle is not None

    def feature_map(self) -> FeatureMap:
        """The symbol's feature map."""
        return feature_map(self.features)

    def classifier(self, **kwargs: object) -> GPSymbolClassifier:
        """An unfitted classifier: the calibrated kernel if known, else the defaults.

        Args:
            **kwargs: Passed on to :class:`~torchsym.models.GPSymbolClassifier` (e.g.
                ``iterations``).
        """
        if self.hyperparameters is None:
            return GPSymbolClassifier(**kwargs)  # type: ignore[arg-type]
        return self.hyperparameters.classifier(**kwargs)

    def symbol(self, **kwargs: object) -> Symbol:
        """A :class:`~torchsym.symbols.Symbol` with an unfitted :meth:`classifier`."""
        return Symbol(
            self.name, self.arity, self.feature_map(), self.classifier(**kwargs), self.domain
        )

    def label(self, scene: Scene, args: tuple[str, ...]) -> bool:
        """The oracle's truth value of the symbol for ``args`` in ``scene``.

        Raises:
            UnknownSymbolError: If the symbol has no oracle.
        """
        if self.oracle is None:
            raise UnknownSymbolError(f"symbol {self.name!r} has no oracle (a person teaches it)")
        return bool(self.oracle(scene, *args))


# fmt: off
_CALIBRATED: dict[str, Hyperparameters] = {
    # x, y, z, size, sin_tilt, cos_tilt
    "upright": Hyperparameters(
        lengthscale=(3.61, 3.16, 2.53, 3.74, 0.32, 1.69),
        outputscale=15.1, n=400, seed=CALIBRATION_SEED,
    ),
    # first argument: x, y, z, size, sin_tilt, cos_tilt; second: the same;
    # pair: dx, dy, dz, distance, dsize, sin_axes
    "on": Hyperparameters(
        lengthscale=(5.78, 4.85, 3.83, 2.31, 4.00, 4.00,
                     5.80, 4.84, 2.83, 2.57, 5.07, 5.07,
                     6.60, 5.93, 0.80, 5.08, 5.07, 5.24),
        outputscale=15.25, n=400, seed=CALIBRATION_SEED,
    ),
    "close": Hyperparameters(
        lengthscale=(5.69, 4.52, 3.63, 4.89, 5.11, 5.11,
                     5.56, 4.41, 4.29, 5.29, 5.21, 5.21,
                     6.11, 6.13, 4.45, 0.31, 5.93, 5.11),
        outputscale=15.06, n=400, seed=CALIBRATION_SEED,
    ),
    "inside": Hyperparameters(
        lengthscale=(5.35, 4.36, 3.07, 4.64, 5.29, 5.29,
                     5.11, 4.08, 0.43, 4.93, 2.83, 2.83,
                     6.16, 6.19, 0.39, 1.18, 5.52, 5.29),
        outputscale=15.21, n=400, seed=CALIBRATION_SEED,
    ),
}
# fmt: on
# Measured by ``torchsym calibrate SYMBOL`` (rounded to 2 decimals). Feature order: the object
# features of the first argument, of the second, then the pair features.

SYMBOLS: dict[str, SymbolSpec] = {
    "upright": SymbolSpec(
        name="upright",
        arity=1,
        features="unary",
        hyperparameters=_CALIBRATED["upright"],
        oracle=ORACLES["upright"],
    ),
    "on": SymbolSpec(
        name="on",
        arity=2,
        features="binary",
        hyperparameters=_CALIBRATED["on"],
        oracle=ORACLES["on"],
    ),
    "close": SymbolSpec(
        name="close",
        arity=2,
        features="binary",
        hyperparameters=_CALIBRATED["close"],
        oracle=ORACLES["close"],
    ),
    "inside": SymbolSpec(
        name="inside",
        arity=2,
        features="binary",
        hyperparameters=_CALIBRATED["inside"],
        oracle=ORACLES["inside"],
    ),
}
"""The registered symbols by name (the paper's four, each with its oracle)."""


def symbol_spec(name: str) -> SymbolSpec:
    """The registered symbol of this name.

    Raises:
        UnknownSymbolError: Naming the registered symbols.
    """
    spec = SYMBOLS.get(name)
    if spec is None:
        raise UnknownSymbolError(f"unknown symbol {name!r}; registered: {sorted(SYMBOLS)}")
    return spec


def register_symbol(spec: SymbolSpec, overwrite: bool = False) -> SymbolSpec:
    """Add a symbol to :data:`SYMBOLS` (e.g. one a person teaches, with no oracle).

    Raises:
        InputDataError: If the name is taken and ``overwrite`` is false.
    """
    if spec.name in SYMBOLS and not overwrite:
        raise InputDataError(f"a symbol named {spec.name!r} is already registered")
    SYMBOLS[spec.name] = spec
    return spec


def oracle_symbols() -> list[str]:
    """The registered symbols the simulated teacher knows (with an oracle), sorted."""
    return sorted(name for name, spec in SYMBOLS.items() if spec.has_oracle)


def symbol_classifier(name: str, **kwargs: object) -> GPSymbolClassifier:
    """The unfitted classifier a registered symbol is learned with (:meth:`SymbolSpec.classifier`).

    Raises:
        UnknownSymbolError: For a name that is not registered.
    """
    return symbol_spec(name).classifier(**kwargs)
