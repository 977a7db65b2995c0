"""Labelled data for a symbol: sampled situations, their features and the oracle's labels.

Experiment 1, the calibration of the symbols' hyperparameters and the command line all draw
their banks and test sets through :func:`symbol_data`, so the same seed gives the same data
everywhere.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import Tensor

from scenegen.oracles import ORACLES
from scenegen.samplers import sample_scenes
from torchsym.features import FeatureMap, feature_map, situations

__all__ = ["SYMBOL_FEATURES", "TEST_SEED_OFFSET", "SymbolData", "labelled", "symbol_data"]

SYMBOL_FEATURES = {"upright": "unary", "on": "binary", "close": "binary", "inside": "binary"}
"""The feature map of each symbol with an oracle."""

TEST_SEED_OFFSET = 1_000_003
"""A test set is sampled with ``seed + TEST_SEED_OFFSET``: a stream independent of the bank's."""


@dataclasses.dataclass(frozen=True)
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


def _check_symbol(symbol: str) -> None:
    if symbol not in SYMBOL_FEATURES:
        raise KeyError(
            f"no oracle and feature map for symbol {symbol!r}; known: {sorted(SYMBOL_FEATURES)}"
        )


def labelled(symbol: str, n: int, seed: int) -> tuple[Tensor, Tensor]:
    """``n`` situations from the symbol's sampler, as features and oracle labels.

    Args:
        symbol: ``upright``, ``on``, ``close`` or ``inside``.
        n: Number of situations.
        seed: Sampler seed.

    Returns:
        ``(X, y)`` of shapes ``n x d`` and ``n`` (float64, labels in {0, 1}).

    Raises:
        KeyError: For a symbol without an oracle and feature map.
    """
    _check_symbol(symbol)
    fmap = feature_map(SYMBOL_FEATURES[symbol])
    oracle = ORACLES[symbol]
    pool = situations(sample_scenes(symbol, n, seed=seed))
    X = fmap(pool)
    y = torch.tensor([oracle(p.scene, *p.args) for p in pool], dtype=X.dtype)
    return X, y


def symbol_data(symbol: str, bank: int, test: int, seed: int = 0) -> SymbolData:
    """Sample a bank and a test set for a symbol and label them with its oracle.

    Args:
        symbol: ``upright``, ``on``, ``close`` or ``inside``.
        bank: Bank size ``N``.
        test: Test set size ``T``.
        seed: Seed of the bank; the test set uses ``seed + TEST_SEED_OFFSET``.

    Returns:
        The data.

    Raises:
        KeyError: For a symbol without an oracle and feature map.
    """
    _check_symbol(symbol)
    X_bank, y_bank = labelled(symbol, bank, seed)
    X_test, y_test = labelled(symbol, test, seed + TEST_SEED_OFFSET)
    return SymbolData(symbol, feature_map(SYMBOL_FEATURES[symbol]), X_bank, y_bank, X_test, y_test)
