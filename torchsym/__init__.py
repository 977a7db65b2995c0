"""torchsym: a robot learns grounded relational symbols from a teacher by active learning.

The learning side of the project, one subpackage per concept (``docs/index.md`` has the map):
:mod:`torchsym.symbols` (symbols, feature maps, the registry, symbolic states),
:mod:`torchsym.models` (the ``LatentPosterior`` protocol and the GP classifier),
:mod:`torchsym.acquisition` (the criteria and the strategy registry), :mod:`torchsym.active`
(the one ask/tell ``Learner`` over a candidate source, teachers), :mod:`torchsym.teach` (a
person answers), :mod:`torchsym.relational`, :mod:`torchsym.cleanup`,
:mod:`torchsym.experiments` and :mod:`torchsym.testing`. Geometry lives in :mod:`scenegen`, the
robot in :mod:`kinematics`. The names below are the ones most code needs; they are imported
on first use, so that ``import torchsym`` (and the command line's first line) does not wait
for torch.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what type checkers and the docs see; at run time, __getattr__ imports
    from torchsym.acquisition import (
        STRATEGIES,
        AcquisitionFunction,
        GlobalEntropyReduction,
        LocalEntropy,
        RandomScore,
        global_entropy_reduction,
        local_entropy,
        make_acquisition,
    )
    from torchsym.active import (
        Learner,
        NoisyTeacher,
        OracleTeacher,
        Proposal,
        Query,
        RobotSource,
        SituationBank,
        classification_rate,
        first_positive,
    )
    from torchsym.errors import TorchsymError, UnknownSymbolError
    from torchsym.models import GPSymbolClassifier, GPyTorchPosterior, LatentPosterior
    from torchsym.symbols import (
        SYMBOLS,
        Situation,
        Symbol,
        symbol_spec,
        symbolic_state,
    )

_LAZY = {
    "AcquisitionFunction": "torchsym.acquisition",
    "GPSymbolClassifier": "torchsym.models",
    "GPyTorchPosterior": "torchsym.models",
    "GlobalEntropyReduction": "torchsym.acquisition",
    "LatentPosterior": "torchsym.models",
    "Learner": "torchsym.active",
    "LocalEntropy": "torchsym.acquisition",
    "NoisyTeacher": "torchsym.active",
    "OracleTeacher": "torchsym.active",
    "Proposal": "torchsym.active",
    "Query": "torchsym.active",
    "RandomScore": "torchsym.acquisition",
    "RobotSource": "torchsym.active",
    "STRATEGIES": "torchsym.acquisition",
    "SYMBOLS": "torchsym.symbols",
    "Situation": "torchsym.symbols",
    "SituationBank": "torchsym.active",
    "Symbol": "torchsym.symbols",
    "TorchsymError": "torchsym.errors",
    "UnknownSymbolError": "torchsym.errors",
    "classification_rate": "torchsym.active",
    "first_positive": "torchsym.active",
    "global_entropy_reduction": "torchsym.acquisition",
    "local_entropy": "torchsym.acquisition",
    "make_acquisition": "torchsym.acquisition",
    "symbol_spec": "torchsym.symbols",
    "symbolic_state": "torchsym.symbols",
}
"""Each public name and the module it comes from: imported on first use (PEP 562)."""

__version__ = "0.1.0"

__all__ = [
    "STRATEGIES",
    "SYMBOLS",
    "AcquisitionFunction",
    "GPSymbolClassifier",
    "GPyTorchPosterior",
    "GlobalEntropyReduction",
    "LatentPosterior",
    "Learner",
    "LocalEntropy",
    "NoisyTeacher",
    "OracleTeacher",
    "Proposal",
    "Query",
    "RandomScore",
    "RobotSource",
    "Situation",
    "SituationBank",
    "Symbol",
    "TorchsymError",
    "UnknownSymbolError",
    "__version__",
    "classification_rate",
    "first_positive",
    "global_entropy_reduction",
    "local_entropy",
    "make_acquisition",
    "symbol_spec",
    "symbolic_state",
]


_SUBPACKAGES = frozenset(
    {
        "acquisition",
        "active",
        "cleanup",
        "cli",
        "errors",
        "experiments",
        "integrations",
        "models",
        "relational",
        "seeds",
        "symbols",
        "teach",
        "testing",
    }
)


def __getattr__(name: str) -> Any:
    """Import a public name's module on first use (``torchsym.Learner`` imports the learner)."""
    if name in _SUBPACKAGES:  # ``import torchsym; torchsym.models``, as before
        return importlib.import_module(f"torchsym.{name}")
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'torchsym' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(__all__) | _SUBPACKAGES)
