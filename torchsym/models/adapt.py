"""The one door from any model to the probit latent posterior the criteria score.

:func:`as_latent_posterior` takes what a user has and returns a
:class:`~torchsym.models.base.LatentPosterior` *in probit units*: the posterior of a latent
``f`` with ``P(y = 1 | f) = Phi(f)``, a logistic model's scaled by the probit approximation
(:mod:`torchsym.models.link`). What it accepts, and where the link comes from:

================================================  ===========================================
model                                             link
================================================  ===========================================
``GPSymbolClassifier``, any ``LatentPosterior``   its ``link`` attribute; if it has none,
                                                  ``link=``, else ``"probit"`` (the protocol's
                                                  definition)
GPyTorch ``ApproximateGP``                        its ``link`` or ``likelihood`` attribute if
                                                  any, else ``link=``
GPyTorch ``ExactGP`` (a regression model)         ``link=`` only
BoTorch ``Model`` (e.g. ``SingleTaskVariationalGP``)  ``model.likelihood``, else ``link=``
scikit-learn ``GaussianProcessClassifier``        logistic (binary, Laplace posterior)
================================================  ===========================================

A model whose link cannot be told raises :class:`~torchsym.errors.UnknownLinkError`; a
``link=`` that contradicts what the model declares raises it too.
"""

from __future__ import annotations

from typing import Any, cast

import gpytorch

from torchsym.errors import UnknownLinkError
from torchsym.models.base import LatentPosterior
from torchsym.models.botorch import BoTorchPosterior, is_botorch_model
from torchsym.models.gpytorch import GPyTorchPosterior
from torchsym.models.link import Link, check_link, resolve_link, to_probit
from torchsym.models.sklearn import SklearnGPCPosterior, is_sklearn_gpc

__all__ = ["as_latent_posterior", "model_link"]


def _exact_gp_message(name: str) -> str:
    return (
        f"{name} is an ExactGP, a regression model with no classification link: pass "
        "link='probit' or link='logistic' to score its latent f as a classifier's"
    )


def _adapt(model: Any, link: Link | None) -> tuple[LatentPosterior, Link]:
    name = type(model).__name__
    if hasattr(model, "marginals") and hasattr(model, "cross_covariance"):
        if not hasattr(model, "link"):  # the protocol's definition, unless the caller says
            return cast(LatentPosterior, model), check_link(link) if link else "probit"
        declared = model.link  # None: an adapter that could not tell
        if declared is not None:
            declared = check_link(declared, f"{name}.link")
        return cast(LatentPosterior, model), resolve_link(declared, link, name)
    if is_botorch_model(model):
        if link is None and isinstance(model, gpytorch.models.ExactGP):
            raise UnknownLinkError(_exact_gp_message(name))
        post = BoTorchPosterior(model, link)  # refuses a link its likelihood contradicts
        return post, resolve_link(post.link, None, name)
    if isinstance(model, gpytorch.models.ExactGP):
        if link is None:
            raise UnknownLinkError(_exact_gp_message(name))
        return GPyTorchPosterior(model, link), check_link(link)
    if isinstance(model, gpytorch.models.GP):
        post = GPyTorchPosterior(model, link)  # refuses a link its likelihood contradicts
        return post, resolve_link(post.link, None, name)
    if is_sklearn_gpc(model):
        return SklearnGPCPosterior(model), resolve_link("logistic", link, name)
    raise TypeError(
        "model must be a LatentPosterior (marginals, cross_covariance), a GPyTorch or BoTorch "
        f"model, or a fitted scikit-learn GaussianProcessClassifier, got {name}"
    )


def model_link(model: Any, link: Link | None = None) -> Link:
    """The link of ``model``'s labels, as :func:`as_latent_posterior` reads it.

    Args:
        model: Any model :func:`as_latent_posterior` accepts.
        link: What the caller says it is (checked against what the model declares).

    Returns:
        ``"probit"`` or ``"logistic"``.

    Raises:
        UnknownLinkError: If it cannot be told, or ``link`` contradicts the model.
    """
    return _adapt(model, link)[1]


def as_latent_posterior(model: Any, link: Link | None = None) -> LatentPosterior:
    """The probit latent posterior that scores ``model`` (see the module's table).

    The acquisition functions need only ``marginals`` and ``cross_covariance``, so an object
    with those two (and no ``posterior``) is accepted as it is.

    Args:
        model: Our classifier, any :class:`~torchsym.models.base.LatentPosterior`, a GPyTorch
            model in eval mode, a BoTorch ``Model``, or a fitted binary scikit-learn
            ``GaussianProcessClassifier``.
        link: ``"probit"`` or ``"logistic"``, where the model does not tell (``None``: read
            it from the model).

    Returns:
        ``model`` itself (probit latent posteriors), or an adapter; a logistic model's
        posterior scaled by :data:`~torchsym.models.link.LOGISTIC_PROBIT_SCALE`.

    Raises:
        TypeError: For anything else.
        UnknownLinkError: If the link cannot be told or is contradicted (a ``ValueError``).

    Example:
        >>> import numpy as np
        >>> from sklearn.gaussian_process import GaussianProcessClassifier
        >>> gpc = GaussianProcessClassifier().fit(np.array([[0.0], [1.0], [3.0]]), [0, 1, 1])
        >>> post = as_latent_posterior(gpc)  # logistic: scaled to probit units
        >>> type(post).__name__, round(post.scale, 4)
        ('ProbitScaledPosterior', 0.6267)
    """
    post, resolved = _adapt(model, link)
    return to_probit(post, resolved)
