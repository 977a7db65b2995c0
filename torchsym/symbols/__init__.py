"""Symbols: what a symbol is, what it sees, and the one registry that names them.

- :class:`Symbol` (:mod:`~torchsym.symbols.symbol`): a predicate grounded by a classifier on
  the features of a situation (paper, eq. 1), with its domain of argument tuples.
- :class:`Situation` and :class:`FeatureMap` (:mod:`~torchsym.symbols.features`): a scene and
  the arguments of one symbol, and the map from situations to ``N x d`` tensors.
- :data:`SYMBOLS` and :class:`SymbolSpec` (:mod:`~torchsym.symbols.registry`): per symbol its
  arity, feature map, calibrated kernel hyperparameters, oracle and domain;
  :func:`symbol_spec` raises :class:`~torchsym.errors.UnknownSymbolError` for any other name.
- :func:`symbolic_state` (:mod:`~torchsym.symbols.state`): the true ground atoms of a scene by
  oracles or learned symbols.
- :func:`labelled` and :func:`symbol_data` (:mod:`~torchsym.symbols.data`): oracle-labelled
  banks and test sets; :func:`calibrate` (:mod:`~torchsym.symbols.calibration`): how the
  hyperparameters were measured.
"""

from torchsym.symbols.symbol import Domain, Symbol, ground_args  # isort: skip
from torchsym.symbols.calibration import calibrate
from torchsym.symbols.data import SymbolData, labelled, symbol_data
from torchsym.symbols.features import (
    FeatureMap,
    Situation,
    feature_map,
    register_feature_map,
    registered_feature_maps,
    situations,
)
from torchsym.symbols.registry import (
    SYMBOLS,
    Hyperparameters,
    SymbolSpec,
    oracle_symbols,
    register_symbol,
    symbol_classifier,
    symbol_spec,
)
from torchsym.symbols.state import ground_atoms, symbolic_state

__all__ = [
    "SYMBOLS",
    "Domain",
    "FeatureMap",
    "Hyperparameters",
    "Situation",
    "Symbol",
    "SymbolData",
    "SymbolSpec",
    "calibrate",
    "feature_map",
    "ground_args",
    "ground_atoms",
    "labelled",
    "oracle_symbols",
    "register_feature_map",
    "register_symbol",
    "registered_feature_maps",
    "situations",
    "symbol_classifier",
    "symbol_data",
    "symbol_spec",
    "symbolic_state",
]
