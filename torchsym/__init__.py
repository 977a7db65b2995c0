"""torchsym: a robot learns grounded relational symbols from a teacher by active learning.

The learning side of the project, one subpackage per concept (``docs/index.md`` has the map):
:mod:`torchsym.symbols` (symbols, feature maps, the registry, symbolic states),
:mod:`torchsym.models` (the ``LatentPosterior`` protocol and the GP classifier),
:mod:`torchsym.acquisition` (the criteria and the strategy registry), :mod:`torchsym.active`
(the one ask/tell ``Learner`` over a candidate source, teachers), :mod:`torchsym.teach` (a
person answers), :mod:`torchsym.relational`, :mod:`torchsym.cleanup`,
:mod:`torchsym.experiments` and :mod:`torchsym.testing`. Geometry lives in :mod:`scenegen`, the
robot in :mod:`kinematics`. The names below are the ones most code needs.
"""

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
