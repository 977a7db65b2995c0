"""Labelled data for a symbol: sampled situations, their features and the oracle's labels.

Experiment 1, the calibration of the symbols' hyperparameters and the command line all draw
their banks and test sets through :func:`symbol_data`, so the same seed gives the same data
everywhere. ``torchsym learn`` and the teaching sessions (:mod:`torchsym.teach.session`) set up
their learner through :func:`learning_setup`: the same seed gives them the same bank, test set,
references and unfitted symbol.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import torch
from torch import Tensor

from scenegen.oracles import ORACLES
from scenegen.samplers import sample_scenes
from torchsym.symbols.features import FeatureMap, Situation, feature_map, situations

if TYPE_CHECKING:
    from torchsym.symbols.symbol import Symbol

__all__ = [
    "SYMBOL_FEATURES",
    "TEST_SEED_OFFSET",
    "LearningSetup",
    "SymbolData",
    "labelled",
    "learning_setup",
    "symbol_data",
]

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


@dataclasses.dataclass
class LearningSetup:
    """What an active learner of one symbol starts from (:func:`learning_setup`).

    Attributes:
        symbol: The symbol, with an unfitted classifier
            (:func:`torchsym.symbols.calibration.symbol_classifier`).
        pool: The bank of situations, ``N``.
        reference: Reference situations (``"global"``), or ``None``.
        X_test: Test features, ``T x d``, or ``None`` (no test set).
        y_test: Oracle labels of the test set, ``T``, or ``None``.
    """

    symbol: Symbol
    pool: list[Situation]
    reference: list[Situation] | None
    X_test: Tensor | None
    y_test: Tensor | None


def learning_setup(
    symbol: str,
    pool: int,
    test: int | None,
    strategy: str,
    reference: int,
    seed: int = 0,
) -> LearningSetup:
    """Seed torch, sample the bank and the test set, and make the symbol and the references.

    This is the setup of ``torchsym learn`` and of a teaching session: ``torch.manual_seed(seed)``,
    the bank (``seed``), the test set (``seed + TEST_SEED_OFFSET``, labelled by the oracle), an
    unfitted symbol, and for ``"global"`` the first ``reference`` situations of a seeded
    permutation of the bank.

    Args:
        symbol: A symbol of :data:`SYMBOL_FEATURES`.
        pool: Bank size ``N``.
        test: Test set size ``T``, or ``None`` for no test set (and no oracle).
        strategy: ``"random"``, ``"local"`` or ``"global"`` (only ``"global"`` has references).
        reference: Reference situations for ``"global"``.
        seed: The seed.

    Returns:
        The setup.

    Raises:
        KeyError: For a symbol without a feature map.
    """
    from torchsym.symbols.calibration import symbol_classifier
    from torchsym.symbols.symbol import Symbol
    from torchsym.active.teachers import OracleTeacher

    if symbol not in SYMBOL_FEATURES:
        raise KeyError(f"no feature map for symbol {symbol!r}; known: {sorted(SYMBOL_FEATURES)}")
    torch.manual_seed(seed)
    fmap = feature_map(SYMBOL_FEATURES[symbol])
    bank = situations(sample_scenes(symbol, pool, seed=seed))
    X_test = y_test = None
    if test is not None:
        tests = situations(sample_scenes(symbol, test, seed=seed + TEST_SEED_OFFSET))
        oracle = OracleTeacher(symbol)
        X_test = fmap(tests)
        y_test = torch.tensor([oracle.label(s) for s in tests], dtype=X_test.dtype)
    sym = Symbol(symbol, fmap.arity, fmap, symbol_classifier(symbol))
    ref = None
    if strategy == "global":
        g = torch.Generator().manual_seed(seed)
        idx = torch.randperm(len(bank), generator=g)[:reference].tolist()
        ref = [bank[i] for i in idx]
    return LearningSetup(sym, bank, ref, X_test, y_test)
