r"""Acquisition functions: which situation to ask the teacher about next.

Pool-based active learning (Kulick et al., IJCAI 2013, Sec. 3.2): score ``N`` candidate
situations, ``batch x N x d`` in, ``batch x N`` out, and ask about the best.

* :mod:`~torchsym.acquisition.base`: :class:`AcquisitionFunction` (BoTorch-style, one abstract
  ``forward``) and the input check.
* :mod:`~torchsym.acquisition.registry`: the one strategy registry (:data:`Strategy`,
  :data:`STRATEGIES`, :func:`make_acquisition`, :func:`check_strategy`).
* :mod:`~torchsym.acquisition.random`: :class:`RandomScore`, the baseline (one generator, or one
  per batch member).
* :mod:`~torchsym.acquisition.entropy`: :class:`LocalEntropy`, the predictive entropy
  ``H(Phi(mu / sqrt(1 + s2)))`` (eq. 4), and :class:`GlobalEntropyReduction`, the expected
  reduction of the integrated entropy over ``K`` references (eqs. 2-3), in closed form the mean
  mutual information ``mean_r I(y_c; y_r | D)`` of the probit labels of jointly Gaussian
  latents (derivation in that module's docstring), or by ADF or brute-force refits.
* :mod:`~torchsym.acquisition.joint`: the joint information gain of a set of questions about
  one scene (:func:`joint_gain`) and its greedy choice (:func:`greedy_question_set`), for
  several questions per build.
* :mod:`~torchsym.acquisition.bvn`: the bivariate normal CDF and its dependence term
  ``Phi2 - Phi Phi`` (Genz 2004), batched in torch.

Models are any :class:`~torchsym.models.base.LatentPosterior` or GPyTorch model.
"""

from torchsym.acquisition.base import AcquisitionFunction, check_inputs
from torchsym.acquisition.bvn import bivariate_normal_cdf
from torchsym.acquisition.entropy import (
    GlobalEntropyReduction,
    LocalEntropy,
    Method,
    binary_entropy,
    global_entropy_reduction,
    local_entropy,
    probit_mutual_information,
)
from torchsym.acquisition.joint import (
    QuestionMoments,
    QuestionSet,
    greedy_question_set,
    individual_question_set,
    joint_gain,
    question_moments,
)
from torchsym.acquisition.random import RandomScore, random_score
from torchsym.acquisition.registry import STRATEGIES, Strategy, check_strategy, make_acquisition

__all__ = [
    "STRATEGIES",
    "AcquisitionFunction",
    "GlobalEntropyReduction",
    "LocalEntropy",
    "Method",
    "QuestionMoments",
    "QuestionSet",
    "RandomScore",
    "Strategy",
    "binary_entropy",
    "bivariate_normal_cdf",
    "check_inputs",
    "check_strategy",
    "global_entropy_reduction",
    "greedy_question_set",
    "individual_question_set",
    "joint_gain",
    "local_entropy",
    "make_acquisition",
    "probit_mutual_information",
    "question_moments",
    "random_score",
]
