r"""Acquisition functions for pool-based active learning of symbol classifiers.

The paper (Kulick et al., *Active Learning for Teaching a Robot Grounded Relational Symbols*,
IJCAI 2013, Sec. 3.2) scores a pool of physically feasible candidate situations by

* **local** uncertainty (eq. 4): the predictive entropy ``v_D(x) = H(y(x) | D)``;
* **global** uncertainty reduction (eqs. 2-3): ``Upsilon(D) - E_y'[Upsilon(D u {(x', y')})]``
  with the integrated entropy ``Upsilon(D) = int v_D(x) dx`` estimated by the mean over ``K``
  reference situations (Monte-Carlo integration, [Cohn et al., 1996]);
* **random** choice, the baseline.

Model. ``P(y = 1 | x) = Phi(f(x))`` with a Gaussian (variational) posterior over the latent
``f`` given ``D``. Equivalently ``y = 1[f(x) + eps > 0]`` with ``eps ~ N(0, 1)``, so the
predictive probability is ``p(x) = Phi(h)`` with ``h = mu / sqrt(1 + s2)`` and the local score
is the binary entropy ``H(p) = -p log p - (1 - p) log(1 - p)`` (nats).

Global criterion in closed form. Take a candidate ``c`` and a reference ``r`` with jointly
Gaussian latents: means ``mc, mr``, variances ``vc, vr``, covariance ``c``. Under an *exact*
Bayesian update of this Gaussian posterior, the expected entropy of ``y_r`` after the label
``y_c`` is ``H(y_r | y_c, D)``, so the per-reference reduction is the mutual information

.. math::

    H(y_r | D) - \sum_{y} p(y_c = y | D)\, H(y_r | y_c = y, D) = I(y_c; y_r | D) \ge 0,

and eq. 3 becomes ``mean_r I(y_c; y_r | D)`` (the expected predictive information gain of the
architecture notes). The 2 x 2 table of ``(y_c, y_r)`` needs one bivariate normal probability:
the standardised ``(f + eps - m) / sqrt(1 + v)`` are jointly normal with correlation
``rho = c / sqrt((1 + vc)(1 + vr))``, so with ``hc = mc / sqrt(1 + vc)``,
``hr = mr / sqrt(1 + vr)``

.. math::

    p_{11} = \Phi_2(h_c, h_r; \rho), \quad p_{1\cdot} = \Phi(h_c), \quad
    p_{\cdot 1} = \Phi(h_r).

We never form ``p11`` by itself: the Drezner-Wesolowsky / Plackett identity gives the
*dependence term* directly,

.. math::

    \delta = \Phi_2(h, k; \rho) - \Phi(h)\Phi(k)
           = \frac{1}{2\pi}\int_0^{\arcsin\rho}
             \exp\Big(-\frac{h^2 + k^2 - 2hk\sin t}{2\cos^2 t}\Big)\,dt,

and the table is ``p_ij = a_ij +- delta`` with ``a_ij`` the product of the marginals
(``+`` on the diagonal). Then ``I = sum_ij p_ij log1p(+-delta / a_ij)``, accurate even when the
dependence is tiny (far references), where the textbook ``H(y_r) - E H(y_r | y_c)`` loses all
its digits to cancellation. The integral is evaluated as in Genz (2004), *Numerical computation
of rectangular bivariate and trivariate normal and t probabilities*, Stat. Comput. 14:
Gauss-Legendre quadrature with 6, 12 or 20 nodes for ``|rho| < 0.3, 0.75, 0.925``, and for
``|rho| >= 0.925`` (where the integrand of the form above develops a boundary layer at
``t -> pi / 2``) the substitution in ``sqrt(1 - rho^2)`` with the asymptotic expansion of Genz's
algorithm, again with 20 nodes. Accuracy is about ``1e-15`` in float64 at all ``rho``
(``|rho| = 1`` exactly included). Nodes come from :func:`numpy.polynomial.legendre.leggauss`
and are held as buffers of :class:`GlobalEntropyReduction`, so ``.to(device)`` moves them.

Two approximations, for comparison and as the paper's reference:

* ``method="adf"``: one assumed-density (EP site) update of ``f_c`` per label ``y``
  (``s = 2y - 1``, ``z = s mc / sqrt(1 + vc)``, ``lam = N(z) / Phi(z)``):
  ``mc' = mc + s vc lam / sqrt(1 + vc)``, ``vc' = vc - vc^2 lam (z + lam) / (1 + vc)``,
  propagated to ``f_r`` by Gaussian conditioning on ``f_c``
  (``mr' = mr + (c / vc)(mc' - mc)``, ``vr' = vr - (c / vc)^2 (vc - vc')``); the reduction is
  ``H(y_r | D) - sum_y p(y_c = y) H(Phi(mr' / sqrt(1 + vr')))``. The moments of ``f_r | y_c``
  are exact, its Gaussian shape is not, so values may dip slightly below zero.
* ``method="refit"``: the paper's brute force; refit the classifier on ``D u {(x_c, y)}`` for
  every candidate and label (one batched fit of ``R * N * 2`` classifiers) and average the
  predictive entropy over the references. Slow on purpose; an estimate with fitting noise,
  so it is not clipped at zero either.

Shapes (``ARCHITECTURE.md``): ``R`` batched models, ``N`` candidates, ``K`` references, ``d``
features; inputs ``batch x N x d`` (or ``N x d``), scores ``batch x N`` where ``batch`` is the
model's batch shape broadcast with that of the inputs. :class:`~torchsym.models.gp_classifier.GPSymbolClassifier`
supports ``batch = (R,)``; any object with ``marginals`` and ``cross_covariance`` following the
same broadcasting rules (e.g. a mock with ``R1 x R2``) works, and a plain GPyTorch model is
wrapped by :class:`GPyTorchPosterior`. A model may also offer ``cross_covariance_with(X_ref)``
(a function of the candidates), so that the global criterion computes the reference side of
the covariance once rather than per chunk of candidates.

Example:
    >>> import torch
    >>> from torchsym.models.gp_classifier import GPSymbolClassifier
    >>> X = torch.tensor([[0.0, 0.0], [2.0, 0.0]], dtype=torch.float64)
    >>> clf = GPSymbolClassifier(iterations=20).fit(X, torch.tensor([1.0, 0.0]).double())
    >>> pool = torch.rand(7, 2, dtype=torch.float64)
    >>> refs = torch.rand(5, 2, dtype=torch.float64)
    >>> GlobalEntropyReduction(clf, refs)(pool).shape
    torch.Size([7])
    >>> local_entropy(clf, pool).shape
    torch.Size([7])
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any, Literal, NamedTuple, Protocol, runtime_checkable

import gpytorch
import numpy as np
import torch
from torch import Tensor

__all__ = [
    "AcquisitionFunction",
    "GPyTorchPosterior",
    "GlobalEntropyReduction",
    "LatentPosterior",
    "LocalEntropy",
    "RandomScore",
    "as_latent_posterior",
    "binary_entropy",
    "bivariate_normal_cdf",
    "global_entropy_reduction",
    "local_entropy",
    "probit_mutual_information",
    "random_score",
]

Method = Literal["closed_form", "adf", "refit"]

_TWO_PI = 2.0 * math.pi
_SQRT_TWO_PI = math.sqrt(_TWO_PI)
_HIGH_RHO = 0.925
# (upper bound of |rho|, Gauss-Legendre nodes) for the low-correlation regime (Genz 2004)
_LOW_REGIMES: tuple[tuple[float, int], ...] = ((0.3, 6), (0.75, 12), (_HIGH_RHO, 20))
_HIGH_NODES = 20
_SERIES_RHO = 0.25
_SERIES_TERMS = 20
"""Below ``|rho| = 0.25`` the MI uses 20 terms of the tetrachoric series (error < 3e-15)."""
_ELEMENTS_PER_CHUNK = 1 << 17
"""Default bound on ``batch * N_chunk * K`` in the closed form and ADF (memory and cache)."""


# --------------------------------------------------------------------------- protocols
@runtime_checkable
class LatentPosterior(Protocol):
    """What the acquisition functions need of a model: the Gaussian latent posterior."""

    def marginals(self, X: Tensor) -> tuple[Tensor, Tensor]:
        """Mean and variance of ``f`` at ``batch x N x d`` inputs, each ``batch x N``."""
        ...

    def cross_covariance(self, X1: Tensor, X2: Tensor) -> Tensor:
        """``Cov[f(X1), f(X2)]`` for ``batch x N x d`` and ``batch x K x d``: ``batch x N x K``."""
        ...


class GPyTorchPosterior(torch.nn.Module):
    """Adapter giving a GPyTorch model the :class:`LatentPosterior` interface.

    ``marginals(X)`` reads the mean and variance of ``model(X)``; ``cross_covariance(X1, X2)``
    evaluates ``model`` once at the concatenated inputs ``[X1, X2]`` (``batch x (N + K) x d``)
    and returns the off-diagonal block of its covariance. The model must be in eval mode
    (``model.eval()``): in train mode GPyTorch returns a different distribution (the prior
    for an ``ExactGP``), so the adapter refuses rather than silently scoring the wrong thing.
    It sees the model's own input space: a :class:`~torchsym.models.gp_classifier.GPSymbolClassifier`'s
    ``gp`` works on standardised features when ``loc`` / ``scale`` are set.

    Args:
        model: A GPyTorch ``ApproximateGP`` or ``ExactGP`` (anything whose call returns a
            :class:`~gpytorch.distributions.MultivariateNormal` over the latent ``f``).

    Example:
        >>> import torch
        >>> from torchsym.models.gp_classifier import GPSymbolClassifier
        >>> X = torch.tensor([[0.0], [2.0]], dtype=torch.float64)
        >>> clf = GPSymbolClassifier(iterations=5).fit(X, torch.tensor([1.0, 0.0]).double())
        >>> post = GPyTorchPosterior(clf.gp)
        >>> post.cross_covariance(torch.zeros(3, 1).double(), torch.ones(4, 1).double()).shape
        torch.Size([3, 4])
    """

    def __init__(self, model: torch.nn.Module) -> None:
        super().__init__()
        self.model = model

    @property
    def dim(self) -> int | None:
        """The feature dimension ``d``, where the model reveals it (else ``None``)."""
        X = self._inputs()
        return None if X is None else int(X.shape[-1])

    @property
    def batch_shape(self) -> torch.Size:
        """The model's batch shape, where it reveals it (else ``()``)."""
        X = self._inputs()
        return torch.Size(()) if X is None else X.shape[:-2]

    def _inputs(self) -> Tensor | None:
        strategy = getattr(self.model, "variational_strategy", None)
        if strategy is not None and hasattr(strategy, "inducing_points"):
            return strategy.inducing_points
        train = getattr(self.model, "train_inputs", None)
        if train:
            return train[0]
        return None

    def _posterior(self, X: Tensor) -> gpytorch.distributions.MultivariateNormal:
        if self.model.training:
            raise ValueError(
                "GPyTorchPosterior: the GPyTorch model is in train mode; call model.eval() "
                "so that model(X) is the posterior"
            )
        with torch.no_grad():
            return self.model(X)

    def marginals(self, X: Tensor) -> tuple[Tensor, Tensor]:
        """Posterior mean and variance of the latent ``f``.

        Args:
            X: Inputs, ``batch x N x d`` (or ``N x d``).

        Returns:
            ``(mean, variance)``, each ``batch x N``.
        """
        out = self._posterior(X)
        return out.mean, out.variance

    def cross_covariance(self, X1: Tensor, X2: Tensor) -> Tensor:
        """Posterior covariance of the latent values at two sets of inputs.

        Args:
            X1: Inputs, ``batch x N x d`` (or ``N x d``).
            X2: Inputs, ``batch x K x d`` (or ``K x d``).

        Returns:
            ``Cov[f(X1), f(X2)]``, ``batch x N x K``.
        """
        batch = torch.broadcast_shapes(X1.shape[:-2], X2.shape[:-2])
        n = X1.shape[-2]
        X1 = X1.expand(*batch, *X1.shape[-2:])
        X2 = X2.to(X1).expand(*batch, *X2.shape[-2:])
        joint = self._posterior(torch.cat([X1, X2], dim=-2))  # batch x (N + K)
        return joint.lazy_covariance_matrix[..., :n, n:].to_dense()


def as_latent_posterior(model: Any) -> Any:
    """``model`` itself if it has ``marginals`` and ``cross_covariance``, else wrapped.

    Args:
        model: A :class:`~torchsym.models.gp_classifier.GPSymbolClassifier`, any :class:`LatentPosterior`,
            or a GPyTorch model (wrapped in :class:`GPyTorchPosterior`).

    Raises:
        TypeError: For anything else.
    """
    if hasattr(model, "marginals") and hasattr(model, "cross_covariance"):
        return model
    if isinstance(model, gpytorch.models.GP):
        return GPyTorchPosterior(model)
    raise TypeError(
        "model must provide marginals(X) and cross_covariance(X1, X2) or be a GPyTorch model, "
        f"got {type(model).__name__}"
    )


def _model_dim(model: Any) -> int | None:
    d = getattr(model, "dim", None)
    if isinstance(d, int):
        return d
    X = getattr(model, "train_X", None)
    if isinstance(X, Tensor):
        return int(X.shape[-1])
    return None


def _model_batch_shape(model: Any) -> torch.Size:
    try:
        return torch.Size(getattr(model, "batch_shape", ()))
    except RuntimeError:  # e.g. an unfitted classifier
        return torch.Size(())


def _check_inputs(X: Tensor, name: str, d: int | None, what: str = "pool") -> Tensor:
    """Validate ``batch x N x d`` inputs: a tensor, >= 2-D, width ``d``, non-empty, finite."""
    if not isinstance(X, Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(X).__name__}")
    if X.dim() < 2:
        raise ValueError(f"{name} must have shape (batch x N x d) or (N x d), got {tuple(X.shape)}")
    if d is not None and X.shape[-1] != d:
        raise ValueError(
            f"{name} has shape {tuple(X.shape)}, expected (... x {X.shape[-2]} x {d}): "
            f"feature dimension {X.shape[-1]} instead of {d}"
        )
    if X.shape[-2] == 0 or X.numel() == 0:
        raise ValueError(f"{name}: empty {what} (shape {tuple(X.shape)})")
    if not X.is_floating_point():
        X = X.to(torch.get_default_dtype())
    if not torch.isfinite(X).all():
        bad = (~torch.isfinite(X)).nonzero()[0].tolist()
        raise ValueError(
            f"{name} contains NaN or inf (first at index {bad}, shape {tuple(X.shape)})"
        )
    return X


# --------------------------------------------------------------------------- numerics
def _legendre_01(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on ``[0, 1]`` (weights sum to 1)."""
    x, w = np.polynomial.legendre.leggauss(n)
    return (x + 1.0) / 2.0, w / 2.0


Rules = Mapping[int, tuple[Tensor, Tensor]]
_RULE_CACHE: dict[tuple[int, torch.dtype, torch.device], tuple[Tensor, Tensor]] = {}


def _rule(n: int, like: Tensor, rules: Rules | None) -> tuple[Tensor, Tensor]:
    if rules is not None and n in rules:
        u, w = rules[n]
        return u.to(like), w.to(like)
    key = (n, like.dtype, like.device)
    if key not in _RULE_CACHE:
        u, w = _legendre_01(n)
        _RULE_CACHE[key] = (
            torch.as_tensor(u, dtype=like.dtype, device=like.device),
            torch.as_tensor(w, dtype=like.dtype, device=like.device),
        )
    return _RULE_CACHE[key]


def _delta_low(h: Tensor, k: Tensor, r: Tensor, u: Tensor, w: Tensor) -> Tensor:
    """``Phi2(h, k; r) - Phi(h) Phi(k)`` for ``|r| < 0.925`` (flat ``M`` tensors)."""
    asr = torch.asin(r)  # M
    sn = torch.sin(asr[:, None] * u)  # M x n: sin t at the nodes t = asr * u
    hk = (h * k)[:, None]
    hs = ((h * h + k * k) / 2)[:, None]
    e = torch.exp((sn * hk - hs) / (1 - sn * sn))  # M x n
    return asr * (e @ w) / _TWO_PI


def _bvnu_high(h: Tensor, k: Tensor, r: Tensor, u: Tensor, w: Tensor) -> Tensor:
    """``P(X > h, Y > k)`` for ``|r| >= 0.925`` (Genz 2004; flat ``M`` tensors)."""
    neg = r < 0
    k = torch.where(neg, -k, k)
    hk = h * k
    as_ = (1 - r) * (1 + r)
    interior = as_ > 0
    as_ = torch.where(interior, as_, torch.ones_like(as_))  # |r| = 1: no integral part
    a = as_.sqrt()
    bs = (h - k) ** 2
    c = (4 - hk) / 8
    d = (12 - hk) / 16
    asr = -(bs / as_ + hk) / 2
    zero = torch.zeros_like(h)
    bvn = torch.where(
        asr > -100,
        a * torch.exp(asr) * (1 - c * (bs - as_) * (1 - d * bs / 5) / 3 + c * d * as_ * as_ / 5),
        zero,
    )
    b = bs.sqrt()
    sp = _SQRT_TWO_PI * torch.special.ndtr(-b / a)
    tail = torch.exp(-hk / 2) * sp * b * (1 - c * bs * (1 - d * bs / 5) / 3)
    bvn = bvn - torch.where(hk > -100, tail, zero)
    xs = (a[:, None] * u) ** 2  # M x n
    rs = torch.sqrt(1 - xs)
    asr_n = -(bs[:, None] / xs + hk[:, None]) / 2
    sp_n = 1 + c[:, None] * xs * (1 + d[:, None] * xs)
    ep = torch.exp(-hk[:, None] * xs / (2 * (1 + rs) ** 2)) / rs
    terms = torch.where(asr_n > -100, torch.exp(asr_n) * (ep - sp_n), torch.zeros_like(xs))
    bvn = bvn + a * (terms @ w)
    bvn = torch.where(interior, -bvn / _TWO_PI, zero)
    ndtr = torch.special.ndtr
    pos = bvn + ndtr(-torch.maximum(h, k))
    gap = torch.where(h < 0, ndtr(k) - ndtr(h), ndtr(-h) - ndtr(-k))
    negv = torch.where(h >= k, -bvn, gap - bvn)
    return torch.where(neg, negv, pos)


def _bvn_delta(h: Tensor, k: Tensor, r: Tensor, rules: Rules | None = None) -> Tensor:
    """``Phi2(h, k; r) - Phi(h) Phi(k)`` elementwise (broadcast; finite ``h``, ``k``)."""
    h, k, r = torch.broadcast_tensors(h, k, r)
    shape = h.shape
    h, k, r = h.reshape(-1), k.reshape(-1), r.reshape(-1)
    out = torch.full_like(h, float("nan"))
    a = r.abs()
    lo = 0.0
    for hi, n in _LOW_REGIMES:
        idx = ((a >= lo) & (a < hi)).nonzero().squeeze(-1)
        lo = hi
        if idx.numel():
            u, w = _rule(n, h, rules)
            out[idx] = _delta_low(h[idx], k[idx], r[idx], u, w)
    idx = (a >= _HIGH_RHO).nonzero().squeeze(-1)
    if idx.numel():
        u, w = _rule(_HIGH_NODES, h, rules)
        hi_, ki_ = h[idx], k[idx]
        p = _bvnu_high(-hi_, -ki_, r[idx].clamp(-1, 1), u, w)
        out[idx] = p - torch.special.ndtr(hi_) * torch.special.ndtr(ki_)
    return out.reshape(shape)


def _hermite_functions(x: Tensor, m: int) -> list[Tensor]:
    """``g_j(x) = phi(x) He_j(x) / sqrt(j!)`` for ``j < m`` (stable three-term recurrence)."""
    g = [torch.exp(-0.5 * x * x) / _SQRT_TWO_PI]
    if m > 1:
        g.append(x * g[0])
    for j in range(1, m - 1):
        g.append((x * g[j] - math.sqrt(j) * g[j - 1]) / math.sqrt(j + 1))
    return g


def _delta_series(h: Tensor, k: Tensor, rho: Tensor, m: int = _SERIES_TERMS) -> Tensor:
    """Tetrachoric series ``delta = sum_j rho^(j+1) / (j+1) g_j(h) g_j(k)`` (Horner in rho).

    ``h`` and ``k`` may be un-broadcast (``batch x N x 1``, ``batch x 1 x K``): the Hermite
    functions cost ``O(N + K)``, the series ``2m`` multiply-adds per pair, no transcendentals.
    """
    gh = _hermite_functions(h, m)
    gk = _hermite_functions(k, m)
    t = (gh[m - 1] / m) * gk[m - 1]
    for j in range(m - 2, -1, -1):
        t = torch.addcmul((gh[j] / (j + 1)) * gk[j], rho, t)
    return rho * t


def bivariate_normal_cdf(h: Tensor, k: Tensor, rho: Tensor, rules: Rules | None = None) -> Tensor:
    r"""``Phi2(h, k; rho) = P(X <= h, Y <= k)`` for standard normals with correlation ``rho``.

    Genz's (2004) algorithm in batched torch: the Drezner-Wesolowsky integral by
    Gauss-Legendre quadrature for ``|rho| < 0.925`` and the ``sqrt(1 - rho^2)`` substitution
    with asymptotic expansion above (see the module docstring); about ``1e-15`` absolute error
    in float64. Infinite ``h`` or ``k`` are allowed.

    Args:
        h: Upper limits of ``X``, any shape broadcastable with ``k`` and ``rho``.
        k: Upper limits of ``Y``.
        rho: Correlations in ``[-1, 1]``.
        rules: Optional Gauss-Legendre rules on ``[0, 1]`` by node count (else cached).

    Returns:
        The probabilities, the broadcast shape, in ``[0, 1]``.

    Example:
        >>> import torch
        >>> z = torch.zeros(1, dtype=torch.float64)
        >>> bivariate_normal_cdf(z, z, torch.tensor([0.5], dtype=torch.float64))  # 1/4 + 1/12
        tensor([0.3333], dtype=torch.float64)
    """
    h, k, rho = torch.broadcast_tensors(*torch.atleast_1d(h, k, rho))
    finite = torch.isfinite(h) & torch.isfinite(k)
    hf = torch.where(finite, h, torch.zeros_like(h))
    kf = torch.where(finite, k, torch.zeros_like(k))
    delta = torch.where(finite, _bvn_delta(hf, kf, rho, rules), torch.zeros_like(h))
    return (torch.special.ndtr(h) * torch.special.ndtr(k) + delta).clamp(0, 1)


def binary_entropy(p: Tensor) -> Tensor:
    """Entropy in nats of a Bernoulli with success probability ``p`` (elementwise)."""
    return -(torch.special.xlogy(p, p) + torch.special.xlogy(1 - p, 1 - p))


def _entropy_of_h(h: Tensor) -> Tensor:
    """Binary entropy of ``Phi(h)``, accurate in both tails (log_ndtr)."""
    return -(
        torch.special.ndtr(h) * torch.special.log_ndtr(h)
        + torch.special.ndtr(-h) * torch.special.log_ndtr(-h)
    )


class _Side(NamedTuple):
    """Per-point quantities of one side (candidates or references) of the pair table."""

    h: Tensor  # mean / sqrt(1 + var)
    inv_s: Tensor  # 1 / sqrt(1 + var)
    p: Tensor  # Phi(h) = P(y = 1)
    q: Tensor  # Phi(-h) = P(y = 0)
    entropy: Tensor  # H(y)
    g: list[Tensor]  # Hermite functions g_j(h), j < _SERIES_TERMS


def _side(mean: Tensor, var: Tensor) -> _Side:
    inv_s = torch.rsqrt(1 + var)
    h = mean * inv_s
    return _Side(
        h,
        inv_s,
        torch.special.ndtr(h),
        torch.special.ndtr(-h),
        _entropy_of_h(h),
        _hermite_functions(h, _SERIES_TERMS),
    )


def _pair_table_entropy(c: _Side, r: _Side, cov: Tensor, rules: Rules | None) -> Tensor:
    """``H(y_c, y_r)`` of the 2 x 2 label table for every pair (``I = H_c + H_r - this``).

    ``c`` fields broadcast as ``batch x N x 1``, ``r`` fields as ``batch x 1 x K``, ``cov``
    is ``batch x N x K``. Work per pair: ``rho``, the series (``2m`` in-place multiply-adds),
    Genz's quadrature only where ``|rho| >= 0.25``, and four ``p log p``.
    """
    shape = torch.broadcast_shapes(c.h.shape, r.h.shape, cov.shape)
    rho = (cov * c.inv_s).expand(shape).contiguous()  # batch x N x K
    rho.mul_(r.inv_s).clamp_(-1, 1)
    m = len(c.g)
    delta = torch.zeros(shape, dtype=rho.dtype, device=rho.device)
    for j in range(m - 1, -1, -1):  # Horner: delta = rho (A_0 + rho (A_1 + ...))
        if j < m - 1:
            delta.mul_(rho)
        delta.addcmul_(c.g[j] / (j + 1), r.g[j])
    delta.mul_(rho)
    big = (rho.abs() >= _SERIES_RHO).nonzero(as_tuple=True)  # few pairs, usually
    if big[0].numel():
        delta[big] = _bvn_delta(c.h.expand(shape)[big], r.h.expand(shape)[big], rho[big], rules)
    # p log p as p * log(p) on p clamped to the smallest normal number: much faster than entr
    tiny = torch.finfo(delta.dtype).tiny
    p11 = delta.addcmul_(c.p, r.p).clamp_(tiny, 1)  # in place: delta is not needed any more
    ent = p11 * p11.log()
    p10 = torch.sub(c.p, p11).clamp_(min=tiny)
    ent.addcmul_(p10, p10.log())
    p01 = torch.sub(r.p, p11).clamp_(min=tiny)
    ent.addcmul_(p01, p01.log())
    p00 = torch.sub(c.q, p01).clamp_(min=tiny)
    ent.addcmul_(p00, p00.log())
    ent.neg_()
    return ent


def probit_mutual_information(
    mean_c: Tensor,
    var_c: Tensor,
    mean_r: Tensor,
    var_r: Tensor,
    cov: Tensor,
    rules: Rules | None = None,
) -> Tensor:
    r"""``I(y_c; y_r)`` for probit labels of jointly Gaussian latents (nats, elementwise).

    ``y = 1[f + eps > 0]``, ``eps ~ N(0, 1)``; ``(f_c, f_r)`` Gaussian with the given means,
    variances and covariance. ``I = H(y_c) + H(y_r) - H(y_c, y_r)`` with the table from
    ``delta = Phi2 - Phi Phi`` (module docstring); ``>= 0`` (clamped against rounding).
    Absolute error about ``1e-15`` in float64.

    Args:
        mean_c: Means of ``f_c``; all arguments broadcast together (e.g. ``batch x N x 1``).
        var_c: Variances of ``f_c``.
        mean_r: Means of ``f_r`` (e.g. ``batch x 1 x K``).
        var_r: Variances of ``f_r``.
        cov: ``Cov[f_c, f_r]`` (e.g. ``batch x N x K``).
        rules: Optional Gauss-Legendre rules (see :func:`bivariate_normal_cdf`).

    Returns:
        The mutual information, the broadcast shape.

    Example:
        >>> import torch
        >>> t = torch.tensor([0.0], dtype=torch.float64)
        >>> v = torch.tensor([1.0], dtype=torch.float64)
        >>> float(probit_mutual_information(t, v, t, v, t))  # independent labels
        0.0
    """
    c, r = _side(mean_c, var_c), _side(mean_r, var_r)
    ent = _pair_table_entropy(c, r, cov, rules)
    return ((c.entropy + r.entropy) - ent).clamp_(min=0)


def _adf_reduction(
    mean_c: Tensor, var_c: Tensor, mean_r: Tensor, var_r: Tensor, cov: Tensor
) -> Tensor:
    """``H(y_r) - E_y[H(y_r | ADF update with (c, y))]``, elementwise (see module docstring)."""
    sc = torch.sqrt(1 + var_c)
    h_c = mean_c / sc
    pc = torch.special.ndtr(h_c)
    beta = cov / var_c  # regression of f_r on f_c
    expected = torch.zeros((), dtype=cov.dtype, device=cov.device)
    for s, weight in ((1.0, pc), (-1.0, 1 - pc)):
        z = s * h_c
        lam = torch.exp(-0.5 * z * z - 0.5 * math.log(_TWO_PI) - torch.special.log_ndtr(z))
        m_new = mean_c + s * var_c * lam / sc
        v_new = (var_c - var_c**2 * lam * (z + lam) / (1 + var_c)).clamp(min=0)
        mr_new = mean_r + beta * (m_new - mean_c)
        vr_new = (var_r - beta**2 * (var_c - v_new)).clamp(min=0)
        expected = expected + weight * _entropy_of_h(mr_new / torch.sqrt(1 + vr_new))
    return _entropy_of_h(mean_r / torch.sqrt(1 + var_r)) - expected


# --------------------------------------------------------------------------- modules
class AcquisitionFunction(torch.nn.Module, ABC):
    """Abstract base: scores a pool of candidate situations.

    Subclasses implement :meth:`forward`; :meth:`_check_X` is the one place where inputs are
    validated. The model is registered as a submodule when it is one.

    Args:
        model: A :class:`~torchsym.models.gp_classifier.GPSymbolClassifier`, any object with ``marginals``
            and ``cross_covariance`` (:class:`LatentPosterior`), or a GPyTorch model (wrapped
            in :class:`GPyTorchPosterior`).
    """

    def __init__(self, model: Any) -> None:
        super().__init__()
        self.model = as_latent_posterior(model)

    @abstractmethod
    def forward(self, X: Tensor) -> Tensor:
        """Score candidates.

        Args:
            X: Candidates, ``batch x N x d`` (or ``N x d``).

        Returns:
            Scores, ``batch x N`` (higher: more informative).
        """

    def _check_X(self, X: Tensor, name: str = "X", what: str = "pool") -> Tensor:  # noqa: N802
        """Validate ``batch x N x d`` inputs against the model's feature dimension.

        Raises:
            TypeError: If ``X`` is not a tensor.
            ValueError: Naming ``name``, with the actual and expected shape, for a wrong
                rank or width, NaN / inf entries, or an empty set ("empty pool").
        """
        return _check_inputs(X, name, _model_dim(self.model), what)


class RandomScore(AcquisitionFunction):
    """I.i.d. ``U(0, 1)`` scores: the random learner of the paper's experiments.

    Args:
        model: The model (only its batch shape is used; may be ``None``).
        generator: Optional :class:`torch.Generator` for reproducible draws (drawn on the
            generator's device, then moved to that of ``X``).

    Example:
        >>> import torch
        >>> g = torch.Generator().manual_seed(0)
        >>> RandomScore(None, g)(torch.zeros(4, 3)).shape
        torch.Size([4])
    """

    def __init__(self, model: Any = None, generator: torch.Generator | None = None) -> None:
        torch.nn.Module.__init__(self)
        self.model = None if model is None else as_latent_posterior(model)
        self.generator = generator

    def forward(self, X: Tensor) -> Tensor:
        """Uniform scores, ``batch x N`` (``batch``: model's broadcast with ``X``'s)."""
        X = self._check_X(X)
        batch = torch.broadcast_shapes(X.shape[:-2], _model_batch_shape(self.model))
        return random_score(X.expand(*batch, *X.shape[-2:]), self.generator)


class LocalEntropy(AcquisitionFunction):
    """Predictive entropy ``H(y | x, D)`` (paper eq. 4), in nats.

    ``p = Phi(mu / sqrt(1 + s2))`` from the latent marginals; computed from ``log_ndtr`` so
    that it stays accurate for confident predictions.

    Example:
        >>> import torch
        >>> from torchsym.models.gp_classifier import GPSymbolClassifier
        >>> X = torch.tensor([[0.0], [2.0]], dtype=torch.float64)
        >>> clf = GPSymbolClassifier(iterations=5).fit(X, torch.tensor([1.0, 0.0]).double())
        >>> LocalEntropy(clf)(torch.zeros(3, 1, dtype=torch.float64)).shape
        torch.Size([3])
    """

    def forward(self, X: Tensor) -> Tensor:
        """Entropy of ``y`` at each candidate, ``batch x N``, in ``[0, log 2]``."""
        X = self._check_X(X)
        mean, var = self.model.marginals(X)  # batch x N
        return _entropy_of_h(mean / torch.sqrt(1 + var))


class GlobalEntropyReduction(AcquisitionFunction):
    """Expected reduction of the integrated entropy over references (paper eqs. 2-3).

    ``score(c) = mean_r [H(y_r | D) - E_{y_c} H(y_r | D u {(x_c, y_c)})]``.

    Args:
        model: The model (see :class:`AcquisitionFunction`); ``method="refit"`` needs a
            :class:`~torchsym.models.gp_classifier.GPSymbolClassifier` (``clone_unfitted``, ``train_X``,
            ``train_y``).
        reference_X: Reference situations, ``K x d`` or ``batch x K x d``.
        method: ``"closed_form"`` (default; exact Bayesian update of the Gaussian posterior:
            mean mutual information, ``>= 0``), ``"adf"`` (one EP-site update per label) or
            ``"refit"`` (brute-force refits, slow).
        chunk_size: Candidates per chunk (bounds memory; results do not depend on it).
            Default: about ``2**16 / (batch * K)`` for the closed form and ADF, all
            candidates in one batched fit for ``"refit"``.

    Raises:
        ValueError: For an unknown method or an invalid ``reference_X``.
    """

    def __init__(
        self,
        model: Any,
        reference_X: Tensor,
        method: Method = "closed_form",
        chunk_size: int | None = None,
    ) -> None:
        super().__init__(model)
        if method not in ("closed_form", "adf", "refit"):
            raise ValueError(f"method must be 'closed_form', 'adf' or 'refit', got {method!r}")
        if chunk_size is not None and chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        if method == "refit" and not all(
            hasattr(self.model, a) for a in ("clone_unfitted", "train_X", "train_y")
        ):
            raise ValueError(
                "method='refit' needs a GPSymbolClassifier-like model "
                "(clone_unfitted, train_X, train_y)"
            )
        self.method = method
        self.chunk_size = chunk_size
        self.register_buffer(
            "reference_X", self._check_X(reference_X, "reference_X", "reference set")
        )
        for n in {n for _, n in _LOW_REGIMES} | {_HIGH_NODES}:
            u, w = _legendre_01(n)
            self.register_buffer(f"_gl{n}_u", torch.as_tensor(u, dtype=torch.float64))
            self.register_buffer(f"_gl{n}_w", torch.as_tensor(w, dtype=torch.float64))

    def _rules(self) -> dict[int, tuple[Tensor, Tensor]]:
        ns = {n for _, n in _LOW_REGIMES} | {_HIGH_NODES}
        return {n: (getattr(self, f"_gl{n}_u"), getattr(self, f"_gl{n}_w")) for n in ns}

    def forward(self, X: Tensor) -> Tensor:
        """Expected entropy reduction per candidate, ``batch x N`` (nats).

        Args:
            X: Candidates, ``batch x N x d`` (or ``N x d``).
        """
        X = self._check_X(X)
        if self.method == "refit":
            return self._refit(X)
        model, X_ref = self.model, self.reference_X
        mean_r, var_r = model.marginals(X_ref)  # batch x K
        mean_r, var_r = mean_r.unsqueeze(-2), var_r.unsqueeze(-2)  # batch x 1 x K
        mean_c, var_c = model.marginals(X)  # batch x N
        mean_c, var_c = mean_c.unsqueeze(-1), var_c.unsqueeze(-1)  # batch x N x 1
        chunk = self.chunk_size
        if chunk is None:
            batch = torch.broadcast_shapes(mean_c.shape[:-2], mean_r.shape[:-2])
            chunk = max(1, _ELEMENTS_PER_CHUNK // max(1, batch.numel() * X_ref.shape[-2]))
        if self.method == "closed_form":
            rules = self._rules()
            side_r = _side(mean_r, var_r)  # reference side once: batch x 1 x K
            h_r = side_r.entropy.mean(-1)  # batch x 1
        with_ref = getattr(model, "cross_covariance_with", None)  # the reference side once
        cov_ref = (
            with_ref(X_ref)
            if with_ref is not None
            else (lambda Xc: model.cross_covariance(Xc, X_ref))
        )
        out = []
        for i in range(0, X.shape[-2], chunk):
            Xc = X[..., i : i + chunk, :]
            mc, vc = mean_c[..., i : i + chunk, :], var_c[..., i : i + chunk, :]
            cov = cov_ref(Xc)  # batch x Nc x K
            if self.method == "closed_form":
                # mean_r I(c; r) = H(y_c) + mean_r H(y_r) - mean_r H(y_c, y_r)
                side_c = _side(mc, vc)  # batch x Nc x 1
                ent = _pair_table_entropy(side_c, side_r, cov, rules).mean(-1)
                s = (side_c.entropy.squeeze(-1) + h_r - ent).clamp_(min=0)
            else:
                s = _adf_reduction(mc, vc, mean_r, var_r, cov).mean(-1)
            out.append(s)  # batch x Nc
        return torch.cat(out, dim=-1)

    def _refit(self, X: Tensor) -> Tensor:
        model = self.model
        tX, ty = model.train_X, model.train_y  # batch x n x d, batch x n
        batch = torch.broadcast_shapes(tuple(tX.shape[:-2]), tuple(X.shape[:-2]))
        if len(batch) > 1:
            raise ValueError(f"method='refit' supports one batch dimension, got {tuple(batch)}")
        X = X.to(tX).expand(*batch, *X.shape[-2:])
        n_pool, n, d = X.shape[-2], tX.shape[-2], tX.shape[-1]
        X_ref = self.reference_X.to(tX)
        p_now = model.predict_proba(X)  # batch x N
        h_now = binary_entropy(model.predict_proba(X_ref)).mean(-1, keepdim=True)  # batch x 1
        chunk = self.chunk_size or n_pool
        labels = torch.tensor([0.0, 1.0], dtype=tX.dtype, device=tX.device)
        expected = []
        for Xc in X.split(chunk, dim=-2):
            m = Xc.shape[-2]
            # batch x m x 2 x (n + 1) x d and batch x m x 2 x (n + 1), flattened for one fit
            Xa = torch.cat(
                [
                    tX[..., None, None, :, :].expand(*batch, m, 2, n, d),
                    Xc[..., :, None, None, :].expand(*batch, m, 2, 1, d),
                ],
                dim=-2,
            ).reshape(-1, n + 1, d)
            ya = torch.cat(
                [
                    ty[..., None, None, :].expand(*batch, m, 2, n),
                    labels[:, None].expand(*batch, m, 2, 1),
                ],
                dim=-1,
            ).reshape(-1, n + 1)
            refit = model.clone_unfitted().fit(Xa, ya)
            Xr = X_ref
            if X_ref.dim() > 2:  # batch x K x d -> (batch * m * 2) x K x d
                Xr = X_ref[..., None, None, :, :].expand(*batch, m, 2, *X_ref.shape[-2:])
                Xr = Xr.reshape(-1, *X_ref.shape[-2:])
            h = binary_entropy(refit.predict_proba(Xr)).mean(-1).reshape(*batch, m, 2)
            expected.append(h)
        h_new = torch.cat(expected, dim=-2)  # batch x N x 2
        e = (1 - p_now) * h_new[..., 0] + p_now * h_new[..., 1]
        return h_now - e


# --------------------------------------------------------------------------- functional
def random_score(X: Tensor, generator: torch.Generator | None = None) -> Tensor:
    """I.i.d. ``U(0, 1)`` scores for ``batch x N x d`` candidates: ``batch x N``.

    Args:
        X: Candidates (only the shape, dtype and device are used).
        generator: Optional generator (the draw happens on its device).
    """
    X = _check_inputs(X, "X", None)
    shape = X.shape[:-1]
    if generator is None:
        return torch.rand(shape, dtype=X.dtype, device=X.device)
    s = torch.rand(shape, generator=generator, dtype=X.dtype, device=generator.device)
    return s.to(X.device)


def local_entropy(model: Any, X: Tensor) -> Tensor:
    """Functional form of :class:`LocalEntropy`: ``H(y | x, D)``, ``batch x N``."""
    return LocalEntropy(model)(X)


def global_entropy_reduction(
    model: Any,
    X: Tensor,
    X_ref: Tensor,
    method: Method = "closed_form",
    chunk_size: int | None = None,
) -> Tensor:
    """Functional form of :class:`GlobalEntropyReduction`, ``batch x N``.

    Args:
        model: Our classifier, any :class:`LatentPosterior`, or a GPyTorch model in eval mode.
        X: Candidates, ``batch x N x d`` (or ``N x d``).
        X_ref: References, ``batch x K x d`` (or ``K x d``); checked as ``reference_X``.
        method: ``"closed_form"``, ``"adf"`` or ``"refit"``.
        chunk_size: Candidates per chunk (default: automatic).
    """
    return GlobalEntropyReduction(model, X_ref, method, chunk_size)(X)
