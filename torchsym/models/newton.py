r"""The fixed-kernel variational fit: natural-gradient (Newton) steps on Gaussian sites.

With the kernel's hyperparameters fixed, fitting :class:`~torchsym.models.GPSymbolClassifier`
is a small concave problem in the whitened variational Gaussian ``q(u) = N(m, S)``. With
``W = L^{-1} K_{Zx}`` (``M x n``: ``L = chol(K_ZZ)``, ``M`` inducing points, ``n`` labels) the
latent marginals at the training inputs are ``mu = W^T m`` and ``s2 = d + diag(W^T S W)``
(``d`` the prior variance the inducing points do not explain, the jitter when they are the
training inputs), and the ELBO is

.. math::

    \mathcal{L}(m, S) = \sum_i E_{N(\mu_i, s^2_i)}[\log \Phi(y_i f)] - KL(N(m, S) \| N(0, I)).

Its stationary point has ``S^{-1} = I + W \Lambda W^T`` for a diagonal ``Lambda``: one
Gaussian site precision ``lambda_i`` per label (Opper & Archambeau, 2009), and
``m = W dE/dmu``. :func:`fit_sites` ascends the ELBO by block steps, each with a backtracking
line search per batch member so that the ELBO never decreases:

1. *covariance*: at the current marginals, with ``h = dE/ds2`` (not positive: ``log Phi`` is
   concave), the fixed-point step ``lambda <- -2 h`` (the natural-gradient step in ``S``);
2. *mean*: for that ``S``, the Newton step ``m <- m + S (W g - m)`` with ``g = dE/dmu``: the
   natural gradient in ``m``, and the exact Newton step once ``lambda`` has converged, since
   ``-2 h`` is the expected curvature of ``log Phi`` (Price's theorem).

It stops when no member's sites and mean moved over a step by more than ``tol`` (``lambda``
absolutely, ``m`` relative to its largest entry). The mean converges quadratically and the
covariance fixed point linearly, by a factor of about 3 per step on the symbols' problems:
10-20 steps from the prior to the default ``tol = 1e-7`` (the ELBO is then within round-off of
its maximum and the predictive probabilities within about ``1e-8`` of the fixed point), fewer
from a warm start: sites are per label and do not
depend on the inducing points, so a fit extending the previous labels starts from the previous
sites (the new labels at ``lambda = 0``, their prior) and, with the training inputs as
inducing points, from the previous mean (an exact continuation). One step costs one Cholesky
factorisation of an ``M x M`` matrix per member and matrix products with ``W``. (The joint
natural-gradient step of Khan & Lin, 2017, updating both blocks at once, oscillates here: the
large prior variance of the symbols' kernels couples the mean to the variances.)

The expectations use the same Gauss-Hermite quadrature as
:meth:`~torchsym.models.GPSymbolClassifier.elbo_fixed` (GPyTorch's nodes), so the optimum is the
one Adam reaches on that function.

Label noise (:mod:`torchsym.models.noise`). With the flip likelihood
``eps + (1 - 2 eps) Phi(f)`` the expectations are those of its log
(:func:`expected_log_likelihood`, the same quadrature and exact derivatives). That likelihood
is not log-concave: where a label sits far on the wrong side of the latent, ``h > 0`` and the
site precision ``-2 h`` is negative (the answer *widens* the posterior, the mark of a robust
likelihood). The covariance step then targets ``-2 h`` unclamped, and a trial whose
``I + W diag(lambda) W^T`` is not positive definite counts as a loss, so the line search
halves it (the definite ones are a convex set holding the current point). With
``learn_noise`` a third block step per iteration sets each member's ``eps`` to the maximiser of
the expected log-likelihood at the current marginals (the KL does not depend on it): a concave
problem in one variable on ``[0, MAX_LEARNED_NOISE]``, solved by bisection on its derivative.
With label noise the sites' fixed point (and a learned ``eps`` with them) converges linearly
and often oscillates, by a factor up to 0.98 per step on the symbols' early fits; a fourth
step accelerates it: a secant step along the iteration's step ``s``, from ``x`` to
``x + rho / (1 - rho) s`` with ``rho`` the ratio of two successive steps, kept per member
where it gains more than round-off (e.g. 28 steps instead of more than 500 on such a fit). A
non-concave ELBO can have a ridge that is flat to round-off, along which the latent (and a
learned ``eps``) drifts, so with label noise a member whose iteration gained nothing
measurable (and moved less than ``sqrt(tol)``) is done too. Every step keeps the ELBO from
decreasing; the ELBO is no longer concave, so the fit finds a local maximum (the one Adam
finds from the same start, on the tests' problems). ``eps = 0`` runs the probit code exactly
as before.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from typing import TypeVar

import torch
from torch import Tensor

from torchsym.models.noise import MAX_LEARNED_NOISE, flip_log_likelihood, is_noiseless

__all__ = ["SiteFit", "expected_log_likelihood", "expected_log_phi", "fit_sites"]

T = TypeVar("T")

_SQRT_2PI_LOG = 0.5 * math.log(2.0 * math.pi)
_SQRT_HALF = math.sqrt(0.5)
_BISECTIONS = 50
"""Bisection steps of the learned flip rate per Newton step (``0.45 / 2^50``: round-off)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SiteFit:
    """The result of :func:`fit_sites`.

    Attributes:
        lam: Site precisions ``lambda``, ``batch x n`` (non-negative).
        m: Whitened variational mean, ``batch x M``.
        chol: Lower Cholesky factor of the whitened covariance ``S``, ``batch x M x M``.
        elbo: The ELBO (a sum over the labels, not divided by ``n``), ``batch``.
        iterations: Steps taken.
        converged: Whether every member met the tolerance within the step budget.
        label_noise: The learned flip rates, ``batch`` (``None`` unless ``learn_noise``).
    """

    lam: Tensor
    m: Tensor
    chol: Tensor
    elbo: Tensor
    iterations: int
    converged: bool
    label_noise: Tensor | None = None


def expected_log_phi(
    mean: Tensor, var: Tensor, sign: Tensor, nodes: Tensor, weights: Tensor
) -> tuple[Tensor, Tensor, Tensor]:
    """``E[log Phi(sign f)]`` for ``f ~ N(mean, var)`` and its derivatives, by quadrature.

    :func:`expected_log_likelihood` without label noise.

    Args:
        mean: ``batch x n`` (as for :func:`expected_log_likelihood`).
        var: ``batch x n``.
        sign: ``batch x n``, in {-1, 1}.
        nodes: ``Q``.
        weights: ``Q``, summing to 1.

    Returns:
        ``(e, de/dmean, de/dvar)``, each ``batch x n``: the quadrature and its exact
        derivatives, so that the fit's fixed point is the maximum of the very ELBO the line
        search evaluates. (By Price's theorem ``de/dvar`` is ``E[d2/df2 log Phi] / 2 <= 0``;
        the quadrature of that form differs from the quadrature's derivative by up to 1%
        at large variances, enough to stall a fit that mixed the two.)
    """
    return expected_log_likelihood(mean, var, sign, nodes, weights)


def expected_log_likelihood(
    mean: Tensor,
    var: Tensor,
    sign: Tensor,
    nodes: Tensor,
    weights: Tensor,
    label_noise: float | Tensor = 0.0,
) -> tuple[Tensor, Tensor, Tensor]:
    """``E[log p(y | f)]`` of the flip likelihood, ``f ~ N(mean, var)``, and its derivatives.

    ``p(y | f) = eps + (1 - 2 eps) Phi(sign f)`` (:mod:`torchsym.models.noise`); for
    ``eps = 0`` it is :func:`expected_log_phi` (the probit computation, the same numbers).

    Args:
        mean: Latent means, ``batch x n``.
        var: Latent variances, ``batch x n``.
        sign: ``2 y - 1`` in {-1, 1}, ``batch x n``.
        nodes: Gauss-Hermite nodes, ``Q``.
        weights: Their weights divided by ``sqrt(pi)`` (summing to 1), ``Q``.
        label_noise: The flip rate ``eps`` in ``[0, 0.5)``, a float or a tensor broadcastable
            to ``batch x n`` (e.g. ``batch x 1``).

    Returns:
        ``(e, de/dmean, de/dvar)``, each ``batch x n``: the quadrature and its exact
        derivatives (``de/dvar`` may be positive when ``eps > 0``: the likelihood is not
        log-concave).
    """
    shape = (-1,) + (1,) * mean.dim()
    x = nodes.to(mean).reshape(shape)
    w = weights.to(mean).reshape(shape)
    sd = torch.sqrt(2.0 * var)
    t = (sd * x + mean) * sign  # Q x batch x n
    log_lik = _log_ndtr(t)
    # d/dt log p = (1 - 2 eps) phi(t) / p(t): the inverse Mills ratio phi / Phi at eps = 0
    exponent = -0.5 * t * t - _SQRT_2PI_LOG
    if not is_noiseless(label_noise):
        eps = torch.as_tensor(label_noise, dtype=mean.dtype, device=mean.device)
        log_lik = flip_log_likelihood(log_lik, eps)
        exponent = exponent + torch.log1p(-2.0 * eps)
    wr = w * torch.exp(exponent - log_lik)
    e = (w * log_lik).sum(0)
    g = sign * wr.sum(0)
    h = sign * (wr * x).sum(0) / sd
    return e, g, h


def _best_noise(
    mean: Tensor, var: Tensor, sign: Tensor, quadrature: tuple[Tensor, Tensor]
) -> Tensor:
    """Per member the flip rate maximising the expected log-likelihood, ``B``.

    At the marginals ``mean``, ``var`` (``B x n``), over ``[0, MAX_LEARNED_NOISE]``:
    ``sum_i E[log(eps + (1 - 2 eps) P_i)]`` with ``P_i = Phi(t_i)`` at the nodes is concave in
    ``eps``; its derivative ``sum_i E[(1 - 2 P_i) / (eps + (1 - 2 eps) P_i)]`` decreases, and
    its sign at the midpoint halves the interval.
    """
    nodes, weights = quadrature
    shape = (-1,) + (1,) * mean.dim()
    x, w = nodes.to(mean).reshape(shape), weights.to(mean).reshape(shape)
    P = torch.special.ndtr((torch.sqrt(2.0 * var) * x + mean) * sign)  # Q x B x n
    lo = mean.new_zeros(mean.shape[0])
    hi = torch.full_like(lo, MAX_LEARNED_NOISE)
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        e = mid[:, None]
        slope = (w * (1.0 - 2.0 * P) / (e + (1.0 - 2.0 * e) * P)).sum((0, 2))
        rising = slope > 0
        lo, hi = torch.where(rising, mid, lo), torch.where(rising, hi, mid)
    return 0.5 * (lo + hi)


def _log_ndtr(t: Tensor) -> Tensor:
    """``log Phi(t)``, elementwise.

    ``log(erfc(-t / sqrt 2) / 2)`` (a third of ``log_ndtr``'s time; ``erfc`` keeps its relative
    accuracy in the lower tail, where torch's ``ndtr`` goes to 0 below ``t = -8``) where
    ``Phi(t)`` is far from underflow, torch's ``log_ndtr`` below ``t = -10``; the two agree to
    round-off.
    """
    out = torch.special.erfc(t * -_SQRT_HALF).mul_(0.5).log_()
    low = t < -10.0
    if bool(low.any()):
        out[low] = torch.special.log_ndtr(t[low])
    return out


class _Covariance:
    """``S = (I + W diag(lam) W^T)^{-1}`` and what the ELBO needs of it, for given sites.

    ``ok`` marks the members whose ``I + W diag(lam) W^T`` is positive definite (always, for
    non-negative sites); the others' values are meaningless and their ELBO counts as ``-inf``.
    """

    def __init__(self, W: Tensor, d: Tensor, lam: Tensor) -> None:
        M = W.shape[-2]
        eye = torch.eye(M, dtype=W.dtype, device=W.device)
        P = eye + (W * lam.unsqueeze(-2)) @ W.transpose(-1, -2)
        R, info = torch.linalg.cholesky_ex(P)  # P = R R^T, S = R^-T R^-1
        self.ok = info == 0
        Ri = torch.linalg.solve_triangular(R, eye.expand_as(R), upper=False)
        self.S = Ri.transpose(-1, -2) @ Ri
        self.var = d + ((self.S @ W) * W).sum(-2)
        log_det_p = 2.0 * torch.diagonal(R, dim1=-2, dim2=-1).log().sum(-1)
        # the KL of N(m, S) from N(0, I) without its 0.5 |m|^2
        self.kl = 0.5 * ((Ri * Ri).sum((-1, -2)) - M + log_det_p)
        self.lam = lam

    def merge(self, mask: Tensor, other: _Covariance) -> _Covariance:
        """``other``'s members where ``mask`` (``batch``), this one's elsewhere."""
        new = object.__new__(_Covariance)
        m1, m2 = mask[:, None], mask[:, None, None]
        new.S, new.var = torch.where(m2, other.S, self.S), torch.where(m1, other.var, self.var)
        new.kl, new.ok = torch.where(mask, other.kl, self.kl), torch.where(mask, other.ok, self.ok)
        new.lam = torch.where(m1, other.lam, self.lam)
        return new

    def take(self, keep: Tensor) -> _Covariance:
        """The members ``keep`` (an index into the batch)."""
        new = object.__new__(_Covariance)
        new.S, new.var, new.kl = self.S[keep], self.var[keep], self.kl[keep]
        new.lam, new.ok = self.lam[keep], self.ok[keep]
        return new


def _covariance_trial(
    t: Tensor,
    *,
    m: Tensor,
    value: Callable[[Tensor, _Covariance], tuple[Tensor, Tensor, Tensor]],
    W: Tensor,
    d: Tensor,
    lam: Tensor,
    direction: Tensor,
) -> tuple[_Covariance, tuple[Tensor, Tensor, Tensor]]:
    """The covariance of the sites ``lam + t direction`` and the ELBO there (mean ``m``)."""
    cov = _Covariance(W, d, lam + t.unsqueeze(-1) * direction)
    return cov, value(m, cov)


def _mean_trial(
    t: Tensor,
    *,
    m: Tensor,
    delta: Tensor,
    cov: _Covariance,
    value: Callable[[Tensor, _Covariance], tuple[Tensor, Tensor, Tensor]],
) -> tuple[Tensor, tuple[Tensor, Tensor, Tensor]]:
    """The mean ``m + t delta`` and the ELBO there (covariance ``cov``)."""
    m_t = m + t.unsqueeze(-1) * delta
    return m_t, value(m_t, cov)


def _backtrack(
    step: Callable[[Tensor], tuple[T, tuple[Tensor, Tensor, Tensor]]],
    floor: Tensor,
    halvings: int,
) -> tuple[T, tuple[Tensor, Tensor, Tensor]]:
    """A step of length 1, 1/2, 1/4, ... per member, the first whose ELBO stays above ``floor``.

    Args:
        step: ``t -> (point, (elbo, g, h))`` for step lengths ``t`` (``batch``); ``t = 0`` is
            the current point.
        floor: The least ELBO accepted, ``batch``.
        halvings: Lengths tried before a member that still loses stays where it is.

    Returns:
        The accepted point and its ``(elbo, g, h)``.
    """
    t = torch.ones_like(floor)
    for _ in range(halvings):
        out = step(t)
        worse = out[1][0] < floor
        if not bool(worse.any()):
            return out
        t = torch.where(worse, 0.5 * t, t)
    # no ascent at the smallest step (round-off at the optimum): those members keep their point
    return step(torch.where(worse, torch.zeros_like(t), t))


def fit_sites(
    W: Tensor,
    d: Tensor,
    y: Tensor,
    quadrature: tuple[Tensor, Tensor],
    *,
    lam: Tensor | None = None,
    m: Tensor | None = None,
    tol: float = 1e-7,
    max_iterations: int | None = None,
    max_halvings: int = 30,
    label_noise: float | Tensor = 0.0,
    learn_noise: bool = False,
) -> SiteFit:
    """Maximise the fixed-kernel ELBO by covariance and Newton mean steps.

    Args:
        W: ``L^{-1} K_{Zx}``, ``batch x M x n``.
        d: Prior variance at the training inputs the inducing points leave, ``batch x n``
            (or broadcastable).
        y: Labels in {0, 1}, ``batch x n``.
        quadrature: Gauss-Hermite ``(nodes, weights / sqrt(pi))``, each ``Q``.
        lam: Starting site precisions, ``batch x n`` (default zeros: the prior).
        m: Starting whitened mean, ``batch x M`` (default zeros).
        tol: Stop when no member's step moved ``lambda`` by more than ``tol`` or ``m`` by more
            than ``tol * (1 + max |m|)`` (nor a learned ``eps`` by more than ``tol``); at least
            ``1e4`` times the dtype's machine epsilon (``1.2e-3`` in float32).
        max_iterations: Step budget (default 100; 500 with label noise, whose covariance
            fixed point and learned rates converge linearly, slowly where a label's
            explanation changes from the latent to the noise).
        max_halvings: Line-search halvings per block step.
        label_noise: The flip rate ``eps`` of the labels (:mod:`torchsym.models.noise`), a
            float or one per member (``batch``); with ``learn_noise`` where it starts.
        learn_noise: Also maximise the ELBO over each member's ``eps`` in
            ``[0, MAX_LEARNED_NOISE]`` (a third block step).

    Returns:
        A :class:`SiteFit`; ``converged`` is ``False`` if the budget ran out first.

    Raises:
        ValueError: For ``max_iterations < 1`` or ``max_halvings < 1``.
    """
    if max_iterations is None:
        max_iterations = 100 if is_noiseless(label_noise) and not learn_noise else 500
    for name, value in (("max_iterations", max_iterations), ("max_halvings", max_halvings)):
        if value < 1:
            raise ValueError(f"fit_sites: {name} must be at least 1, got {value}")
    batch = torch.broadcast_shapes(W.shape[:-2], y.shape[:-1])
    M, n = W.shape[-2:]
    B = math.prod(batch)
    # members as one flat batch; those that converge leave it (the rest keep stepping)
    W = W.expand(*batch, M, n).reshape(B, M, n)
    d = torch.as_tensor(d, dtype=W.dtype, device=W.device).expand(*batch, n).reshape(B, n)
    sign = (2.0 * y - 1.0).expand(*batch, n).reshape(B, n)
    lam = W.new_zeros(B, n) if lam is None else lam.expand(*batch, n).reshape(B, n).clone()
    m = W.new_zeros(B, M) if m is None else m.expand(*batch, M).reshape(B, M).clone()
    eps = torch.finfo(W.dtype).eps
    tol = max(tol, 1e4 * eps)
    active = torch.arange(B, device=W.device)
    # the flip rate: a float, or one per member (B) while it is learned or given per member
    noisy = learn_noise or not is_noiseless(label_noise)
    rate: float | Tensor = label_noise
    if learn_noise or isinstance(label_noise, Tensor):
        rate = torch.as_tensor(label_noise, dtype=W.dtype, device=W.device)
        rate = rate.expand(batch).reshape(B).clone()

    def value(
        m: Tensor, cov: _Covariance, at: Tensor | None = None
    ) -> tuple[Tensor, Tensor, Tensor]:
        """ELBO, ``dE/dmu`` and ``dE/ds2`` at ``(m, S)`` and the rates for the active members."""
        r = rate if at is None else at
        noise = r[:, None] if isinstance(r, Tensor) else r
        mean = (m.unsqueeze(-2) @ W).squeeze(-2)
        e, g, h = expected_log_likelihood(mean, cov.var, sign, *quadrature, noise)
        elbo = e.sum(-1) - cov.kl - 0.5 * (m * m).sum(-1)
        return torch.where(cov.ok, elbo, -math.inf), g, h

    cov = _Covariance(W, d, lam)
    elbo, g, h = value(m, cov)
    out_lam, out_m, out_elbo, out_S = lam.clone(), m.clone(), elbo.clone(), cov.S.clone()
    out_rate = rate.clone() if learn_noise else None  # type: ignore[union-attr]
    last = W.new_zeros(B, n + M + int(learn_noise))  # the previous iteration's step (noisy)
    steps = 0
    while steps < max_iterations and active.numel():
        steps += 1
        lam_start, m_start, rate_start = lam, m, rate
        round_off = 100 * eps * (1.0 + elbo.abs())
        floor = elbo - round_off  # a step may lose round-off, no more
        elbo_start = elbo
        # 1. covariance: lambda towards -2 h (negative where the likelihood is not log-concave)
        towards = (-2.0 * h if noisy else (-2.0 * h).clamp(min=0.0)) - lam
        trial = functools.partial(
            _covariance_trial, m=m, value=value, W=W, d=d, lam=lam, direction=towards
        )
        cov, (elbo, g, h) = _backtrack(trial, floor, max_halvings)
        lam = cov.lam
        floor = torch.minimum(floor, elbo)
        # 2. mean: the Newton step S (W g - m)
        delta = (cov.S @ ((W @ g.unsqueeze(-1)).squeeze(-1) - m).unsqueeze(-1)).squeeze(-1)
        trial = functools.partial(_mean_trial, m=m, delta=delta, cov=cov, value=value)
        m, (elbo, g, h) = _backtrack(trial, floor, max_halvings)
        moved = torch.maximum(
            (lam - lam_start).abs().amax(-1),
            (m - m_start).abs().amax(-1) / (1.0 + m.abs().amax(-1)),
        )
        if learn_noise:
            # 3. the flip rates: the maximiser at the current marginals (the KL is unchanged)
            mean = (m.unsqueeze(-2) @ W).squeeze(-2)
            rate = _best_noise(mean, cov.var, sign, quadrature)
            elbo, g, h = value(m, cov)
            moved = torch.maximum(moved, (rate - rate_start).abs())  # type: ignore[operator]
        if noisy:
            # 4. the blocks converge linearly (the sites' fixed point, the rates), often
            # oscillating: a secant step along the iteration's step (the ratio rho of two
            # successive steps, from x to x + rho / (1 - rho) step), kept where it gains
            parts = [lam - lam_start, m - m_start]
            if learn_noise:
                parts.append((rate - rate_start)[:, None])  # type: ignore[operator]
            step = torch.cat(parts, -1)
            ratio = (step * last).sum(-1) / (last * last).sum(-1).clamp(
                min=torch.finfo(W.dtype).tiny
            )
            factor = (ratio.clamp(-0.99, 0.99) / (1.0 - ratio.clamp(-0.99, 0.99)))[:, None]
            last = step
            lam_t, m_t, rate_t = lam + factor * parts[0], m + factor * parts[1], rate
            if learn_noise:
                rate_t = (rate + factor[:, 0] * parts[2][:, 0]).clamp(0.0, MAX_LEARNED_NOISE)
            cov_t = _Covariance(W, d, lam_t)
            elbo_t, g_t, h_t = value(m_t, cov_t, rate_t)  # type: ignore[arg-type]
            gain = elbo_t > elbo + round_off  # a measurable gain, not round-off
            if bool(gain.any()):
                on = gain[:, None]
                lam, m = torch.where(on, lam_t, lam), torch.where(on, m_t, m)
                if learn_noise:
                    rate = torch.where(gain, rate_t, rate)  # type: ignore[arg-type]
                elbo = torch.where(gain, elbo_t, elbo)
                g, h = torch.where(on, g_t, g), torch.where(on, h_t, h)
                cov = cov.merge(gain, cov_t)
        done = moved <= tol
        if noisy:
            # the latent (with a learned rate) can drift along a ridge of the ELBO that is
            # flat to round-off: a member whose iteration gained nothing measurable is done too
            done |= (elbo <= elbo_start + round_off) & (moved <= math.sqrt(tol))
        if bool(done.any()):
            # the converged members' results, written once as they leave the batch
            left = torch.nonzero(done).squeeze(-1)
            out_lam[active[left]], out_m[active[left]] = lam[left], m[left]
            out_elbo[active[left]], out_S[active[left]] = elbo[left], cov.S[left]
            if out_rate is not None:
                out_rate[active[left]] = rate[left]  # type: ignore[index]
            keep = torch.nonzero(~done).squeeze(-1)
            active = active[keep]
            W, d, sign, lam, m, elbo = W[keep], d[keep], sign[keep], lam[keep], m[keep], elbo[keep]
            g, h, cov, last = g[keep], h[keep], cov.take(keep), last[keep]
            if isinstance(rate, Tensor):
                rate = rate[keep]
    # the members still stepping when the budget ran out
    out_lam[active], out_m[active], out_elbo[active], out_S[active] = lam, m, elbo, cov.S
    if out_rate is not None:
        out_rate[active] = rate
    chol = torch.linalg.cholesky(0.5 * (out_S + out_S.transpose(-1, -2)))
    return SiteFit(
        lam=out_lam.reshape((*batch, n)),
        m=out_m.reshape((*batch, M)),
        chol=chol.reshape((*batch, M, M)),
        elbo=out_elbo.reshape(batch),
        iterations=steps,
        converged=not active.numel(),
        label_noise=None if out_rate is None else out_rate.reshape(batch),
    )
