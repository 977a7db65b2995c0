"""torchsym: a robot learns grounded relational symbols from a teacher by active learning.

The learning side of the project: feature maps from situations to tensors
(:mod:`torchsym.features`), GP symbol classifiers (:mod:`torchsym.models`), symbols and
symbolic states (:mod:`torchsym.symbols`, :mod:`torchsym.state`), acquisition functions
(:mod:`torchsym.acquisition`), teachers (:mod:`torchsym.teachers`) and the active-learning
loop (:mod:`torchsym.learning`), with per-symbol kernel hyperparameters
(:mod:`torchsym.calibration`) and labelled data (:mod:`torchsym.data`). Geometry lives in
:mod:`scenegen`, the robot in :mod:`kinematics`.
"""

from torchsym.acquisition import (
    AcquisitionFunction,
    GlobalEntropyReduction,
    GPyTorchPosterior,
    LocalEntropy,
    RandomScore,
    global_entropy_reduction,
    local_entropy,
    random_score,
)
from torchsym.calibration import SYMBOL_HYPERPARAMETERS, Hyperparameters, symbol_classifier
from torchsym.features import FeatureMap, Situation, feature_map, register_feature_map, situations
from torchsym.learning import ActiveLearner, QueryRecord, classification_rate
from torchsym.models import GPSymbolClassifier
from torchsym.state import ground_atoms, oracle_state
from torchsym.symbols import Symbol, symbolic_state
from torchsym.teachers import NoisyTeacher, OracleTeacher, Teacher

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
