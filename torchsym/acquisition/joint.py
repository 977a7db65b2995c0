r"""The joint information gain of a set of questions about one scene, and its greedy choice.

One built scene answers several questions (issue 15, item 2): a *question* is a grounding of
the symbol in the scene as it stands (every ordered pair of distinct objects for a binary
symbol, every object for a unary one), its features one row of ``X_questions``. The value of
asking a set ``S`` of them together is the global criterion of the set,

.. math::

    \mathrm{gain}(S) = \frac{1}{K}\sum_r I(y_S; y_r)
    = \sum_{j=1}^{m} \frac{1}{K}\sum_r I(y_j; y_r \mid y_{<j}),

by the chain rule, each term the criterion of question ``j`` given the labels of the ones
before it *still to come* (averaged over their distribution), the quantity
:mod:`torchsym.acquisition.pending` computes for BoTorch's ``X_pending``. The greedy set takes
at each step the question of the largest next term. Scenes are compared by the gain of the set
they offer. The baseline (``choice="individual"``) asks the ``q`` individually best questions
(each scored alone, ``m = 0``) and values a scene by the sum of those scores.

How the terms are computed (labels ``y = 1[f + e > 0]``, ``e ~ N(0, 1)``, the latent
posterior Gaussian; all from one posterior call, :func:`question_moments`):

* ``m = 0``: the closed form of :func:`~torchsym.acquisition.entropy.probit_mutual_information`
  (exact).
* ``m = 1`` (``exact=True``, the default): :func:`~torchsym.acquisition.pending.conditional_scores`
  with one pending point, Gauss-Legendre quadrature over its latent (exact to ``1e-12``). So
  the joint gain of two questions is exact (``tests/torchsym/acquisition/test_joint.py``
  checks it against brute-force sums over the eight orthants of ``(y_a, y_b, y_r)``).
* ``m >= 2`` (and ``m = 1`` with ``exact=False``): enumeration over the chosen labels. Each
  label combination ``s`` of the chosen questions is a *branch* with probability ``P(s)`` and a
  Gaussian approximation of ``p(f | D, y_S = s)`` by assumed-density filtering: the chosen
  labels taken in order, each by the exact probit moment update of the whole Gaussian
  (``mu += s lam Sigma_.j / sqrt(1 + v_j)``,
  ``Sigma -= lam (z + lam) Sigma_.j Sigma_j. / (1 + v_j)``, ``lam = N(z) / Phi(z)``,
  ``z = s mu_j / sqrt(1 + v_j)``, the same update as ``method="adf"`` of the global
  criterion); ``P(s)`` is the product of the predictive probabilities along the branch. The
  term is then ``sum_s P(s) mean_r I(y_j; y_r | s)`` with the closed form under each branch's
  Gaussian. After one label the branch moments are exact (its shape is not); each further label
  adds the Gaussian-shape error of ADF. Beyond ``max_branches`` (default 64, i.e. six chosen
  labels enumerated in full) only the most probable branches are kept and their probabilities
  renormalised (a beam).

Measured errors (``python benchmarks/questions_per_build.py --accuracy 30``, float64, 30
random known Gaussians of :func:`~torchsym.testing.random_indexed_gaussian` with output
scale 16 as our classifiers', sets of 3 questions and 6 references, or 10 questions and 10
references; absolute in nats, and relative to the value of the whole set):

* the ``m = 1`` term by ADF branches instead of the exact quadrature (``exact=False``):
  median ``1.6e-7``, 90% ``2.9e-4``, max ``2.8e-3`` nats (relative: median ``5e-6``, 90%
  ``6e-3``, max ``5e-2``), why the quadrature is the default there;
* the ``m = 2`` term (ADF branches) against brute-force orthant sums (nested quadrature):
  median ``8e-7``, 90% ``3e-5``, max ``2e-4`` nats (relative: 90% ``6e-4``, max ``1e-2``);
* the beam, 10 questions, against the full enumeration (512 branches): 64 branches median
  ``1.2e-4``, max ``9.5e-4`` nats (relative: median ``1.4e-3``, max ``1.4e-2``); 16 branches
  median ``4.3e-4``, max ``2.3e-3`` nats (relative: median ``5e-3``, max ``3.5e-2``).

These are approximations of the *exact update* (the orthant sums of
:mod:`~torchsym.acquisition.pending`, whose Sobol sums would cost ``1024`` bivariate normal
tables per candidate and reference and lose accuracy as ``m`` grows). Cost of one greedy
step over ``G`` questions
and ``K`` references: ``B G K`` pair tables for ``B`` branches (``2 n G K`` with the ``m = 1``
quadrature's ``2 n`` nodes, ``n >= 32``). When a set takes every question of the scene
(``q >= G``), its order does not change its exact value, so the questions are taken in the
order of their individual scores and only the next one's term is computed (``B K`` per step).
Measured on the 2-core development machine (shared, so roughly): one build of 10 candidate
scenes of 4-6 objects (up to 30 questions each) and 100 references took about 3 s for
``q = 3`` with ``exact=True``, 0.1 s with ``exact=False``, and 1-2 s for every question
with 16-64 branches (``benchmarks/questions_per_build.py``, which uses ``exact=False`` and
16 branches).

Shapes (``ARCHITECTURE.md``): questions ``batch x G x d`` (a scene's groundings; ``batch``
e.g. the candidate scenes), references ``K x d`` (or ``batch x K x d``), ``mask`` ``batch x G``
(false: padding of a scene with fewer groundings), sets ``batch x q``, gains in nats.

Example:
    >>> import torch
    >>> from torchsym.testing import index_inputs, random_indexed_gaussian
    >>> model = random_indexed_gaussian(16, seed=1)  # a known joint Gaussian over 16 points
    >>> qs = question_moments(model, index_inputs(0, 6), index_inputs(6, 16))
    >>> s = greedy_question_set(qs, 3)
    >>> s.index.shape, bool(s.total <= s.gains[0] * 3)
    (torch.Size([3]), True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import torch
from torch import Tensor

from torchsym.acquisition.base import check_inputs
from torchsym.acquisition.entropy import probit_mutual_information
from torchsym.acquisition.pending import conditional_scores
from torchsym.errors import InputDataError
from torchsym.models.adapt import as_latent_posterior
from torchsym.models.base import LatentPosterior, joint_moments, model_dim
from torchsym.models.link import Link
from torchsym.models.noise import is_noiseless, model_label_noise

__all__ = [
    "MAX_BRANCHES",
    "Choice",
    "QuestionMoments",
    "QuestionSet",
    "chain_gains",
    "greedy_question_set",
    "individual_question_set",
    "joint_gain",
    "question_moments",
    "question_set",
]

Choice = Literal["joint", "individual"]
"""How a set of questions is chosen: greedily by joint gain, or the individually best."""

MAX_BRANCHES = 64
"""Label combinations of the chosen questions kept (all of them up to six chosen labels)."""

_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)
_ELEMENTS_PER_CHUNK = 1 << 19
"""Bound on ``batch * B * G_chunk * K`` per closed-form call."""


@dataclass(frozen=True, kw_only=True)
class QuestionMoments:
    """The joint Gaussian latent posterior over a scene's questions and the references.

    Attributes:
        mean_q: Means of the questions' latents, ``batch x G``.
        cov_q: Their covariance, ``batch x G x G``.
        mean_r: Reference means, ``batch x K``.
        var_r: Reference variances, ``batch x K``.
        cov_qr: ``Cov[f_q, f_r]``, ``batch x G x K``.
        mask: Which questions exist, ``batch x G`` (bool).
    """

    mean_q: Tensor
    cov_q: Tensor
    mean_r: Tensor
    var_r: Tensor
    cov_qr: Tensor
    mask: Tensor

    @property
    def batch_shape(self) -> torch.Size:
        """The leading dimensions (``batch``)."""
        return self.mean_q.shape[:-1]

    @property
    def questions(self) -> int:
        """``G``: questions per scene (with padding)."""
        return self.mean_q.shape[-1]


@dataclass(frozen=True, kw_only=True)
class QuestionSet:
    """A chosen set of questions about each scene of a batch.

    Attributes:
        index: The questions in the order chosen, ``batch x q`` (positions in ``G``).
        valid: Which of them exist, ``batch x q`` (false where a scene has fewer than ``q``).
        gains: Each question's term (joint: given the labels chosen before it; individual: its
            own score), ``batch x q``, nats; 0 where not valid.
        total: The set's value, ``batch`` (the sum of ``gains``).
    """

    index: Tensor
    valid: Tensor
    gains: Tensor
    total: Tensor


def question_moments(
    model: LatentPosterior | Any,
    X_questions: Tensor,
    X_ref: Tensor,
    mask: Tensor | None = None,
    *,
    link: Link | None = None,
) -> QuestionMoments:
    """The moments the criteria of question sets need, from one posterior call.

    Args:
        model: Whatever :func:`~torchsym.models.adapt.as_latent_posterior` accepts; noise-free
            labels (a model with label noise is refused).
        X_questions: The scenes' questions, ``batch x G x d`` (or ``G x d``).
        X_ref: References, ``K x d`` (or ``batch x K x d``).
        mask: Which questions exist, ``batch x G`` (default: all).
        link: ``"probit"`` or ``"logistic"`` where the model does not tell.

    Raises:
        InputDataError: For inputs of the wrong shape, a mask that does not match, or a model
            with label noise (a ``ValueError``).
    """
    post = as_latent_posterior(model, link)
    if not is_noiseless(model_label_noise(post)):
        raise InputDataError(
            "question sets: the joint gain does not model label noise yet (the model's "
            "label_noise is not 0)"
        )
    d = model_dim(post)
    X = check_inputs(X_questions, "X_questions", d)
    X_ref = check_inputs(X_ref, "X_ref", d, "reference set")
    mean_q, cov_q = joint_moments(post, X)  # batch x G, batch x G x G
    mean_r, var_r = post.marginals(X_ref)  # batch x K
    cov_qr = post.cross_covariance(X, X_ref)  # batch x G x K
    batch = torch.broadcast_shapes(mean_q.shape[:-1], mean_r.shape[:-1], cov_qr.shape[:-2])
    G, K = mean_q.shape[-1], mean_r.shape[-1]
    if mask is None:
        mask = torch.ones((*batch, G), dtype=torch.bool, device=mean_q.device)
    elif mask.shape[-1] != G:
        raise InputDataError(f"mask: {mask.shape[-1]} questions for {G}")
    return QuestionMoments(
        mean_q=mean_q.expand(*batch, G),
        cov_q=cov_q.expand(*batch, G, G),
        mean_r=mean_r.expand(*batch, K),
        var_r=var_r.expand(*batch, K),
        cov_qr=cov_qr.expand(*batch, G, K),
        mask=mask.to(device=mean_q.device, dtype=torch.bool).expand(*batch, G),
    )


# --------------------------------------------------------------------------- branches
class _Branches(NamedTuple):
    """Label combinations of the chosen questions, each with an ADF Gaussian (module doc)."""

    logp: Tensor  # batch x B: log P(s)
    mean_q: Tensor  # batch x B x G
    cov_q: Tensor  # batch x B x G x G
    mean_r: Tensor  # batch x B x K
    var_r: Tensor  # batch x B x K
    cov_qr: Tensor  # batch x B x G x K


def _root(qm: QuestionMoments) -> _Branches:
    return _Branches(
        qm.mean_q.new_zeros(*qm.batch_shape, 1),
        qm.mean_q[..., None, :],
        qm.cov_q[..., None, :, :],
        qm.mean_r[..., None, :],
        qm.var_r[..., None, :],
        qm.cov_qr[..., None, :, :],
    )


def _pick(t: Tensor, j: Tensor, dim: int) -> Tensor:
    """``t`` at position ``j`` (``batch``) of dimension ``dim`` (``batch x B x ...``), squeezed."""
    shape = list(t.shape)
    shape[dim] = 1
    view = [*j.shape] + [1] * (t.dim() - j.dim())
    return t.gather(dim, j.reshape(view).expand(shape)).squeeze(dim)


def _split(br: _Branches, j: Tensor, valid: Tensor, max_branches: int) -> _Branches:
    """Condition every branch on both labels of question ``j`` (``batch``); keep the best.

    The children's probabilities are computed first, so that only the kept children (at
    most ``max_branches``) get their moments updated.
    """
    col = _pick(br.cov_q, j, -1)  # batch x B x G: Cov[f_g, f_j]
    mj = _pick(br.mean_q, j, -1)  # batch x B
    vj = _pick(col, j, -1).clamp(min=0)  # batch x B
    row_r = _pick(br.cov_qr, j, -2)  # batch x B x K
    s = torch.sqrt(1 + vj)
    h = mj / s
    ok = valid[..., None]  # batch x 1: an absent question changes nothing
    log_no = torch.where(ok, torch.special.log_ndtr(-h), torch.zeros_like(h))
    log_yes = torch.where(ok, torch.special.log_ndtr(h), torch.full_like(h, -math.inf))
    logp = torch.cat([br.logp + log_no, br.logp + log_yes], -1)  # batch x 2B
    B = h.shape[-1]
    if max_branches < 2 * B:
        keep = logp.topk(max_branches, dim=-1).indices  # batch x B'
    else:
        keep = torch.arange(2 * B, device=h.device).expand(logp.shape)
    parent = keep % B
    sign = torch.where(keep >= B, 1.0, -1.0).to(h)  # y = 1: +1, y = 0: -1
    hp, sp, vp = (t.gather(-1, parent) for t in (h, s, vj))
    z = sign * hp
    lam = torch.exp(-0.5 * z * z - _LOG_SQRT_2PI - torch.special.log_ndtr(z))
    on = ok.to(h.dtype)
    a = on * sign * lam / sp  # batch x B': mean shift per unit covariance
    b = on * lam * (z + lam) / (1 + vp)  # batch x B': covariance shrink
    colp, rowp = _keep(col, parent), _keep(row_r, parent)
    return _Branches(
        logp.gather(-1, keep),
        _keep(br.mean_q, parent) + a[..., None] * colp,
        _keep(br.cov_q, parent) - b[..., None, None] * colp[..., :, None] * colp[..., None, :],
        _keep(br.mean_r, parent) + a[..., None] * rowp,
        (_keep(br.var_r, parent) - b[..., None] * rowp * rowp).clamp(min=0),
        _keep(br.cov_qr, parent) - b[..., None, None] * colp[..., :, None] * rowp[..., None, :],
    )


def _keep(t: Tensor, keep: Tensor) -> Tensor:
    """``t`` (``batch x B x ...``) at branches ``keep`` (``batch x B'``): ``batch x B' x ...``."""
    nb = keep.dim()
    batch = keep.shape[:-1]
    flat = t.expand(*batch, *t.shape[nb - 1 :]).reshape(-1, *t.shape[nb - 1 :])
    kf = keep.reshape(-1, keep.shape[-1])
    rows = torch.arange(flat.shape[0], device=t.device)[:, None]
    return flat[rows, kf].reshape(*batch, keep.shape[-1], *t.shape[nb:])


def _branch_scores(br: _Branches, cand: Tensor) -> Tensor:
    """``sum_s P(s) mean_r I(y_c; y_r | s)`` of the candidates ``cand``, ``batch x n``."""
    w = torch.softmax(br.logp, dim=-1)  # batch x B (renormalised over the kept branches)
    nb = cand.dim()  # branch dimension: nb - 1
    B = br.logp.shape[-1]
    idx = cand[..., None, :].expand(*cand.shape[:-1], B, cand.shape[-1])  # batch x B x n
    mean_c = br.mean_q.gather(-1, idx)  # batch x B x n
    var_c = torch.diagonal(br.cov_q, dim1=-2, dim2=-1).gather(-1, idx).clamp(min=0)
    K = br.mean_r.shape[-1]
    per = max(1, (w.numel()) * K)
    chunk = max(1, _ELEMENTS_PER_CHUNK // per)
    out = []
    for i in range(0, cand.shape[-1], chunk):
        sl = idx[..., i : i + chunk]
        cov = br.cov_qr.gather(-2, sl[..., None].expand(*sl.shape, K))  # batch x B x n x K
        mi = probit_mutual_information(
            mean_c[..., i : i + chunk, None],
            var_c[..., i : i + chunk, None],
            br.mean_r[..., None, :],
            br.var_r[..., None, :],
            cov,
        ).mean(-1)  # batch x B x n
        out.append((w[..., None] * mi).sum(nb - 1))
    return torch.cat(out, -1)


def _exact_one(qm: QuestionMoments, j: Tensor, cand: Tensor) -> Tensor:
    """``mean_r I(y_c; y_r | y_j)`` by the pending quadrature, candidates ``batch x n``."""
    mean_c = qm.mean_q.gather(-1, cand)
    var_c = torch.diagonal(qm.cov_q, dim1=-2, dim2=-1).gather(-1, cand)
    col = _pick(qm.cov_q, j, -1)  # batch x G
    cov_cs = col.gather(-1, cand)[..., None]  # batch x n x 1
    mean_s = _pick(qm.mean_q, j, -1)[..., None]  # batch x 1
    cov_ss = _pick(col, j, -1)[..., None, None]  # batch x 1 x 1
    cov_rs = _pick(qm.cov_qr, j, -2)[..., None]  # batch x K x 1
    K = qm.mean_r.shape[-1]
    cov_cr = qm.cov_qr.gather(-2, cand[..., None].expand(*cand.shape, K))  # batch x n x K
    info = conditional_scores(
        mean_s, cov_ss, mean_c, var_c, cov_cs, qm.mean_r, qm.var_r, cov_rs, cov_cr
    ).information
    if info is None:  # pragma: no cover - references are given
        raise InputDataError("question sets: references are needed")
    return info


def _individual(qm: QuestionMoments) -> Tensor:
    """Each question's own criterion ``mean_r I(y_c; y_r)``, ``batch x G`` (0 where absent)."""
    all_q = torch.arange(qm.questions, device=qm.mean_q.device).expand(*qm.batch_shape, -1)
    s = _branch_scores(_root(qm), all_q)
    return torch.where(qm.mask, s, torch.zeros_like(s))


# --------------------------------------------------------------------------- sets
def greedy_question_set(
    qm: QuestionMoments, q: int, *, exact: bool = True, max_branches: int = MAX_BRANCHES
) -> QuestionSet:
    """The greedy set of ``q`` questions by joint gain (module docstring), per scene.

    Args:
        qm: The moments (:func:`question_moments`).
        q: Questions at most (a scene with fewer gives all of its own).
        exact: The term with one chosen label by the exact quadrature (else ADF branches).
        max_branches: Label combinations kept (the beam beyond it).

    Returns:
        The set, ``batch x q``; ``gains`` are the chain-rule terms.

    Raises:
        InputDataError: For ``q < 1`` or ``max_branches < 1``.
    """
    if q < 1 or max_branches < 1:
        raise InputDataError(f"greedy_question_set: q and max_branches must be >= 1, got {q}")
    G, batch = qm.questions, qm.batch_shape
    q_eff = min(q, G)
    every = q_eff == G  # each scene's set is all its questions: order by individual scores
    first = _individual(qm)  # batch x G
    neg = torch.tensor(-math.inf, dtype=first.dtype, device=first.device)
    if every:
        order = torch.where(qm.mask, first, neg).argsort(-1, descending=True)  # batch x G
    chosen = torch.zeros_like(qm.mask)
    br = _root(qm)
    index, valid, gains = [], [], []
    for t in range(q_eff):
        if every:
            j = order[..., t]
            if t == 0:
                term = _pick(first, j, -1)
            elif t == 1 and exact:
                term = _exact_one(qm, index[0], j[..., None])[..., 0]
            else:
                term = _branch_scores(br, j[..., None])[..., 0]
        else:
            if t == 0:
                scores = first
            elif t == 1 and exact:
                all_q = torch.arange(G, device=first.device).expand(*batch, G)
                scores = _exact_one(qm, index[0], all_q)
            else:
                all_q = torch.arange(G, device=first.device).expand(*batch, G)
                scores = _branch_scores(br, all_q)
            scores = torch.where(qm.mask & ~chosen, scores, neg)
            j = scores.argmax(-1)
            term = _pick(scores, j, -1)
        ok = _pick(qm.mask & ~chosen, j, -1)
        term = torch.where(ok, term.clamp(min=0), torch.zeros_like(term))
        chosen = chosen | (torch.nn.functional.one_hot(j, G).bool() & ok[..., None])
        index.append(j)
        valid.append(ok)
        gains.append(term)
        if t + 1 < q_eff:
            br = _split(br, j, ok, max_branches)
    gain_t = torch.stack(gains, -1)
    return QuestionSet(
        index=torch.stack(index, -1),
        valid=torch.stack(valid, -1),
        gains=gain_t,
        total=gain_t.sum(-1),
    )


def individual_question_set(qm: QuestionMoments, q: int) -> QuestionSet:
    """The ``q`` individually best questions (no conditioning), per scene.

    Returns:
        The set, ``batch x q``; ``gains`` are the questions' own scores, ``total`` their sum
        (how the baseline values a scene).

    Raises:
        InputDataError: For ``q < 1``.
    """
    if q < 1:
        raise InputDataError(f"individual_question_set: q must be >= 1, got {q}")
    first = _individual(qm)
    q_eff = min(q, qm.questions)
    neg = torch.tensor(-math.inf, dtype=first.dtype, device=first.device)
    top = torch.where(qm.mask, first, neg).topk(q_eff, dim=-1)
    valid = qm.mask.gather(-1, top.indices)
    gains = torch.where(valid, top.values, torch.zeros_like(top.values))
    return QuestionSet(index=top.indices, valid=valid, gains=gains, total=gains.sum(-1))


def question_set(
    qm: QuestionMoments,
    q: int,
    choice: Choice = "joint",
    *,
    exact: bool = True,
    max_branches: int = MAX_BRANCHES,
) -> QuestionSet:
    """:func:`greedy_question_set` (``"joint"``) or :func:`individual_question_set`.

    Raises:
        InputDataError: For an unknown ``choice`` or ``q < 1``.
    """
    if choice == "joint":
        return greedy_question_set(qm, q, exact=exact, max_branches=max_branches)
    if choice == "individual":
        return individual_question_set(qm, q)
    raise InputDataError(f"choice must be 'joint' or 'individual', got {choice!r}")


def chain_gains(
    qm: QuestionMoments, order: Tensor, *, exact: bool = True, max_branches: int = MAX_BRANCHES
) -> Tensor:
    """The chain-rule terms of the questions ``order`` (``batch x m``) taken in that order.

    Term ``j`` is ``mean_r I(y_j; y_r | y_<j)`` (module docstring: exact for ``j <= 1`` with
    ``exact``, ADF branches beyond). Every question of ``order`` must exist (``mask``).

    Returns:
        The terms, ``batch x m`` (nats).
    """
    br = _root(qm)
    out = []
    on = torch.ones(order.shape[:-1], dtype=torch.bool, device=order.device)
    for t in range(order.shape[-1]):
        j = order[..., t]
        if t == 1 and exact:
            term = _exact_one(qm, order[..., 0], j[..., None])[..., 0]
        else:
            term = _branch_scores(br, j[..., None])[..., 0]
        out.append(term.clamp(min=0))
        if t + 1 < order.shape[-1]:
            br = _split(br, j, on, max_branches)
    return torch.stack(out, -1)


def joint_gain(
    model: LatentPosterior | Any,
    X_set: Tensor,
    X_ref: Tensor,
    *,
    exact: bool = True,
    max_branches: int = MAX_BRANCHES,
    link: Link | None = None,
) -> Tensor:
    """``mean_r I(y_S; y_r)`` of a set of questions asked together, ``batch`` (nats).

    Args:
        model: The model (see :func:`question_moments`).
        X_set: The set, ``batch x m x d`` (or ``m x d``).
        X_ref: References, ``K x d`` (or ``batch x K x d``).
        exact: See :func:`chain_gains`.
        max_branches: See :func:`chain_gains`.
        link: ``"probit"`` or ``"logistic"`` where the model does not tell.

    Returns:
        The joint gain: exact for ``m <= 2`` (with ``exact``), approximate beyond.
    """
    qm = question_moments(model, X_set, X_ref, link=link)
    order = torch.arange(qm.questions, device=qm.mean_q.device).expand(*qm.batch_shape, -1)
    return chain_gains(qm, order, exact=exact, max_branches=max_branches).sum(-1)
