r"""The global and local criteria when the labels of some queried points are still to come.

A batch of queries, or a query asked while earlier ones await their answers (BoTorch's
``X_pending``), changes what a new candidate is worth: its label will be read *together with*
the labels ``y_S`` of the ``m`` pending points ``S``. The exact criteria are then

.. math::

    \mathrm{score}(c \mid S) = \frac{1}{K}\sum_r I(y_c; y_r \mid y_S), \qquad
    \mathrm{local}(c \mid S) = H(y_c \mid y_S),

the expected information (entropy) once the pending labels are in, averaged over their
distribution. By the chain rule a q-batch's joint value is a sum of such terms,
``I(y_1..y_q; y_r | y_S) = sum_j I(y_j; y_r | y_S, y_<j)`` and
``H(y_1..y_q | y_S) = sum_j H(y_j | y_S, y_<j)``
(:class:`torchsym.integrations.botorch.qGlobalEntropyReduction` sums them). With ``m = 0`` both
reduce to the closed forms of :mod:`torchsym.acquisition.entropy`.

Maths. Labels are ``y = 1[u > 0]`` with ``u = f + eps``, ``eps ~ N(0, 1)``, so ``(u_S, u_c, u_r)``
is jointly Gaussian: the latent posterior plus the identity on the diagonal. Whiten the pending
side, ``u_S = mu_S + L xi`` with ``L L^T = Sigma_SS + I`` and ``xi ~ N(0, I_m)``; given ``xi``,
``f_c`` is Gaussian with mean ``mu_c + w_c^T xi`` (``w_c = L^-1 Sigma_Sc``), variance
``v_c - |w_c|^2`` and covariance ``Sigma_cr - w_c^T w_r`` with ``f_r``: the mean is linear in
``xi``, the covariance fixed. So, with the closed form of two labels given ``xi`` (the bivariate
normal table of :mod:`torchsym.acquisition.entropy`: ``Phi(h_c) Phi(h_r) + delta``, ``delta``
from :func:`~torchsym.acquisition.bvn.bvn_delta`),

.. math::

    P(y_S = s, y_c = a, y_r = b) = E_\xi\big[1(u_S \in \text{orthant } s)\,
    \mathrm{table}_{ab}(\xi)\big].

For each orthant ``s`` the conditional table is ``P(s) p_ab(s)`` with marginals
``pbar_c(s) = E[Phi(h_c) | s]`` and the dependence term
``D(s) = E[(Phi(h_c) - pbar_c)(Phi(h_r) - pbar_r) | s] + E[delta | s]`` (centred, so that a
weak dependence keeps its digits); ``I(y_c; y_r | y_S) = sum_s P(s) [H(pbar_c) + H(pbar_r) -
H(table(s))]``. The expectation over ``xi`` is done by quadrature, exact in ``(c, r)`` given
``xi``:

* ``m = 1``: Gauss-Legendre on each half line ``xi < xi_0`` and ``xi > xi_0``
  (``xi_0 = -mu_S / L``) against the Gaussian weight, each truncated where the normal tail
  drops below ``1e-19`` (``|xi| <= 9.2``), with ``32 + 24 a`` nodes per half line (at most
  256) for the steepest slope ``a = |w| / sqrt(1 + v')`` of any ``h`` in ``xi``. Measured
  against adaptive quadrature and scipy's trivariate normal CDF: error below ``1e-12`` for
  ``a <= 3`` (our classifiers) and ``1e-10`` for ``a <= 8``
  (``tests/torchsym/acquisition/test_pending.py``). The inverse-CDF substitution
  ``xi = Phi^-1(t)`` with Gauss-Legendre in ``t`` converges only algebraically here (the
  integrands have endpoint singularities in ``t`` like ``(1 - t)^(a^2)``): ``1e-7`` at 128
  nodes, so it is not used.
* ``m >= 2``: a fixed scrambled Sobol sequence (:class:`torch.quasirandom.SobolEngine`,
  seed :data:`QMC_SEED`, :data:`QMC_SAMPLES` points), each point weighted ``1 / Q`` in its
  orthant. Measured error of the mean information at ``m = 2`` against brute-force orthant sums
  (nested quadrature): up to ``2.4e-3`` relative, ``7e-6`` absolute (the test);
  it grows with ``m`` as the ``2^m`` orthants share the points (a few pending points are its
  use). Cost ``N K Q`` bivariate normal evaluations (53 s at ``N = 500``, ``K = 100``,
  ``Q = 1024`` on one loaded core).

Label noise: :func:`pending_scores` scores a model with label noise
(:func:`~torchsym.models.noise.model_label_noise`) by the flipped closed forms of
:mod:`torchsym.acquisition.entropy` when nothing is pending, and refuses pending points (the
pending answers would be flipped too, which the orthant sums do not model yet);
:func:`conditional_scores` works on moments and is noise-free.

Shapes (``docs/index.md``): candidates ``batch x N x d``, pending ``m x d`` (or
``batch x m x d``), references ``K x d`` (or ``batch x K x d``); scores ``batch x N``, nats.
Memory: the pair work is chunked over candidates and references, ``batch * N_c * K_c * Q`` at
most about ``2**18`` elements; the per-point values at the nodes (``batch x N x Q`` and
``batch x K x Q``) are held whole.

Example:
    >>> import torch
    >>> from torchsym.acquisition import GlobalEntropyReduction
    >>> from torchsym.testing import index_inputs, random_indexed_gaussian
    >>> model = random_indexed_gaussian(12)  # a known joint Gaussian over 12 points
    >>> pool, ref, pend = index_inputs(0, 6), index_inputs(6, 12), index_inputs(0, 1)
    >>> s = pending_global_entropy_reduction(model, pool, ref, pend)
    >>> s.shape, bool(s[0] < GlobalEntropyReduction(model, ref)(pool)[0])  # 0 is pending
    (torch.Size([6]), True)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import torch
from torch import Tensor

from torchsym.acquisition.base import check_inputs
from torchsym.acquisition.bvn import bvn_delta, gauss_legendre_01
from torchsym.acquisition.entropy import GlobalEntropyReduction, LocalEntropy
from torchsym.errors import InputDataError
from torchsym.models.adapt import as_latent_posterior
from torchsym.models.base import (
    LatentPosterior,
    cross_covariance_fn,
    joint_moments,
    model_dim,
    reveals_unbatched,
)
from torchsym.models.link import Link
from torchsym.models.noise import is_noiseless, model_label_noise
from torchsym.models.posterior import safe_cholesky

__all__ = [
    "MAX_PENDING",
    "QMC_SAMPLES",
    "QMC_SEED",
    "ConditionalScores",
    "conditional_scores",
    "pending_global_entropy_reduction",
    "pending_local_entropy",
    "pending_scores",
]

QMC_SAMPLES = 1024
"""Sobol points over the pending latents for ``m >= 2`` pending points."""
QMC_SEED = 0
"""Seed of the scrambled Sobol sequence (the criterion is a fixed function of its inputs)."""
MAX_PENDING = 62
"""At most this many pending points (an orthant is a 64-bit code)."""

_TAIL = 9.2
"""The Gauss-Legendre half lines stop at ``|xi| = 9.2`` (normal tail ``1.8e-20``)."""
_GL_BASE, _GL_PER_SLOPE, _GL_MAX = 32, 24, 256
"""``m = 1``: ``min(256, 32 + 24 a)`` nodes per half line for the steepest slope ``a``."""
_ELEMENTS_PER_CHUNK = 1 << 18
"""Bound on ``batch * N_chunk * K_chunk * Q`` (``bvn_delta`` holds up to 20 temporaries each)."""


@dataclass(frozen=True, kw_only=True)
class ConditionalScores:
    """The criteria of candidates given pending labels (nats).

    Attributes:
        entropy: ``H(y_c | y_S)``, ``batch x N``.
        information: ``mean_r I(y_c; y_r | y_S)``, ``batch x N`` (``None`` without references).
    """

    entropy: Tensor
    information: Tensor | None


class _Nodes(NamedTuple):
    """Quadrature over the whitened pending latents ``xi``, grouped by orthant of ``u_S``."""

    xi: Tensor  # batch x Q x m
    onehot: Tensor  # batch x Q x O: node weight in the column of its orthant, else 0
    mass: Tensor  # batch x O: P(y_S = orthant) by the rule


class _Side(NamedTuple):
    """One side (candidates or references) conditioned on ``u_S``: ``f | xi`` moments."""

    w: Tensor  # batch x N x m, w = L^-1 Sigma_S.
    s: Tensor  # batch x N, sqrt(1 + conditional variance)
    mean: Tensor  # batch x N


def _whiten(L: Tensor, mean: Tensor, var: Tensor, cov_xs: Tensor) -> _Side:
    """``w = L^-1 Sigma_Sx`` and ``sqrt(1 + v - |w|^2)``, each point of one side."""
    if cov_xs.shape[-1] == 0:
        w = cov_xs
    else:
        batch = torch.broadcast_shapes(L.shape[:-2], cov_xs.shape[:-2])
        Lb = L.expand(*batch, *L.shape[-2:])
        rhs = cov_xs.mT.expand(*batch, *cov_xs.shape[-1:], cov_xs.shape[-2])
        w = torch.linalg.solve_triangular(Lb, rhs, upper=False).mT  # batch x N x m
    v = (var - (w * w).sum(-1)).clamp(min=0)
    return _Side(w, torch.sqrt(1 + v), mean)


def _slope(side: _Side) -> Tensor:
    """The largest ``|d h / d xi|`` of a side (``m = 1``), a scalar."""
    if side.w.numel() == 0:
        return side.s.new_zeros(())
    return (side.w.abs().amax(-1) / side.s).amax()


def _orthant_onehot(codes: Tensor, weight: Tensor) -> Tensor:
    """Per-row orthant codes ``batch x Q`` -> ``batch x Q x O`` weights, ``O`` the most used."""
    sorted_codes, perm = codes.sort(dim=-1)
    new = torch.ones_like(sorted_codes, dtype=torch.bool)
    new[..., 1:] = sorted_codes[..., 1:] != sorted_codes[..., :-1]
    slot_sorted = new.long().cumsum(-1) - 1
    slot = torch.empty_like(slot_sorted).scatter_(-1, perm, slot_sorted)
    n_slots = int(slot.max()) + 1
    return weight[..., None] * torch.nn.functional.one_hot(slot, n_slots).to(weight)


def _nodes(mean_s: Tensor, L: Tensor, slope: Tensor, qmc_samples: int, seed: int) -> _Nodes:
    """Nodes and orthant weights for ``m = 0`` (one node), ``1`` (Gauss-Legendre), ``>= 2``."""
    batch, m = mean_s.shape[:-1], mean_s.shape[-1]
    like = mean_s
    if m == 0:
        one = like.new_ones(*batch, 1, 1)
        return _Nodes(like.new_zeros(*batch, 1, 0), one, one[..., 0])
    if m == 1:
        n = int(min(_GL_MAX, _GL_BASE + math.ceil(_GL_PER_SLOPE * float(slope))))
        u, wq = (
            torch.as_tensor(a, dtype=like.dtype, device=like.device) for a in gauss_legendre_01(n)
        )
        xi0 = -mean_s[..., 0] / L[..., 0, 0]  # batch: u_S > 0 <=> xi > xi0
        halves = []
        for sign, edge in ((-1.0, -xi0), (1.0, xi0)):  # y_S = 0: xi = -t, t > -xi0; y_S = 1
            lo = edge.clamp(min=-_TAIL)
            hi = torch.sqrt(edge.clamp(min=0) ** 2 + _TAIL**2)
            t = lo[..., None] + (hi - lo)[..., None] * u  # batch x n
            w = (hi - lo)[..., None] * wq * torch.exp(-0.5 * t * t) / math.sqrt(2 * math.pi)
            halves.append((sign * t, w))
        xi = torch.cat([halves[0][0], halves[1][0]], -1)[..., None]  # batch x 2n x 1
        zero = torch.zeros_like(halves[0][1])
        onehot = torch.stack(
            [torch.cat([halves[0][1], zero], -1), torch.cat([zero, halves[1][1]], -1)], -1
        )  # batch x 2n x 2
        return _Nodes(xi, onehot, onehot.sum(-2))
    engine = torch.quasirandom.SobolEngine(m, scramble=True, seed=seed)
    p = engine.draw(qmc_samples, dtype=torch.float64).clamp(1e-12, 1 - 1e-12)
    xi = torch.special.ndtri(p).to(like)  # Q x m, shared by the batch
    z = mean_s[..., None, :] + xi @ L.mT  # batch x Q x m: u_S at the nodes
    bits = torch.ones((), dtype=torch.long, device=like.device) << torch.arange(
        m, device=like.device
    )
    codes = ((z > 0).long() * bits).sum(-1)  # batch x Q
    weight = like.new_full(codes.shape, 1.0 / qmc_samples)
    onehot = _orthant_onehot(codes, weight)
    return _Nodes(xi.expand(*codes.shape, m), onehot, onehot.sum(-2))


def _at_nodes(side: _Side, xi: Tensor) -> Tensor:
    """``h = (mean + w^T xi) / sqrt(1 + v')`` at every node, ``batch x N x Q``."""
    shift = side.w @ xi.mT if xi.shape[-1] else xi.new_zeros(()).expand(*xi.shape[:-2], 1, 1)
    return (side.mean[..., None] + shift) / side.s[..., None]


def _entropy2(p: Tensor, q: Tensor) -> Tensor:
    return -(torch.special.xlogy(p, p) + torch.special.xlogy(q, q))


class _Marg(NamedTuple):
    """Orthant-conditional marginals of one side: ``Phi(h)`` centred per node, and the means."""

    h: Tensor  # batch x N x Q
    centred: Tensor  # Phi(h) - pbar(orthant of the node), batch x N x Q
    p: Tensor  # pbar = E[Phi(h) | s], batch x N x O
    q: Tensor  # E[Phi(-h) | s], batch x N x O
    entropy: Tensor  # H(pbar), batch x N x O


def _marginals(h: Tensor, nodes: _Nodes) -> _Marg:
    tiny = torch.finfo(h.dtype).tiny
    mass = nodes.mass.clamp(min=tiny)[..., None, :]  # batch x 1 x O
    P, Qm = torch.special.ndtr(h), torch.special.ndtr(-h)
    onehot = nodes.onehot[..., None, :, :]  # batch x 1 x Q x O
    p = (P[..., None, :] @ onehot).squeeze(-2) / mass
    q = (Qm[..., None, :] @ onehot).squeeze(-2) / mass
    slot = nodes.onehot.argmax(-1)  # batch x Q (a node's orthant column)
    pbar = torch.gather(p, -1, slot[..., None, :].expand(*p.shape[:-1], slot.shape[-1]))
    return _Marg(h, P - pbar, p, q, _entropy2(p, q))


def _information(c: _Marg, r: _Marg, rho: Tensor, nodes: _Nodes) -> Tensor:
    """``sum_r sum_s P(s) I(y_c; y_r | y_S = s)`` for a chunk, ``batch x N_c``."""
    delta = bvn_delta(c.h[..., :, None, :], r.h[..., None, :, :], rho[..., None])  # b x N x K x Q
    delta.addcmul_(c.centred[..., :, None, :], r.centred[..., None, :, :])
    dep = delta @ nodes.onehot[..., None, :, :]  # batch x N x K x O: P(s) D(s)
    tiny = torch.finfo(dep.dtype).tiny
    mass = nodes.mass[..., None, None, :]  # batch x 1 x 1 x O
    pc, qc = c.p[..., :, None, :], c.q[..., :, None, :]
    pr = r.p[..., None, :, :]
    p11 = (pc * pr + dep / mass.clamp(min=tiny)).clamp_(tiny, 1)
    ent = p11 * p11.log()
    p10 = (pc - p11).clamp_(min=tiny)
    ent.addcmul_(p10, p10.log())
    p01 = (pr - p11).clamp_(min=tiny)
    ent.addcmul_(p01, p01.log())
    p00 = (qc - p01).clamp_(min=tiny)
    ent.addcmul_(p00, p00.log())
    mi = (c.entropy[..., :, None, :] + r.entropy[..., None, :, :] + ent).clamp_(min=0)
    return (mi * mass).sum(-1).sum(-1)


def conditional_scores(
    mean_s: Tensor,
    cov_ss: Tensor,
    mean_c: Tensor,
    var_c: Tensor,
    cov_cs: Tensor,
    mean_r: Tensor | None = None,
    var_r: Tensor | None = None,
    cov_rs: Tensor | None = None,
    cov_cr: Tensor | Callable[[int, int], Tensor] | None = None,
    *,
    qmc_samples: int = QMC_SAMPLES,
    seed: int = QMC_SEED,
) -> ConditionalScores:
    """``H(y_c | y_S)`` and ``mean_r I(y_c; y_r | y_S)`` from the latent posterior's moments.

    The numerical core of :func:`pending_scores` (module docstring), for callers that hold the
    moments already (the BoTorch q-batch, whose chain-rule terms share one posterior call).
    All arguments broadcast in their ``batch`` dimensions; probit units, noise-free labels.

    Args:
        mean_s: Means of the pending latents ``f_S``, ``batch x m`` (``m = 0`` allowed).
        cov_ss: Their covariance, ``batch x m x m`` (without the label noise).
        mean_c: Candidate means, ``batch x N``.
        var_c: Candidate variances, ``batch x N``.
        cov_cs: ``Cov[f_c, f_S]``, ``batch x N x m``.
        mean_r: Reference means, ``batch x K`` (``None``: entropy only).
        var_r: Reference variances, ``batch x K``.
        cov_rs: ``Cov[f_r, f_S]``, ``batch x K x m``.
        cov_cr: ``Cov[f_c, f_r]``, ``batch x N x K``, or a function of a candidate range
            ``(start, stop)`` returning ``batch x (stop - start) x K``.
        qmc_samples: Sobol points for ``m >= 2``.
        seed: The Sobol sequence's scrambling seed.

    Returns:
        The scores, each ``batch x N``.

    Raises:
        InputDataError: For more than :data:`MAX_PENDING` pending points or a bad
            ``qmc_samples`` (a ``ValueError``).
    """
    m = mean_s.shape[-1]
    if m > MAX_PENDING:
        raise InputDataError(f"X_pending: at most {MAX_PENDING} pending points, got {m}")
    if qmc_samples < 1:
        raise InputDataError(f"qmc_samples must be >= 1, got {qmc_samples}")
    eye = torch.eye(m, dtype=cov_ss.dtype, device=cov_ss.device)
    L = safe_cholesky(cov_ss + eye) if m else cov_ss  # L L^T = Cov[u_S]
    side_c = _whiten(L, mean_c, var_c, cov_cs)
    with_refs = mean_r is not None and var_r is not None and cov_rs is not None
    side_r = _whiten(L, mean_r, var_r, cov_rs) if with_refs else None  # type: ignore[arg-type]
    slope = _slope(side_c) if side_r is None else torch.maximum(_slope(side_c), _slope(side_r))
    nodes = _nodes(mean_s, L, slope, qmc_samples, seed)
    c_all = _marginals(_at_nodes(side_c, nodes.xi), nodes)
    entropy = (c_all.entropy * nodes.mass[..., None, :]).sum(-1)  # batch x N
    if side_r is None or cov_cr is None:
        return ConditionalScores(entropy=entropy, information=None)
    r_all = _marginals(_at_nodes(side_r, nodes.xi), nodes)
    n_c, n_r, n_q = mean_c.shape[-1], side_r.mean.shape[-1], nodes.xi.shape[-2]
    batch = torch.broadcast_shapes(entropy.shape[:-1], r_all.p.shape[:-2], nodes.mass.shape[:-1])
    per_pair = max(1, batch.numel() * n_q)
    k_chunk = max(1, min(n_r, _ELEMENTS_PER_CHUNK // per_pair))
    c_chunk = max(1, _ELEMENTS_PER_CHUNK // (per_pair * k_chunk))
    out = []
    for i in range(0, n_c, c_chunk):
        j = min(n_c, i + c_chunk)
        cov = cov_cr(i, j) if callable(cov_cr) else cov_cr[..., i:j, :]  # batch x Nc x K
        c = _Marg(*(t[..., i:j, :] for t in c_all))
        wc, sc = side_c.w[..., i:j, :], side_c.s[..., i:j]
        total = entropy.new_zeros(())
        for a in range(0, n_r, k_chunk):
            b = min(n_r, a + k_chunk)
            r = _Marg(*(t[..., a:b, :] for t in r_all))
            wr, sr = side_r.w[..., a:b, :], side_r.s[..., a:b]
            rho = cov[..., a:b] - wc @ wr.mT if wc.shape[-1] else cov[..., a:b]
            rho = (rho / (sc[..., :, None] * sr[..., None, :])).clamp(-1, 1)
            total = total + _information(c, r, rho, nodes)
        out.append(total / n_r)
    return ConditionalScores(entropy=entropy, information=torch.cat(out, -1))


# --------------------------------------------------------------------------- model level
def _check_pending(X_pending: Tensor | None, d: int | None) -> Tensor | None:
    if X_pending is None:
        return None
    if isinstance(X_pending, Tensor) and X_pending.dim() >= 2 and X_pending.shape[-2] == 0:
        return None
    return check_inputs(X_pending, "X_pending", d, "pending set")


def _flat(post: LatentPosterior, *sets: Tensor | None) -> bool:
    """Whether candidates' batch dims can be flattened: unbatched model, 2-D other sets."""
    return reveals_unbatched(post) and all(s is None or s.dim() == 2 for s in sets)


def pending_scores(
    model: LatentPosterior | Any,
    X: Tensor,
    X_ref: Tensor | None = None,
    X_pending: Tensor | None = None,
    *,
    link: Link | None = None,
    qmc_samples: int = QMC_SAMPLES,
    seed: int = QMC_SEED,
) -> ConditionalScores:
    """Both criteria of the candidates given the pending points' labels still to come.

    Args:
        model: Whatever :func:`~torchsym.models.adapt.as_latent_posterior` accepts (our
            classifier, a GPyTorch or BoTorch model, a scikit-learn GP classifier, a
            :class:`~torchsym.models.base.LatentPosterior`).
        X: Candidates, ``batch x N x d`` (or ``N x d``).
        X_ref: References, ``K x d`` (or ``batch x K x d``); ``None``: entropy only.
        X_pending: Pending points, ``m x d`` (or ``batch x m x d``); ``None`` or ``m = 0``:
            no pending point (the closed forms, to rounding).
        link: ``"probit"`` or ``"logistic"`` where the model does not tell.
        qmc_samples: Sobol points for ``m >= 2``.
        seed: The Sobol sequence's scrambling seed.

    Returns:
        ``entropy`` (``H(y_c | y_S)``) and ``information`` (``mean_r I(y_c; y_r | y_S)``),
        each ``batch x N``, nats.

    Raises:
        InputDataError: Naming the argument, for inputs of the wrong shape or width, NaN, an
            empty set, too many pending points, or pending points of a model with label noise
            (a ``ValueError``).
        UnknownLinkError: If the model's link cannot be told.
    """
    post = as_latent_posterior(model, link)
    d = model_dim(post)
    X = check_inputs(X, "X", d)
    if X_ref is not None:
        X_ref = check_inputs(X_ref, "X_ref", d, "reference set")
    Xp = _check_pending(X_pending, d)
    if not is_noiseless(model_label_noise(post)):
        if Xp is not None:
            raise InputDataError(
                "X_pending: the pending criteria do not model label noise yet; the model's "
                "label_noise is not 0 (score without pending points)"
            )
        info = None if X_ref is None else GlobalEntropyReduction(post, X_ref)(X)
        return ConditionalScores(entropy=LocalEntropy(post)(X), information=info)
    if X.dim() > 2 and _flat(post, X_ref, Xp):  # t-batches of one model: one pool
        flat = pending_scores(  # post is in probit units already
            post,
            X.reshape(-1, X.shape[-1]),
            X_ref,
            Xp,
            link="probit",
            qmc_samples=qmc_samples,
            seed=seed,
        )
        info = flat.information
        return ConditionalScores(
            entropy=flat.entropy.reshape(X.shape[:-1]),
            information=None if info is None else info.reshape(X.shape[:-1]),
        )
    mean_c, var_c = post.marginals(X)  # batch x N
    if Xp is None:
        mean_s = mean_c.new_zeros(0)
        cov_ss, cov_cs = mean_c.new_zeros(0, 0), mean_c.new_zeros(*mean_c.shape, 0)
    else:
        mean_s, cov_ss = joint_moments(post, Xp)  # batch x m, batch x m x m
        cov_cs = post.cross_covariance(X, Xp)  # batch x N x m
    if X_ref is None:
        return conditional_scores(
            mean_s, cov_ss, mean_c, var_c, cov_cs, qmc_samples=qmc_samples, seed=seed
        )
    mean_r, var_r = post.marginals(X_ref)  # batch x K
    no_s = mean_r.new_zeros(*mean_r.shape, 0)
    cov_rs = no_s if Xp is None else post.cross_covariance(X_ref, Xp)  # batch x K x m
    cov_ref = cross_covariance_fn(post, X_ref)
    return conditional_scores(
        mean_s,
        cov_ss,
        mean_c,
        var_c,
        cov_cs,
        mean_r,
        var_r,
        cov_rs,
        lambda i, j: cov_ref(X[..., i:j, :]),
        qmc_samples=qmc_samples,
        seed=seed,
    )


def pending_global_entropy_reduction(
    model: LatentPosterior | Any,
    X: Tensor,
    X_ref: Tensor,
    X_pending: Tensor | None = None,
    *,
    link: Link | None = None,
    qmc_samples: int = QMC_SAMPLES,
    seed: int = QMC_SEED,
) -> Tensor:
    """The global criterion given pending labels, ``mean_r I(y_c; y_r | y_S)``, ``batch x N``.

    With no pending point it equals :func:`~torchsym.acquisition.global_entropy_reduction`
    (to ``1e-15`` in float64). Arguments as :func:`pending_scores`.

    Args:
        model: The model (see :func:`pending_scores`).
        X: Candidates, ``batch x N x d`` (or ``N x d``).
        X_ref: References, ``K x d`` (or ``batch x K x d``).
        X_pending: Pending points, ``m x d`` (or ``batch x m x d``), or ``None``.
        link: ``"probit"`` or ``"logistic"`` where the model does not tell.
        qmc_samples: Sobol points for ``m >= 2``.
        seed: The Sobol sequence's scrambling seed.

    Returns:
        Expected information in nats, ``batch x N``.
    """
    out = pending_scores(
        model, X, X_ref, X_pending, link=link, qmc_samples=qmc_samples, seed=seed
    ).information
    if out is None:  # pragma: no cover - X_ref is checked, so references are there
        raise InputDataError("X_ref: references are needed")
    return out


def pending_local_entropy(
    model: LatentPosterior | Any,
    X: Tensor,
    X_pending: Tensor | None = None,
    *,
    link: Link | None = None,
    qmc_samples: int = QMC_SAMPLES,
    seed: int = QMC_SEED,
) -> Tensor:
    """The local criterion given pending labels, ``H(y_c | y_S)``, ``batch x N`` (nats).

    With no pending point it equals :func:`~torchsym.acquisition.local_entropy`.

    Args:
        model: The model (see :func:`pending_scores`).
        X: Candidates, ``batch x N x d`` (or ``N x d``).
        X_pending: Pending points, ``m x d`` (or ``batch x m x d``), or ``None``.
        link: ``"probit"`` or ``"logistic"`` where the model does not tell.
        qmc_samples: Sobol points for ``m >= 2``.
        seed: The Sobol sequence's scrambling seed.

    Returns:
        Entropies in nats, ``batch x N``.
    """
    return pending_scores(
        model, X, None, X_pending, link=link, qmc_samples=qmc_samples, seed=seed
    ).entropy
