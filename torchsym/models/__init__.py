r"""Symbol models: the latent-posterior protocol, the GP classifier, adapters for GPyTorch models.

A symbol is ``P(p(o) | s) = Phi(f(x_o))`` with a Gaussian posterior over the latent ``f``; what
the rest of torchsym needs of a model is :class:`LatentPosterior` (``marginals``,
``cross_covariance``, ``posterior``).

* :mod:`~torchsym.models.base`: the protocol, the helpers that read a model's optional
  ``dim`` / ``batch_shape`` / ``cross_covariance_with``, and the feature and label checks.
* :mod:`~torchsym.models.gp_classifier`: :class:`GPSymbolClassifier`, a whitened variational
  GP with inducing points at the training inputs, ``E f = W^T m``,
  ``Cov f = k + W^T (S - I) W`` (the maths is in that module's docstring).
* :mod:`~torchsym.models.newton`: its fit for fixed hyperparameters, natural-gradient and
  Newton steps on one Gaussian site per label (:func:`fit_sites`), converged in 10-20 steps.
* :mod:`~torchsym.models.inducing`: beyond :data:`MAX_INDUCING` labels, a fixed-size subset
  of the inputs as inducing points, by greedy variance (:func:`greedy_variance`).
* :mod:`~torchsym.models.variational`: the GPyTorch model behind the classifier, its RBF kernel
  and its Adam fit (for learned hyperparameters).
* :mod:`~torchsym.models.posterior`: the joint posterior as a GPyTorch ``MultivariateNormal``
  over a covariance operator factorised only on demand, with escalating jitter.
* :mod:`~torchsym.models.link`: the link ``Phi(f)`` or ``sigmoid(f)``; a logistic model is scored
  through the probit approximation (:class:`ProbitScaledPosterior`).
* :mod:`~torchsym.models.noise`: label noise, a teacher who flips answers with probability
  ``eps`` (``eps + (1 - 2 eps) Phi(f)``): :class:`FlipBernoulliLikelihood`, the classifier's
  ``label_noise`` option (:data:`LabelNoise`, set or learned) and :func:`model_label_noise`,
  which the criteria read.
* :mod:`~torchsym.models.gpytorch`: :class:`GPyTorchPosterior`, any GPyTorch model in eval mode,
  read through lazy covariances.
* :mod:`~torchsym.models.botorch`: :class:`BoTorchPosterior`, a BoTorch ``Model`` as it is.
* :mod:`~torchsym.models.sklearn`: :class:`SklearnGPCPosterior`, scikit-learn's
  ``GaussianProcessClassifier`` (Laplace, logistic).
* :mod:`~torchsym.models.adapt`: :func:`as_latent_posterior`, the one door from any of these to
  the probit posterior the criteria score.
* :mod:`~torchsym.models.persistence`: reading saved classifiers and symbols.

Shapes: inputs ``batch x N x d`` (or ``N x d``), marginals ``batch x N``, covariances
``batch x N x K`` (the shape glossary of ``docs/index.md``).
"""

from torchsym.models.adapt import as_latent_posterior, model_link
from torchsym.models.base import (
    LatentPosterior,
    check_features,
    check_labels,
    cross_covariance_fn,
    model_batch_shape,
    model_dim,
)
from torchsym.models.botorch import BoTorchPosterior
from torchsym.models.gp_classifier import MAX_INDUCING, FitMethod, GPSymbolClassifier
from torchsym.models.gpytorch import GPyTorchPosterior
from torchsym.models.inducing import greedy_variance
from torchsym.models.link import (
    LINKS,
    LOGISTIC_PROBIT_SCALE,
    Link,
    ProbitScaledPosterior,
)
from torchsym.models.newton import SiteFit, fit_sites
from torchsym.models.noise import FlipBernoulliLikelihood, LabelNoise, model_label_noise
from torchsym.models.persistence import load_state
from torchsym.models.posterior import (
    PosteriorCovariance,
    joint_posterior,
    posterior_mvn,
    safe_cholesky,
)
from torchsym.models.sklearn import SklearnGPCPosterior

__all__ = [
    "LINKS",
    "LOGISTIC_PROBIT_SCALE",
    "MAX_INDUCING",
    "BoTorchPosterior",
    "FitMethod",
    "FlipBernoulliLikelihood",
    "GPSymbolClassifier",
    "GPyTorchPosterior",
    "LabelNoise",
    "LatentPosterior",
    "Link",
    "PosteriorCovariance",
    "ProbitScaledPosterior",
    "SiteFit",
    "SklearnGPCPosterior",
    "as_latent_posterior",
    "check_features",
    "check_labels",
    "cross_covariance_fn",
    "fit_sites",
    "greedy_variance",
    "joint_posterior",
    "load_state",
    "model_batch_shape",
    "model_dim",
    "model_label_noise",
    "model_link",
    "posterior_mvn",
    "safe_cholesky",
]
