r"""Label noise: a teacher who flips an answer with probability ``eps`` (the flip likelihood).

A person answers wrongly now and then. With a flip rate ``eps`` the teacher's answer ``y``
about a situation whose latent is ``f`` follows

.. math::

    p(y = 1 \mid f) = \epsilon + (1 - 2\epsilon)\,\Phi(f),

the probit likelihood pushed through a binary symmetric channel: the symbol holds with
probability ``Phi(f)``, and the answer says so except with probability ``eps``. ``eps = 0`` is
the probit likelihood itself and everything reduces to it exactly (the same code path, the
same numbers). The likelihood is bounded below by ``eps``, so one wrong answer costs at most
``log(1 / eps)`` and no longer drags the posterior as far as it can under ``Phi`` alone; it is
not log-concave (for ``f`` far on the wrong side ``log p`` flattens to ``log eps``), which is
why the Newton fit allows negative site precisions (:mod:`torchsym.models.newton`).

How the pieces use it:

* :class:`~torchsym.models.GPSymbolClassifier` takes ``label_noise=eps`` (a number in
  ``[0, 0.5)``) or ``label_noise="learn"`` (keyword-only). Its fits maximise the ELBO with the
  flip likelihood's expected log-likelihood, by the same Gauss-Hermite quadrature as the
  probit one: the Newton fit through
  :func:`~torchsym.models.newton.expected_log_likelihood`, Adam through
  :func:`flip_log_likelihood` under autograd. ``"learn"`` estimates one ``eps`` per batch
  member by maximising the same ELBO over it in ``[0, MAX_LEARNED_NOISE]``: the Newton fit adds
  a third block step (the exact maximiser over ``eps`` at the current marginals, a concave
  one-dimensional problem), Adam optimises ``eps = MAX_LEARNED_NOISE sigmoid(raw)`` with the
  variational parameters (:class:`FlipBernoulliLikelihood`). No prior is put on ``eps``: with
  few answers the estimate is often 0 (every answer fits) until two answers conflict. The
  ELBO is not concave in ``(q, eps)`` (an answer is explained either by the latent or by the
  noise), so a fit finds a local maximum from where it starts: ``eps = 0.05``, or the previous
  fit's rates when it extends that fit's labels.
* ``predict_proba`` stays the probability that the *symbol* holds, ``Phi(mu / sqrt(1 + s2))``;
  the probability that the teacher *says* yes is :func:`flip_probability` of it.
* The criteria of :mod:`torchsym.acquisition` score the teacher's answers: they read the
  model's noise with :func:`model_label_noise` (the model's ``label_noise`` attribute, else its
  likelihood's; a plug-in model without either is ``eps = 0``), and push the probit
  probabilities through the flip channel.

Shapes: ``eps`` is a float, or a tensor of the model's batch shape (``batch``, a learned one
per member) that broadcasts against ``batch x N`` after :func:`noise_for` appends dimensions.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import torch
from gpytorch.distributions import MultivariateNormal, base_distributions
from gpytorch.likelihoods import BernoulliLikelihood
from torch import Tensor

from torchsym.errors import InputDataError

__all__ = [
    "LEARN",
    "MAX_LABEL_NOISE",
    "MAX_LEARNED_NOISE",
    "FlipBernoulliLikelihood",
    "LabelNoise",
    "check_label_noise",
    "flip_log_likelihood",
    "flip_probability",
    "is_noiseless",
    "model_label_noise",
    "noise_for",
]

LabelNoise = float | Literal["learn"]
"""The classifier's ``label_noise`` option: a flip rate in ``[0, 0.5)`` or ``"learn"``."""

LEARN: Literal["learn"] = "learn"
"""The ``label_noise`` value that learns the flip rate."""

MAX_LABEL_NOISE = 0.5
"""Flip rates must stay below this (at ``0.5`` an answer says nothing)."""

MAX_LEARNED_NOISE = 0.45
"""The largest flip rate ``label_noise="learn"`` estimates (an estimate there says the answers
look like coin flips)."""

_LEARN_START = 0.05
"""Where a learned flip rate starts when there is no previous fit to start from."""


def check_label_noise(value: object, where: str = "label_noise") -> LabelNoise:
    """``value`` as a :data:`LabelNoise`: a float in ``[0, 0.5)`` or ``"learn"``.

    Args:
        value: The option (a number, a numeric string or ``"learn"``).
        where: The argument's name, for the message.

    Returns:
        The float or ``"learn"``.

    Raises:
        InputDataError: Naming ``where`` (a ``ValueError``).
    """
    if value == LEARN:
        return LEARN
    try:
        eps = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        eps = math.nan
    if isinstance(value, bool) or not 0.0 <= eps < MAX_LABEL_NOISE:
        raise InputDataError(
            f"{where} must be a flip rate in [0, {MAX_LABEL_NOISE}) or 'learn', got {value!r}"
        )
    return eps


def is_noiseless(eps: float | Tensor) -> bool:
    """Whether ``eps`` is zero everywhere (then the probit code paths run unchanged)."""
    if isinstance(eps, Tensor):
        return not bool(eps.detach().ne(0).any())
    return eps == 0


def noise_for(eps: float | Tensor, like: Tensor, trailing: int = 1) -> float | Tensor:
    """``eps`` ready to broadcast against ``like`` (``batch x ...``).

    A float as it is; a ``batch`` tensor with ``trailing`` singleton dimensions appended
    (``batch x 1`` against ``batch x N``), in ``like``'s dtype and device.

    Args:
        eps: A flip rate, or one per batch member (``batch``).
        like: The tensor it will meet.
        trailing: The dimensions ``like`` has beyond the batch.

    Returns:
        A float, or a tensor of shape ``batch x 1 x ... x 1``.
    """
    if not isinstance(eps, Tensor):
        return eps
    return eps.to(like).reshape(*eps.shape, *(1,) * trailing)


def flip_probability(p: Tensor, eps: float | Tensor) -> Tensor:
    """``eps + (1 - 2 eps) p``: the probability that a flipped label is 1 (elementwise).

    Args:
        p: Probabilities of the noise-free label, any shape.
        eps: The flip rate, broadcastable with ``p`` (see :func:`noise_for`).

    Returns:
        The flipped probabilities, the broadcast shape (``p`` itself where ``eps`` is 0).
    """
    if is_noiseless(eps):
        return p
    return eps + (1.0 - 2.0 * eps) * p


def flip_log_likelihood(log_cdf: Tensor, eps: float | Tensor) -> Tensor:
    """``log(eps + (1 - 2 eps) Phi(t))`` from ``log Phi(t)``, stable in both tails.

    ``logaddexp(log eps, log(1 - 2 eps) + log Phi(t))``; differentiable in ``t`` and in a
    tensor ``eps``. For ``eps = 0`` it returns ``log_cdf`` itself.

    Args:
        log_cdf: ``log Phi(t)``, any shape.
        eps: The flip rate in ``[0, 0.5)``, broadcastable with ``log_cdf``.

    Returns:
        The log-likelihood of the flipped label, the broadcast shape.
    """
    if not isinstance(eps, Tensor):
        if eps == 0:
            return log_cdf
        return torch.logaddexp(log_cdf.new_tensor(math.log(eps)), math.log1p(-2 * eps) + log_cdf)
    return torch.logaddexp(eps.log(), torch.log1p(-2 * eps) + log_cdf)


def model_label_noise(model: object) -> float | Tensor:
    """The flip rate a model declares: its ``label_noise``, else its likelihood's, else 0.

    Args:
        model: Any model (a plug-in model without the attribute is noise-free).

    Returns:
        A float, or a tensor of the model's batch shape (detached).

    Raises:
        InputDataError: For a declared value that is not a flip rate in ``[0, 0.5)`` (e.g.
            ``"learn"`` on a model that has not been fitted yet).
    """
    found: Any = getattr(model, "label_noise", None)
    if found is None:
        found = getattr(getattr(model, "likelihood", None), "label_noise", None)
    if found is None:
        return 0.0
    what = f"{type(model).__name__}.label_noise"
    if isinstance(found, Tensor):
        eps = found.detach()
        if eps.is_floating_point() and bool(((eps >= 0) & (eps < MAX_LABEL_NOISE)).all()):
            return eps
        raise InputDataError(f"{what} must hold flip rates in [0, {MAX_LABEL_NOISE})")
    eps = check_label_noise(found, what)
    if eps == LEARN:
        raise InputDataError(f"{what} is 'learn' and not learned yet: fit the model first")
    return eps  # type: ignore[return-value]


class FlipBernoulliLikelihood(BernoulliLikelihood):
    """GPyTorch's probit Bernoulli likelihood with flipped labels, ``eps + (1 - 2 eps) Phi(f)``.

    A :class:`~gpytorch.likelihoods.BernoulliLikelihood` (so the probit link is read from it
    as before) whose ``forward``, ``marginal`` and ``expected_log_prob`` are the flip
    likelihood's; ``expected_log_prob`` uses GPyTorch's Gauss-Hermite quadrature of
    :func:`flip_log_likelihood`. A set rate is a constant; a learned one is a parameter per
    batch member, ``eps = MAX_LEARNED_NOISE sigmoid(raw_label_noise)``, which
    :func:`~torchsym.models.variational.adam` optimises with the model's.

    Args:
        label_noise: The flip rate in ``[0, 0.5)``, or ``"learn"``.

    Raises:
        InputDataError: For another value.
    """

    link: Literal["probit"] = "probit"

    def __init__(self, label_noise: LabelNoise) -> None:
        super().__init__()
        eps = check_label_noise(label_noise)
        self.learned = eps == LEARN
        self._fixed = 0.0 if self.learned else float(eps)
        raw = torch.nn.Parameter(_raw(_LEARN_START)) if self.learned else None
        self.register_parameter("raw_label_noise", raw)

    def noise(self) -> float | Tensor:
        """``eps``: the set float, or the learned ``batch`` tensor (differentiable)."""
        if not self.learned:
            return self._fixed
        return MAX_LEARNED_NOISE * torch.sigmoid(self.raw_label_noise)

    @property
    def label_noise(self) -> float | Tensor:
        """``eps``: the set float, or the learned ``batch`` tensor (detached)."""
        eps = self.noise()
        return eps.detach() if isinstance(eps, Tensor) else eps

    def start(self, batch_shape: torch.Size, like: Tensor, previous: Tensor | None) -> None:
        """A learned rate's starting values for a fit: ``previous`` (``batch``) or 0.05.

        Args:
            batch_shape: The fit's batch shape.
            like: Gives dtype and device.
            previous: The previous fit's rates, ``batch``, or ``None``.
        """
        eps = like.new_full(batch_shape, _LEARN_START) if previous is None else previous.to(like)
        self.set_learned(eps)

    def set_learned(self, eps: Tensor) -> None:
        """Make the learned rates ``eps`` (``batch``, in ``[0, MAX_LEARNED_NOISE]``)."""
        with torch.no_grad():
            self.raw_label_noise = torch.nn.Parameter(_raw(eps.detach().clone()))

    def forward(self, function_samples: Tensor, *args: Any, **kwargs: Any) -> Any:
        """``Bernoulli(eps + (1 - 2 eps) Phi(f))`` at latent samples ``f`` (``... x n``)."""
        p = base_distributions.Normal(0, 1).cdf(function_samples)
        return base_distributions.Bernoulli(probs=flip_probability(p, self._per_label(p)))

    def marginal(self, function_dist: MultivariateNormal, *args: Any, **kwargs: Any) -> Any:
        """``Bernoulli(eps + (1 - 2 eps) Phi(mu / sqrt(1 + s2)))``, ``batch x n``."""
        h = function_dist.mean / torch.sqrt(1 + function_dist.variance)
        p = torch.special.ndtr(h)
        return base_distributions.Bernoulli(probs=flip_probability(p, self._per_label(p)))

    def expected_log_prob(
        self, observations: Tensor, function_dist: MultivariateNormal, *params: Any, **kwargs: Any
    ) -> Tensor:
        """``E[log p(y | f)]`` per label by Gauss-Hermite quadrature, ``batch x n``."""
        sign = observations.mul(2).sub(1)
        eps = self._per_label(function_dist.mean)
        return self.quadrature(
            lambda f: flip_log_likelihood(torch.special.log_ndtr(f * sign), eps), function_dist
        )

    def _per_label(self, like: Tensor) -> float | Tensor:
        """``eps`` against ``batch x n`` values (a learned one: ``batch x 1``)."""
        return noise_for(self.noise(), like)


def _raw(eps: float | Tensor) -> Tensor:
    """``logit(eps / MAX_LEARNED_NOISE)``, clamped away from the infinite ends."""
    u = eps if isinstance(eps, Tensor) else torch.tensor(eps, dtype=torch.float64)
    tiny = torch.finfo(u.dtype).eps
    return torch.logit((u / MAX_LEARNED_NOISE).clamp(tiny, 1 - tiny))
