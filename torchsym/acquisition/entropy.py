r"""Entropy-based acquisition functions: local uncertainty and global uncertainty reduction.

The paper (Kulick et al., *Active Learning for Teaching a Robot Grounded Relational Symbols*,
IJCAI 2013, Sec. 3.2) scores a pool of physically feasible candidate situations by

* **local** uncertainty (eq. 4): the predictive entropy ``v_D(x) = H(y(x) | D)``;
* **global** uncertainty reduction (eqs. 2-3): ``Upsilon(D) - E_y'[Upsilon(D u {(x', y')})]``
  with the integrated entropy ``Upsilon(D) = int v_D(x) dx`` estimated by the mean over ``K``
  reference situations (Monte-Carlo integration, [Cohn et al., 1996]);
* **random** choice, the baseline (:mod:`torchsym.acquisition.random`).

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

We never form ``p11`` by itself but the *dependence term*
``delta = Phi2(hc, hr; rho) - Phi(hc) Phi(hr)`` (Drezner-Wesolowsky / Plackett; its numerics,
Genz's algorithm, are in :mod:`torchsym.acquisition.bvn`), and the table is
``p_ij = a_ij +- delta`` with ``a_ij`` the product of the marginals (``+`` on the diagonal).
Then ``I = sum_ij p_ij log1p(+-delta / a_ij)``, accurate even when the dependence is tiny (far
references), where the textbook ``H(y_r) - E H(y_r | y_c)`` loses all its digits to
cancellation. For ``|rho| < 0.25`` (most pairs: far references) ``delta`` is the
tetrachoric series ``sum_j rho^(j+1) / (j+1) g_j(hc) g_j(hr)`` in Hermite functions, 20 terms
(error < 3e-15), at ``2 x 20`` multiply-adds per pair; Genz's quadrature only for the rest. Its
Gauss-Legendre nodes are held as buffers of :class:`GlobalEntropyReduction`, so
``.to(device)`` moves them.

Label noise. A teacher who flips each answer with probability ``eps`` (the flip likelihood of
:mod:`torchsym.models.noise`, which a model declares as ``label_noise``) is scored through two
independent binary symmetric channels: ``P(y = 1) = eps + (1 - 2 eps) Phi(h)`` for the local
criterion and each margin of the table, and the noise-free table pushed through the channels,
``T P T^T`` with ``T = [[1 - eps, eps], [eps, 1 - eps]]``. The product of the margins goes to
the product of the flipped margins and the dependence term to ``(1 - 2 eps)^2 delta``, so the
closed form keeps its shape: flipped ``p``, scaled ``delta``. Both labels are the teacher's
answers (the entropy of the reference's answer is what the local criterion scores there too).
``eps = 0`` runs the noise-free code unchanged.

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
model's batch shape broadcast with that of the inputs.
:class:`~torchsym.models.gp_classifier.GPSymbolClassifier` supports ``batch = (R,)``; any
object with ``marginals`` and ``cross_covariance`` following the same broadcasting rules (a
:class:`~torchsym.models.base.LatentPosterior`, e.g. a mock with ``R1 x R2``) works, and a plain
GPyTorch model is wrapped by :class:`~torchsym.models.gpytorch.GPyTorchPosterior`. A model may
also offer ``cross_covariance_with(X_ref)`` (a function of the candidates), so that the global
criterion computes the reference side of the covariance once rather than per chunk of
candidates.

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
from typing import Any, Literal, NamedTuple

import torch
from gpytorch.models import GP
from torch import Tensor

from torchsym.acquisition.base import AcquisitionFunction
from torchsym.acquisition.bvn import (
    RULE_NODES,
    Rules,
    bvn_delta,
    gauss_legendre_01,
    hermite_functions,
)
from torchsym.errors import InputDataError
from torchsym.models.base import LatentPosterior, cross_covariance_fn, reveals_unbatched
from torchsym.models.link import Link
from torchsym.models.noise import flip_probability, is_noiseless, model_label_noise, noise_for

__all__ = [
    "GlobalEntropyReduction",
    "LocalEntropy",
    "Method",
    "binary_entropy",
    "global_entropy_reduction",
    "local_entropy",
    "probit_mutual_information",
]

Method = Literal["closed_form", "adf", "refit"]
"""How :class:`GlobalEntropyReduction` computes the expected reduction."""

_TWO_PI = 2.0 * math.pi

_SERIES_RHO = 0.25
_SERIES_TERMS = 20
"""Below ``|rho| = 0.25`` the MI uses 20 terms of the tetrachoric series (error < 3e-15)."""
_ELEMENTS_PER_CHUNK = 1 << 19
"""Default bound on ``batch * N_chunk * K`` in the closed form and ADF (memory and cache).

At ``2^17`` a query of experiment 1 (1000 learners, 100 candidates x 100 references) scored
one candidate per chunk; ``2^19`` (five per chunk, 4 MB per float64 temporary) took 0.6-0.65
of its time on the 2-core machine, and one learner's 2000 x 1000 the same or less."""
_ELEMENTS_PER_FETCH = 1 << 20
"""Bound on ``batch * N_fetch * K`` per cross-covariance call of a model without
``cross_covariance_with`` (each call evaluates the references anew)."""


def binary_entropy(p: Tensor) -> Tensor:
    """Entropy in nats of a Bernoulli with success probability ``p`` (elementwise)."""
    return -(torch.special.xlogy(p, p) + torch.special.xlogy(1 - p, 1 - p))


def _entropy_of_h(h: Tensor) -> Tensor:
    """Binary entropy of ``Phi(h)``, accurate in both tails (log_ndtr)."""
    return -(
        torch.special.ndtr(h) * torch.special.log_ndtr(h)
        + torch.special.ndtr(-h) * torch.special.log_ndtr(-h)
    )


def _label_entropy(h: Tensor, eps: float | Tensor) -> Tensor:
    """Binary entropy of the flipped ``eps + (1 - 2 eps) Phi(h)`` (``eps`` broadcast)."""
    if is_noiseless(eps):
        return _entropy_of_h(h)
    p = flip_probability(torch.special.ndtr(h), eps)
    q = flip_probability(torch.special.ndtr(-h), eps)
    return -(torch.special.xlogy(p, p) + torch.special.xlogy(q, q))


class _Side(NamedTuple):
    """Per-point quantities of one side (candidates or references) of the pair table."""

    h: Tensor  # mean / sqrt(1 + var)
    inv_s: Tensor  # 1 / sqrt(1 + var)
    p: Tensor  # Phi(h) = P(y = 1), flipped under label noise
    q: Tensor  # Phi(-h) = P(y = 0), flipped under label noise
    entropy: Tensor  # H(y)
    g: list[Tensor]  # Hermite functions g_j(h), j < _SERIES_TERMS
    gain: float | Tensor = 1.0  # 1 - 2 eps: the channel's factor on the dependence term


def _side(mean: Tensor, var: Tensor, eps: float | Tensor = 0.0) -> _Side:
    """One side's quantities; ``eps`` broadcasts with ``mean`` (a float, or ``batch x 1 x 1``)."""
    inv_s = torch.rsqrt(1 + var)
    h = mean * inv_s
    if not is_noiseless(eps):
        return _Side(
            h,
            inv_s,
            flip_probability(torch.special.ndtr(h), eps),
            flip_probability(torch.special.ndtr(-h), eps),
            _label_entropy(h, eps),
            hermite_functions(h, _SERIES_TERMS),
            1.0 - 2.0 * eps,
        )
    return _Side(
        h,
        inv_s,
        torch.special.ndtr(h),
        torch.special.ndtr(-h),
        _entropy_of_h(h),
        hermite_functions(h, _SERIES_TERMS),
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
        delta[big] = bvn_delta(c.h.expand(shape)[big], r.h.expand(shape)[big], rho[big], rules)
    if not (is_noiseless(1.0 - c.gain) and is_noiseless(1.0 - r.gain)):
        delta.mul_(c.gain * r.gain)  # the two flip channels: (1 - 2 eps_c)(1 - 2 eps_r) delta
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
    *,
    label_noise: float | Tensor = 0.0,
) -> Tensor:
    r"""``I(y_c; y_r)`` for probit labels of jointly Gaussian latents (nats, elementwise).

    ``y = 1[f + e > 0]``, ``e ~ N(0, 1)``; ``(f_c, f_r)`` Gaussian with the given means,
    variances and covariance. ``I = H(y_c) + H(y_r) - H(y_c, y_r)`` with the table from
    ``delta = Phi2 - Phi Phi`` (module docstring); ``>= 0`` (clamped against rounding).
    Absolute error about ``1e-15`` in float64. With ``label_noise`` both labels are flipped
    independently with that probability (the table through two flip channels).

    Args:
        mean_c: Means of ``f_c``; all arguments broadcast together (e.g. ``batch x N x 1``).
        var_c: Variances of ``f_c``.
        mean_r: Means of ``f_r`` (e.g. ``batch x 1 x K``).
        var_r: Variances of ``f_r``.
        cov: ``Cov[f_c, f_r]`` (e.g. ``batch x N x K``).
        rules: Optional Gauss-Legendre rules (see :func:`bivariate_normal_cdf`).
        label_noise: The flip rate ``eps`` in ``[0, 0.5)`` of both labels, a float or a
            tensor broadcastable with the others.

    Returns:
        The mutual information, the broadcast shape.

    Example:
        >>> import torch
        >>> t = torch.tensor([0.0], dtype=torch.float64)
        >>> v = torch.tensor([1.0], dtype=torch.float64)
        >>> float(probit_mutual_information(t, v, t, v, t))  # independent labels
        0.0
    """
    c, r = _side(mean_c, var_c, label_noise), _side(mean_r, var_r, label_noise)
    ent = _pair_table_entropy(c, r, cov, rules)
    return ((c.entropy + r.entropy) - ent).clamp_(min=0)


def _flattens(X: Tensor, model: LatentPosterior) -> bool:
    """Whether batched inputs of a model that says it is unbatched are scored as one flat set."""
    return X.dim() > 2 and reveals_unbatched(model)


def _adf_reduction(
    mean_c: Tensor,
    var_c: Tensor,
    mean_r: Tensor,
    var_r: Tensor,
    cov: Tensor,
    eps: float | Tensor = 0.0,
) -> Tensor:
    """``H(y_r) - E_y[H(y_r | ADF update with (c, y))]``, elementwise (see module docstring).

    Under label noise ``eps`` the site update is the flip likelihood's: the same formulas with
    ``lam = (1 - 2 eps) N(z) / (eps + (1 - 2 eps) Phi(z))``, and both labels flipped.
    """
    sc = torch.sqrt(1 + var_c)
    h_c = mean_c / sc
    pc = flip_probability(torch.special.ndtr(h_c), eps)
    beta = cov / var_c  # regression of f_r on f_c
    expected = torch.zeros((), dtype=cov.dtype, device=cov.device)
    for s, weight in ((1.0, pc), (-1.0, 1 - pc)):
        z = s * h_c
        if is_noiseless(eps):
            lam = torch.exp(-0.5 * z * z - 0.5 * math.log(_TWO_PI) - torch.special.log_ndtr(z))
        else:
            pdf = torch.exp(-0.5 * z * z - 0.5 * math.log(_TWO_PI))
            lam = (1 - 2 * eps) * pdf / flip_probability(torch.special.ndtr(z), eps)
        m_new = mean_c + s * var_c * lam / sc
        v_new = (var_c - var_c**2 * lam * (z + lam) / (1 + var_c)).clamp(min=0)
        mr_new = mean_r + beta * (m_new - mean_c)
        vr_new = (var_r - beta**2 * (var_c - v_new)).clamp(min=0)
        expected = expected + weight * _label_entropy(mr_new / torch.sqrt(1 + vr_new), eps)
    return _label_entropy(mean_r / torch.sqrt(1 + var_r), eps) - expected


# --------------------------------------------------------------------------- modules
class LocalEntropy(AcquisitionFunction):
    """Predictive entropy ``H(y | x, D)`` (paper eq. 4), in nats.

    ``p = Phi(mu / sqrt(1 + s2))`` from the latent marginals; computed from ``log_ndtr`` so
    that it stays accurate for confident predictions. Under the model's label noise ``eps``
    (:attr:`~torchsym.acquisition.base.AcquisitionFunction.label_noise`) the entropy of the
    teacher's answer, ``eps + (1 - 2 eps) p``.

    Example:
        >>> import torch
        >>> from torchsym.models.gp_classifier import GPSymbolClassifier
        >>> X = torch.tensor([[0.0], [2.0]], dtype=torch.float64)
        >>> clf = GPSymbolClassifier(iterations=5).fit(X, torch.tensor([1.0, 0.0]).double())
        >>> LocalEntropy(clf)(torch.zeros(3, 1, dtype=torch.float64)).shape
        torch.Size([3])
    """

    def forward(self, X: Tensor) -> Tensor:
        """Entropy of ``y`` at each candidate, ``batch x N``, in ``[0, log 2]``.

        Args:
            X: Candidates, ``batch x N x d`` (or ``N x d``); a batch of inputs broadcasts with
                the model's (``b x 1 x d`` for an unbatched model gives ``b x 1``).
        """
        X = self._check_X(X)
        if _flattens(X, self.model):  # t-batches of one model: one set of inputs
            return self(X.reshape(-1, X.shape[-1])).reshape(X.shape[:-1])
        mean, var = self.model.marginals(X)  # batch x N
        return _label_entropy(mean / torch.sqrt(1 + var), noise_for(self.label_noise, mean))


class GlobalEntropyReduction(AcquisitionFunction):
    """Expected reduction of the integrated entropy over references (paper eqs. 2-3).

    ``score(c) = mean_r [H(y_r | D) - E_{y_c} H(y_r | D u {(x_c, y_c)})]``; under the
    model's label noise (:attr:`~torchsym.acquisition.base.AcquisitionFunction.label_noise`)
    of the teacher's flipped answers (module docstring), by every method.

    Args:
        model: The model (see :class:`~torchsym.acquisition.base.AcquisitionFunction`);
            ``method="refit"`` needs a
            :class:`~torchsym.models.gp_classifier.GPSymbolClassifier` (``clone_unfitted``,
            ``train_X``, ``train_y``).
        reference_X: Reference situations, ``K x d`` or ``batch x K x d``.
        method: ``"closed_form"`` (default; exact Bayesian update of the Gaussian posterior:
            mean mutual information, ``>= 0``), ``"adf"`` (one EP-site update per label) or
            ``"refit"`` (brute-force refits, slow).
        chunk_size: Candidates per chunk (bounds memory; results do not depend on it).
            Default: about ``2**17 / (batch * K)`` for the closed form and ADF, all
            candidates in one batched fit for ``"refit"``.
        link: ``"probit"`` or ``"logistic"`` where the model does not tell (see
            :class:`~torchsym.acquisition.base.AcquisitionFunction`).

    Raises:
        InputDataError: For an unknown method, a model ``"refit"`` cannot refit, or an invalid
            ``reference_X`` (a ``ValueError``).
    """

    def __init__(
        self,
        model: LatentPosterior | GP | Any,
        reference_X: Tensor,
        method: Method = "closed_form",
        chunk_size: int | None = None,
        *,
        link: Link | None = None,
    ) -> None:
        super().__init__(model, link=link)
        if method not in ("closed_form", "adf", "refit"):
            raise InputDataError(f"method must be 'closed_form', 'adf' or 'refit', got {method!r}")
        if chunk_size is not None and chunk_size < 1:
            raise InputDataError(f"chunk_size must be >= 1, got {chunk_size}")
        if method == "refit" and not all(
            hasattr(self.model, a) for a in ("clone_unfitted", "train_X", "train_y")
        ):
            raise InputDataError(
                "method='refit' needs a GPSymbolClassifier-like model "
                "(clone_unfitted, train_X, train_y)"
            )
        self.method = method
        self.chunk_size = chunk_size
        self.register_buffer(
            "reference_X", self._check_X(reference_X, "reference_X", "reference set")
        )
        for n in RULE_NODES:
            u, w = gauss_legendre_01(n)
            self.register_buffer(f"_gl{n}_u", torch.as_tensor(u, dtype=torch.float64))
            self.register_buffer(f"_gl{n}_w", torch.as_tensor(w, dtype=torch.float64))

    def _rules(self) -> dict[int, tuple[Tensor, Tensor]]:
        return {n: (getattr(self, f"_gl{n}_u"), getattr(self, f"_gl{n}_w")) for n in RULE_NODES}

    def forward(self, X: Tensor) -> Tensor:
        """Expected entropy reduction per candidate, ``batch x N`` (nats).

        Args:
            X: Candidates, ``batch x N x d`` (or ``N x d``); a batch of inputs broadcasts with
                the model's (``b x 1 x d`` for an unbatched model and ``K x d`` references
                gives ``b x 1``).
        """
        X = self._check_X(X)
        if self.method == "refit":
            return self._refit(X)
        if self.reference_X.dim() == 2 and _flattens(X, self.model):
            # t-batches of one model against one reference set: score them as one pool
            return self(X.reshape(-1, X.shape[-1])).reshape(X.shape[:-1])
        model, X_ref = self.model, self.reference_X
        mean_r, var_r = model.marginals(X_ref)  # batch x K
        mean_r, var_r = mean_r.unsqueeze(-2), var_r.unsqueeze(-2)  # batch x 1 x K
        mean_c, var_c = model.marginals(X)  # batch x N
        mean_c, var_c = mean_c.unsqueeze(-1), var_c.unsqueeze(-1)  # batch x N x 1
        eps = noise_for(self.label_noise, mean_c, 2)  # a float or batch x 1 x 1
        chunk = self.chunk_size
        if chunk is None:
            batch = torch.broadcast_shapes(mean_c.shape[:-2], mean_r.shape[:-2])
            chunk = max(1, _ELEMENTS_PER_CHUNK // max(1, batch.numel() * X_ref.shape[-2]))
        if self.method == "closed_form":
            # the buffers follow the module, the computation the model's device
            dev = mean_r.device
            rules = {n: (u.to(dev), w.to(dev)) for n, (u, w) in self._rules().items()}
            side_r = _side(mean_r, var_r, eps)  # reference side once: batch x 1 x K
            h_r = side_r.entropy.mean(-1)  # batch x 1
        cov_ref = cross_covariance_fn(model, X_ref)  # the reference side once, where it can
        fetch = chunk  # candidates per cross-covariance call
        if not hasattr(model, "cross_covariance_with"):
            # a model that evaluates the references anew at each call (GPyTorch, BoTorch):
            # fewer, larger blocks, each sliced into the chunks of the pair table
            per = max(1, torch.broadcast_shapes(mean_c.shape[:-2], mean_r.shape[:-2]).numel())
            fetch = chunk * max(1, _ELEMENTS_PER_FETCH // (per * X_ref.shape[-2] * chunk))
        out = []
        for i in range(0, X.shape[-2], chunk):
            if i % fetch == 0:
                block = cov_ref(X[..., i : i + fetch, :])  # batch x N_fetch x K
            mc, vc = mean_c[..., i : i + chunk, :], var_c[..., i : i + chunk, :]
            cov = block[..., i % fetch : i % fetch + chunk, :]  # batch x Nc x K
            if self.method == "closed_form":
                # mean_r I(c; r) = H(y_c) + mean_r H(y_r) - mean_r H(y_c, y_r)
                side_c = _side(mc, vc, eps)  # batch x Nc x 1
                ent = _pair_table_entropy(side_c, side_r, cov, rules).mean(-1)
                s = (side_c.entropy.squeeze(-1) + h_r - ent).clamp_(min=0)
            else:
                s = _adf_reduction(mc, vc, mean_r, var_r, cov, eps).mean(-1)
            out.append(s)  # batch x Nc
        return torch.cat(out, dim=-1)

    def _refit(self, X: Tensor) -> Tensor:
        model: Any = self.model  # GPSymbolClassifier-like (checked in __init__)
        tX, ty = model.train_X, model.train_y  # batch x n x d, batch x n
        batch = torch.broadcast_shapes(tuple(tX.shape[:-2]), tuple(X.shape[:-2]))
        if len(batch) > 1:
            raise InputDataError(f"method='refit' supports one batch dimension, got {tuple(batch)}")
        X = X.to(tX).expand(*batch, *X.shape[-2:])
        n_pool, n, d = X.shape[-2], tX.shape[-2], tX.shape[-1]
        X_ref = self.reference_X.to(tX)
        p_now = _answer_proba(model, X)  # batch x N
        h_now = binary_entropy(_answer_proba(model, X_ref)).mean(-1, keepdim=True)  # batch x 1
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
            h = binary_entropy(_answer_proba(refit, Xr)).mean(-1).reshape(*batch, m, 2)
            expected.append(h)
        h_new = torch.cat(expected, dim=-2)  # batch x N x 2
        e = (1 - p_now) * h_new[..., 0] + p_now * h_new[..., 1]
        return h_now - e


def _answer_proba(model: Any, X: Tensor) -> Tensor:
    """``P(the teacher says yes)`` at ``X``: ``predict_proba`` through the flip channel."""
    p = model.predict_proba(X)  # batch x N
    return flip_probability(p, noise_for(model_label_noise(model), p))


# --------------------------------------------------------------------------- functional
def local_entropy(
    model: LatentPosterior | GP | Any, X: Tensor, *, link: Link | None = None
) -> Tensor:
    """Functional form of :class:`LocalEntropy`: ``H(y | x, D)``.

    Args:
        model: Our classifier, any :class:`~torchsym.models.base.LatentPosterior`, a GPyTorch
            model in eval mode, a BoTorch model or a scikit-learn GP classifier.
        X: Candidates, ``batch x N x d`` (or ``N x d``).
        link: ``"probit"`` or ``"logistic"`` where the model does not tell.

    Returns:
        Entropies in nats, ``batch x N``.
    """
    return LocalEntropy(model, link=link)(X)


def global_entropy_reduction(
    model: LatentPosterior | GP,
    X: Tensor,
    X_ref: Tensor,
    method: Method = "closed_form",
    chunk_size: int | None = None,
    *,
    link: Link | None = None,
) -> Tensor:
    """Functional form of :class:`GlobalEntropyReduction`, ``batch x N``.

    Args:
        model: Our classifier, any :class:`~torchsym.models.base.LatentPosterior`, a GPyTorch
            model in eval mode, a BoTorch model or a scikit-learn GP classifier.
        X: Candidates, ``batch x N x d`` (or ``N x d``).
        X_ref: References, ``batch x K x d`` (or ``K x d``); checked as ``reference_X``.
        method: ``"closed_form"``, ``"adf"`` or ``"refit"``.
        chunk_size: Candidates per chunk (default: automatic).
        link: ``"probit"`` or ``"logistic"`` where the model does not tell.

    Returns:
        Expected entropy reductions in nats, ``batch x N``.
    """
    return GlobalEntropyReduction(model, X_ref, method, chunk_size, link=link)(X)
