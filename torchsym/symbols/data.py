"""Labelled data for a symbol: sampled situations, their features and the oracle's labels.

Experiment 1, the calibration of the symbols' hyperparameters and the command line all draw
their banks and test sets through :func:`symbol_data`, so the same seed gives the same data
everywhere. ``torchsym learn`` and the teaching sessions (:mod:`torchsym.teach.session`) set
up their learner through :func:`torchsym.active.learning_setup`: the same seed gives them the
same bank, test set, references and unfitted symbol.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import Tensor

from scenegen.scene import Scene
from torchsym.errors import UnknownSymbolError
from torchsym.seeds import TEST_SEED_OFFSET
from torchsym.symbols.features import FeatureMap, situations
from torchsym.symbols.registry import SymbolSpec, symbol_spec
from torchsym.symbols.sampling import sample_stages

__all__ = [
    "SymbolData",
    "labelled",
    "symbol_data",
]


@dataclasses.dataclass(frozen=True, kw_only=True)
class SymbolData:
    """Features and oracle labels of a symbol's bank and test set.

    Attributes:
        symbol: The symbol.
        fmap: Its feature map.
        X_bank: Bank features, ``N x d``.
        y_bank: Bank labels, ``N``.
        X_test: Test features, ``T x d``.
        y_test: Test labels, ``T``.
    """

    symbol: str
    fmap: FeatureMap
    X_bank: Tensor
    y_bank: Tensor
    X_test: Tensor
    y_test: Tensor


def _oracle_spec(symbol: str) -> SymbolSpec:
    spec = symbol_spec(symbol)
    if not spec.has_oracle:
        raise UnknownSymbolError(f"symbol {symbol!r} has no oracle to label sampled situations")
    return spec


def labelled(symbol: str, n: int, seed: int, workers: int = 1) -> tuple[Tensor, Tensor]:
    """``n`` situations from the symbol's sampler, as features and oracle labels.

    Args:
        symbol: ``upright``, ``on``, ``close`` or ``inside``.
        n: Number of situations.
        seed: Sampler seed.
        workers: Processes that sample the scenes (the same scenes for any number).

    Returns:
        ``(X, y)`` of shapes ``n x d`` and ``n`` (float64, labels in {0, 1}).

    Raises:
        UnknownSymbolError: For a symbol that is not registered or has no oracle.
    """
    return _label(_oracle_spec(symbol), sample_stages(symbol, [("", n, seed)], workers)[""])


def _label(spec: SymbolSpec, scenes: list[Scene]) -> tuple[Tensor, Tensor]:
    """Features and oracle labels of the situations of ``scenes``."""
    pool = situations(scenes)
    X = spec.feature_map()(pool)
    y = torch.tensor([spec.label(p.scene, p.args) for p in pool], dtype=X.dtype)
    return X, y


def symbol_data(symbol: str, bank: int, test: int, seed: int = 0, workers: int = 1) -> SymbolData:
    """Sample a bank and a test set for a symbol and label them with its oracle.

    Args:
        symbol: ``upright``, ``on``, ``close`` or ``inside``.
        bank: Bank size ``N``.
        test: Test set size ``T``.
        seed: Seed of the bank; the test set uses ``seed + TEST_SEED_OFFSET``.
        workers: Processes that sample the scenes (one pool for both sets; the same data for
            any number).

    Returns:
        The data.

    Raises:
        UnknownSymbolError: For a symbol that is not registered or has no oracle.
    """
    spec = _oracle_spec(symbol)
    stages = [("bank", bank, seed), ("test", test, seed + TEST_SEED_OFFSET)]
    scenes = sample_stages(symbol, stages, workers)
    X_bank, y_bank = _label(spec, scenes["bank"])
    X_test, y_test = _label(spec, scenes["test"])
    return SymbolData(
        symbol=symbol,
        fmap=spec.feature_map(),
        X_bank=X_bank,
        y_bank=y_bank,
        X_test=X_test,
        y_test=y_test,
    )
