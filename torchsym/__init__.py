"""torchsym: a robot learns grounded relational symbols from a teacher by active learning.

The learning side of the project: feature maps from situations to tensors
(:mod:`torchsym.symbols.features`), GP symbol classifiers (:mod:`torchsym.models.gp_classifier`), symbols and
symbolic states (:mod:`torchsym.symbols.symbol`, :mod:`torchsym.symbols.state`), acquisition functions
(:mod:`torchsym.acquisition.entropy`), teachers (:mod:`torchsym.active.teachers`) and the active-learning
loop (:mod:`torchsym.active.learner`), with per-symbol kernel hyperparameters
(:mod:`torchsym.symbols.calibration`) and labelled data (:mod:`torchsym.symbols.data`). Geometry lives in
:mod:`scenegen`, the robot in :mod:`kinematics`.
"""

from torchsym.acquisition.entropy import (
    AcquisitionFunction,
    GlobalEntropyReduction,
    GPyTorchPosterior,
    LocalEntropy,
    RandomScore,
    global_entropy_reduction,
    local_entropy,
    random_score,
)
from torchsym.symbols.calibration import SYMBOL_HYPERPARAMETERS, Hyperparameters, symbol_classifier
from torchsym.symbols.features import FeatureMap, Situation, feature_map, register_feature_map, situations
from torchsym.active.learner import ActiveLearner, QueryRecord, classification_rate
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.symbols.state import ground_atoms, oracle_state
from torchsym.symbols.symbol import Symbol, symbolic_state
from torchsym.active.teachers import NoisyTeacher, OracleTeacher, Teacher

__version__ = "0.1.0"

__all__ = [
    "SYMBOL_HYPERPARAMETERS",
    "AcquisitionFunction",
    "ActiveLearner",
    "FeatureMap",
    "GPSymbolClassifier",
    "GPyTorchPosterior",
    "GlobalEntropyReduction",
    "Hyperparameters",
    "LocalEntropy",
    "NoisyTeacher",
    "OracleTeacher",
    "QueryRecord",
    "RandomScore",
    "Situation",
    "Symbol",
    "Teacher",
    "__version__",
    "classification_rate",
    "feature_map",
    "global_entropy_reduction",
    "ground_atoms",
    "local_entropy",
    "oracle_state",
    "random_score",
    "register_feature_map",
    "situations",
    "symbol_classifier",
    "symbolic_state",
]
