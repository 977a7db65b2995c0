r"""The link from the latent ``f`` to the label: probit (exact) or logistic (probit approximation).

Every criterion of :mod:`torchsym.acquisition` is computed for the *probit* link,
``P(y = 1 | f) = Phi(f)``, where the predictive probability and the 2 x 2 table of two labels
have closed forms. A model with the *logistic* link, ``P(y = 1 | f) = sigmoid(f)`` (scikit-learn's
:class:`~sklearn.gaussian_process.GaussianProcessClassifier`, many GPyTorch users), is scored by
the standard probit approximation ``sigmoid(f) ~ Phi(lambda f)`` with ``lambda^2 = pi / 8``
(MacKay 1992; Williams and Barber 1998): its latent Gaussian is scaled by ``lambda`` (means by
``lambda``, covariances by ``lambda^2``) and everything downstream is probit.
:class:`ProbitScaledPosterior` does that scaling, as a
:class:`~torchsym.models.base.LatentPosterior` itself.

The error of the approximation (measured by ``tests/torchsym/models/test_link.py`` against
Gauss-Hermite quadrature of the logistic integrals):

* ``|sigmoid(x) - Phi(lambda x)| <= 0.0177`` for every ``x``;
* the predictive probability ``E[sigmoid(f)]``, ``f ~ N(m, v)``, is off by at most ``0.0177``
  (the same bound: the error is largest for small ``v``);
* the predictive entropy (local criterion) by at most ``0.06`` nats, at confident predictions
  (``|m|`` about 3.5, small ``v``: probabilities ``0.971`` against ``0.986``, entropies
  ``0.133`` against ``0.075`` nats), and by at most ``0.013`` nats
  where the entropy exceeds ``0.5`` nats (the candidates the criterion ranks first);
* the mutual information of two labels (global criterion) by at most ``0.01`` nats on the
  test's cases (correlations up to 0.99, variances up to 16).

A model whose link cannot be told is refused (:class:`~torchsym.errors.UnknownLinkError`)
rather than silently scored as probit; :func:`likelihood_link` reads the link of a GPyTorch
likelihood (``BernoulliLikelihood`` is probit: it uses the normal CDF).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal, get_args

import torch
from gpytorch.distributions import MultivariateNormal
from torch import Tensor

from torchsym.errors import InputDataError, UnknownLinkError
from torchsym.models.base import LatentPosterior, cross_covariance_fn, model_batch_shape, model_dim
from torchsym.models.noise import model_label_noise

__all__ = [
    "LINKS",
    "LOGISTIC_PROBIT_SCALE",
    "Link",
    "ProbitScaledPosterior",
    "check_link",
    "likelihood_link",
    "resolve_link",
    "to_probit",
]

Link = Literal["probit", "logistic"]
"""The link ``P(y = 1 | f)``: ``Phi(f)`` or ``sigmoid(f)``."""

LINKS: tuple[Link, ...] = get_args(Link)

LOGISTIC_PROBIT_SCALE = math.sqrt(math.pi / 8.0)
"""``lambda`` of ``sigmoid(f) ~ Phi(lambda f)`` (equal slopes at 0)."""


def check_link(link: str, where: str = "link") -> Link:
    """``link`` itself if it is one of :data:`LINKS`.

    Args:
        link: The name.
        where: The argument's name, for the message.

    Raises:
        UnknownLinkError: Naming the argument and the links there are (a ``ValueError``).
    """
    if link not in LINKS:
        raise UnknownLinkError(f"{where} must be one of {list(LINKS)}, got {link!r}")
    return link  # type: ignore[return-value]


def resolve_link(declared: Link | None, link: Link | None, what: str) -> Link:
    """The link to score with: what the model declares, what the caller says, or an error.

    Args:
        declared: What the model tells (``None``: it cannot tell).
        link: What the caller passed (``None``: nothing).
        what: The model, for the messages.

    Returns:
        ``link`` if given (and not contradicted), else ``declared``.

    Raises:
        UnknownLinkError: If neither tells, if ``link`` is not a link, or if the two disagree.
    """
    if link is not None:
        check_link(link)
        if declared is not None and declared != link:
            raise UnknownLinkError(f"link={link!r} contradicts {what}, whose link is {declared!r}")
        return link
    if declared is None:
        raise UnknownLinkError(
            f"the link of {what} is unknown: pass link='probit' (P(y=1) = Phi(f)) or "
            "link='logistic' (sigmoid(f)), or give the model a BernoulliLikelihood as "
            "model.likelihood"
        )
    return declared


def likelihood_link(likelihood: object) -> Link | None:
    """The link of a GPyTorch likelihood, ``None`` where it is not a known binary one.

    ``gpytorch.likelihoods.BernoulliLikelihood`` is probit (``Phi(f)``). A likelihood of another
    class may name its link in a ``link`` attribute (``"probit"`` or ``"logistic"``).

    Args:
        likelihood: A likelihood object, or ``None``.

    Returns:
        ``"probit"``, ``"logistic"`` or ``None``.
    """
    if likelihood is None:
        return None
    declared = getattr(likelihood, "link", None)
    if declared in LINKS:
        return declared
    # by class, without importing anything: the class or one of its bases
    for cls in type(likelihood).__mro__:
        if cls.__module__.startswith("gpytorch.likelihoods") and cls.__name__ in (
            "BernoulliLikelihood",
        ):
            return "probit"
    return None


class ProbitScaledPosterior(torch.nn.Module):
    """A latent posterior scaled by ``scale``: ``f' = scale * f`` (the probit-approximation door).

    With ``scale = LOGISTIC_PROBIT_SCALE`` a logistic model's posterior becomes the probit
    posterior that approximates it. Means scale by ``scale``, variances and covariances by
    ``scale^2``; ``dim``, ``batch_shape`` and ``cross_covariance_with`` pass through.

    Args:
        base: The model's own latent posterior.
        scale: The factor (``> 0``).
    """

    link: Link = "probit"

    def __init__(self, base: LatentPosterior, scale: float = LOGISTIC_PROBIT_SCALE) -> None:
        super().__init__()
        if not scale > 0:
            raise InputDataError(f"scale must be > 0, got {scale}")
        self.base = base
        self.scale = float(scale)

    @property
    def label_noise(self) -> float | Tensor:
        """The flip rate of the labels: the base model's, else 0."""
        return model_label_noise(self.base)

    @property
    def dim(self) -> int | None:
        """The base model's feature dimension, where it reveals it."""
        return model_dim(self.base)

    @property
    def batch_shape(self) -> torch.Size:
        """The base model's batch shape."""
        return model_batch_shape(self.base)

    def marginals(self, X: Tensor) -> tuple[Tensor, Tensor]:
        """Scaled mean and variance, each ``batch x N`` (``X``: ``batch x N x d``)."""
        mean, var = self.base.marginals(X)
        return mean * self.scale, var * self.scale**2

    def cross_covariance(self, X1: Tensor, X2: Tensor) -> Tensor:
        """Scaled ``Cov[f(X1), f(X2)]``, ``batch x N x K``."""
        return self.base.cross_covariance(X1, X2) * self.scale**2

    def cross_covariance_with(self, X2: Tensor) -> Callable[[Tensor], Tensor]:
        """``X1 -> scale^2 Cov[f(X1), f(X2)]`` with the base model's ``X2`` side done once."""
        cov = cross_covariance_fn(self.base, X2)
        s2 = self.scale**2
        return lambda X1: cov(X1) * s2

    def posterior(self, X: Tensor) -> MultivariateNormal:
        """The base model's joint posterior at ``X``, scaled (batch ``batch``, event ``N``)."""
        post = self.base.posterior(X)
        return MultivariateNormal(
            post.mean * self.scale, post.lazy_covariance_matrix * self.scale**2
        )


def to_probit(model: LatentPosterior, link: Link) -> LatentPosterior:
    """The probit posterior that scores ``model``: itself, or scaled for a logistic link.

    Args:
        model: A latent posterior whose labels follow ``link``.
        link: ``"probit"`` or ``"logistic"``.

    Returns:
        ``model`` for probit, a :class:`ProbitScaledPosterior` for logistic.
    """
    if check_link(link) == "probit":
        return model
    return ProbitScaledPosterior(model, LOGISTIC_PROBIT_SCALE)
