r"""The bivariate normal CDF and its dependence term, batched in torch (Genz 2004).

For standard normals ``(X, Y)`` with correlation ``rho``, ``Phi2(h, k; rho) = P(X <= h, Y <= k)``.
The acquisition functions never need ``Phi2`` by itself but the *dependence term*, which the
Drezner-Wesolowsky / Plackett identity gives directly,

.. math::

    \delta = \Phi_2(h, k; \rho) - \Phi(h)\Phi(k)
           = \frac{1}{2\pi}\int_0^{\arcsin\rho}
             \exp\Big(-\frac{h^2 + k^2 - 2hk\sin t}{2\cos^2 t}\Big)\,dt,

accurate even when the dependence is tiny (:func:`bvn_delta`). The integral is evaluated as in
Genz (2004), *Numerical computation of rectangular bivariate and trivariate normal and t
probabilities*, Stat. Comput. 14: Gauss-Legendre quadrature with 6, 12 or 20 nodes for
``|rho| < 0.3, 0.75, 0.925``, and for ``|rho| >= 0.925`` (where the integrand of the form above
develops a boundary layer at ``t -> pi / 2``) the substitution in ``sqrt(1 - rho^2)`` with the
asymptotic expansion of Genz's algorithm, again with 20 nodes. Accuracy is about ``1e-15`` in
float64 at all ``rho`` (``|rho| = 1`` exactly included). Nodes come from
:func:`numpy.polynomial.legendre.leggauss` (:func:`gauss_legendre_01`); a caller may pass its own
``rules`` (e.g. held as buffers of a module, so that ``.to(device)`` moves them), else they are
cached per dtype and device.

:func:`hermite_functions` are the terms of the tetrachoric series
``delta = sum_j rho^(j+1) / (j+1) g_j(h) g_j(k)``, which
:mod:`torchsym.acquisition.entropy` sums for small ``|rho|``.

Kept apart from the acquisition functions that use it, as BoTorch keeps
``botorch/utils/probability/bvn.py``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import torch
from torch import Tensor

__all__ = [
    "RULE_NODES",
    "Rules",
    "bivariate_normal_cdf",
    "bvn_delta",
    "gauss_legendre_01",
    "hermite_functions",
]

_TWO_PI = 2.0 * math.pi
_SQRT_TWO_PI = math.sqrt(_TWO_PI)
_HIGH_RHO = 0.925
# (upper bound of |rho|, Gauss-Legendre nodes) for the low-correlation regime (Genz 2004)
_LOW_REGIMES: tuple[tuple[float, int], ...] = ((0.3, 6), (0.75, 12), (_HIGH_RHO, 20))
_HIGH_NODES = 20
RULE_NODES: tuple[int, ...] = tuple(sorted({n for _, n in _LOW_REGIMES} | {_HIGH_NODES}))
"""The Gauss-Legendre node counts the algorithm uses (the keys of a complete ``rules``)."""

Rules = Mapping[int, tuple[Tensor, Tensor]]
"""Gauss-Legendre rules on ``[0, 1]`` by node count: ``{n: (nodes, weights)}``, each ``n``."""


def gauss_legendre_01(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on ``[0, 1]`` (weights sum to 1).

    Args:
        n: The number of nodes.

    Returns:
        ``(nodes, weights)``, each of shape ``n`` (float64 NumPy arrays).
    """
    x, w = np.polynomial.legendre.leggauss(n)
    return (x + 1.0) / 2.0, w / 2.0


_RULE_CACHE: dict[tuple[int, torch.dtype, torch.device], tuple[Tensor, Tensor]] = {}


def _rule(n: int, like: Tensor, rules: Rules | None) -> tuple[Tensor, Tensor]:
    if rules is not None and n in rules:
        u, w = rules[n]
        return u.to(like), w.to(like)
    key = (n, like.dtype, like.device)
    if key not in _RULE_CACHE:
        u, w = gauss_legendre_01(n)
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


def bvn_delta(h: Tensor, k: Tensor, r: Tensor, rules: Rules | None = None) -> Tensor:
    """The dependence term ``Phi2(h, k; r) - Phi(h) Phi(k)``, elementwise.

    Args:
        h: Finite upper limits of ``X``, any shape broadcastable with ``k`` and ``r``.
        k: Finite upper limits of ``Y``.
        r: Correlations in ``[-1, 1]``.
        rules: Optional Gauss-Legendre rules (else cached).

    Returns:
        The dependence term, the broadcast shape.
    """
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


def hermite_functions(x: Tensor, m: int) -> list[Tensor]:
    """``g_j(x) = phi(x) He_j(x) / sqrt(j!)`` for ``j < m`` (stable three-term recurrence).

    Args:
        x: Points, any shape.
        m: The number of functions.

    Returns:
        ``[g_0(x), ..., g_{m-1}(x)]``, each the shape of ``x``.
    """
    g = [torch.exp(-0.5 * x * x) / _SQRT_TWO_PI]
    if m > 1:
        g.append(x * g[0])
    for j in range(1, m - 1):
        g.append((x * g[j] - math.sqrt(j) * g[j - 1]) / math.sqrt(j + 1))
    return g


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
    delta = torch.where(finite, bvn_delta(hf, kf, rho, rules), torch.zeros_like(h))
    return (torch.special.ndtr(h) * torch.special.ndtr(k) + delta).clamp(0, 1)
