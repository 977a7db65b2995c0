r"""BoTorch acquisition functions on torchsym's criteria, and our classifier as a BoTorch ``Model``.

The optional extra ``torchsym[botorch]`` (botorch 0.18). BoTorch's information criteria are
for regression; these are the exact information criteria of *GP classification* (probit
labels of a Gaussian latent), in BoTorch's dialect:

* :class:`qGlobalEntropyReduction` (``model, X_ref, X_pending``): the expected reduction of the
  integrated predictive entropy over the ``K`` references ``X_ref`` (Kulick et al., IJCAI 2013,
  eqs. 2-3), ``mean_r I(y_1..y_q; y_r | y_pending)``;
* :class:`qLocalEntropy` (``model, X_pending``): the joint predictive entropy
  ``H(y_1..y_q | y_pending)`` (eq. 4 for ``q = 1``);
* :class:`TorchsymModel`: a :class:`~botorch.models.model.Model` around our
  :class:`~torchsym.models.gp_classifier.GPSymbolClassifier` (or anything
  :func:`~torchsym.models.adapt.as_latent_posterior` accepts), so that BoTorch code can use it:
  ``posterior(X)`` is a :class:`~botorch.posteriors.gpytorch.GPyTorchPosterior` over the latent.

Shapes. ``forward(X)``: ``X`` is ``b x q x d`` (``q x d`` is one t-batch, BoTorch's
:func:`~botorch.utils.transforms.t_batch_mode_transform`), the value is ``b``. A q-batch is
valued jointly by the chain rule, ``sum_j I(y_j; y_r | y_pending, y_<j)``, and pending points
(``X_pending``, ``m x d``, or :meth:`~botorch.acquisition.AcquisitionFunction.set_X_pending`
as BoTorch's own acquisition functions take them) enter as points whose labels are still to
come, through the exact update of :mod:`torchsym.acquisition.pending`. So BoTorch's sequential
greedy ``optimize_acqf_discrete(acq, q=3, choices=pool)`` (each pick is set pending for the
next) picks three points whose summed values are the joint value of the three. Values are
nats. ``q = 1`` without pending points is the closed form of
:class:`~torchsym.acquisition.GlobalEntropyReduction` / :class:`~torchsym.acquisition.LocalEntropy`
exactly.

Models. Any BoTorch ``Model`` whose posterior is a Gaussian over the latent ``f`` (e.g.
``SingleTaskVariationalGP(train_X, train_Y, likelihood=BernoulliLikelihood())``; the link is
read from ``model.likelihood``, else pass ``link=``), our classifier wrapped in
:class:`TorchsymModel` (a model of another kind is wrapped for you). The criteria are
gradient-free (the posterior is read under ``torch.no_grad``): optimise them over a discrete
set, with ``optimize_acqf_discrete``.

Errors follow BoTorch where BoTorch has a kind (:class:`InputShapeError` is both our
:class:`~torchsym.errors.InputDataError` and BoTorch's ``BotorchTensorDimensionError``;
``UnsupportedError`` for what BoTorch calls unsupported), ours otherwise
(:class:`~torchsym.errors.UnknownLinkError` for a model whose link cannot be told).

Example:
    >>> import torch
    >>> from botorch.optim import optimize_acqf_discrete
    >>> from torchsym.testing import index_inputs, random_indexed_gaussian
    >>> model = TorchsymModel(random_indexed_gaussian(30))  # a known Gaussian over 30 points
    >>> acq = qGlobalEntropyReduction(model, X_ref=index_inputs(20, 30))
    >>> X, value = optimize_acqf_discrete(acq, q=2, choices=index_inputs(0, 20))
    >>> X.shape, value.shape
    (torch.Size([2, 1]), torch.Size([2]))
"""

from __future__ import annotations

from typing import Any

import torch
from botorch.acquisition import AcquisitionFunction
from botorch.exceptions import BotorchTensorDimensionError, UnsupportedError
from botorch.models.model import Model
from botorch.posteriors.gpytorch import GPyTorchPosterior
from botorch.utils.transforms import t_batch_mode_transform
from gpytorch.likelihoods import BernoulliLikelihood
from torch import Tensor

from torchsym.acquisition.base import check_inputs
from torchsym.acquisition.entropy import GlobalEntropyReduction, LocalEntropy
from torchsym.acquisition.pending import (
    QMC_SAMPLES,
    QMC_SEED,
    conditional_scores,
    pending_scores,
)
from torchsym.errors import InputDataError
from torchsym.models.adapt import as_latent_posterior
from torchsym.models.base import (
    LatentPosterior,
    cross_covariance_fn,
    joint_moments,
    model_batch_shape,
    model_dim,
    reveals_unbatched,
)
from torchsym.models.botorch import is_botorch_model
from torchsym.models.link import Link
from torchsym.models.noise import is_noiseless, model_label_noise
from torchsym.models.posterior import joint_posterior

__all__ = [
    "InputShapeError",
    "TorchsymModel",
    "qGlobalEntropyReduction",
    "qLocalEntropy",
]

_PROBIT: Link = "probit"
"""``self.latent`` is in probit units already (an adapter that cannot tell its link says so)."""
_T_BATCH_CHUNK = 256
"""q-batches (``q > 1``) valued together: bounds the ``b x (m + q) x K`` moments in memory."""


class InputShapeError(InputDataError, BotorchTensorDimensionError):
    """Inputs of the wrong rank or width: a torchsym ``InputDataError`` and BoTorch's kind."""


def _checked(X: Tensor, name: str, d: int | None, what: str = "pool") -> Tensor:
    try:
        return check_inputs(X, name, d, what)
    except InputDataError as e:
        raise InputShapeError(str(e)) from None


class TorchsymModel(Model):
    """Our classifier (or any latent posterior torchsym reads) as a BoTorch ``Model``.

    ``posterior(X)`` (``X``: ``batch x q x d``) is a
    :class:`~botorch.posteriors.gpytorch.GPyTorchPosterior` over the latent ``f`` in probit
    units (``P(y = 1 | f) = Phi(f)``; a logistic model's latent is scaled by the probit
    approximation, :mod:`torchsym.models.link`), mean ``batch x q x 1``. The model also is a
    :class:`~torchsym.models.base.LatentPosterior` (``marginals``, ``cross_covariance``), so
    torchsym's criteria read it without a detour through dense joint covariances.

    Args:
        model: A :class:`~torchsym.models.gp_classifier.GPSymbolClassifier` or anything
            :func:`~torchsym.models.adapt.as_latent_posterior` accepts.
        link: ``"probit"`` or ``"logistic"`` where the model does not tell.

    Raises:
        UnknownLinkError: If the link cannot be told (a ``ValueError``).

    Example:
        >>> from torchsym.testing import index_inputs, random_indexed_gaussian
        >>> post = TorchsymModel(random_indexed_gaussian(5)).posterior(index_inputs(0, 3))
        >>> post.mean.shape
        torch.Size([3, 1])
    """

    link: Link = "probit"
    """Always probit: the wrapped posterior is in probit units."""

    def __init__(self, model: LatentPosterior | Any, *, link: Link | None = None) -> None:
        super().__init__()
        self.latent = as_latent_posterior(model, link)
        self.likelihood = BernoulliLikelihood()  # what BoTorch code reads: probit labels

    @property
    def label_noise(self) -> float | Tensor:
        """The wrapped model's flip rate (:func:`~torchsym.models.noise.model_label_noise`)."""
        return model_label_noise(self.latent)

    @property
    def num_outputs(self) -> int:
        """One output: the latent of one binary label."""
        return 1

    @property
    def batch_shape(self) -> torch.Size:
        """The wrapped model's batch shape (``()`` for one classifier, ``(R,)`` for ``R``)."""
        return model_batch_shape(self.latent)

    @property
    def dim(self) -> int | None:
        """The feature dimension ``d``, where the wrapped model reveals it."""
        return model_dim(self.latent)

    def marginals(self, X: Tensor) -> tuple[Tensor, Tensor]:
        """Latent mean and variance, each ``batch x N`` (``X``: ``batch x N x d``)."""
        return self.latent.marginals(X)

    def cross_covariance(self, X1: Tensor, X2: Tensor) -> Tensor:
        """``Cov[f(X1), f(X2)]``, ``batch x N x K``."""
        return self.latent.cross_covariance(X1, X2)

    def cross_covariance_with(self, X2: Tensor) -> Any:
        """``X1 -> Cov[f(X1), f(X2)]`` with the ``X2`` side done once (``batch x N x K``)."""
        return cross_covariance_fn(self.latent, X2)

    def posterior(
        self,
        X: Tensor,
        output_indices: list[int] | None = None,
        observation_noise: bool | Tensor = False,
        posterior_transform: Any = None,
        **kwargs: Any,
    ) -> Any:
        """The latent posterior at ``X``, BoTorch's ``GPyTorchPosterior``.

        Args:
            X: ``batch x q x d`` (or ``q x d``).
            output_indices: ``None`` or ``[0]`` (one output).
            observation_noise: Must be ``False``: the labels are binary, with no Gaussian
                observation noise to add.
            posterior_transform: Applied to the posterior if given.
            **kwargs: Ignored (BoTorch passes model-specific options).

        Returns:
            A ``GPyTorchPosterior``: mean ``batch x q x 1``, covariance ``batch x q x q``.

        Raises:
            UnsupportedError: For ``observation_noise`` or another output index.
            InputShapeError: For ``X`` of the wrong rank or width.
        """
        if output_indices not in (None, [0]):
            raise UnsupportedError(f"TorchsymModel has one output; output_indices={output_indices}")
        if observation_noise is not False:
            raise UnsupportedError(
                "TorchsymModel: observation_noise is not supported (binary labels have no "
                "Gaussian noise; the posterior is over the latent f)"
            )
        X = _checked(X, "X", self.dim, "set of inputs")
        latent = self.latent
        mvn = latent.posterior(X) if hasattr(latent, "posterior") else joint_posterior(latent, X)
        post = GPyTorchPosterior(mvn)
        return post if posterior_transform is None else posterior_transform(post)

    def condition_on_observations(self, X: Tensor, Y: Tensor, **kwargs: Any) -> Model:
        """Not supported: refit the classifier on the new labels (``clf.fit``) instead.

        Raises:
            UnsupportedError: Always.
        """
        raise UnsupportedError(
            "TorchsymModel cannot condition on observations: refit the classifier on the new "
            "labels and wrap it again"
        )


class _PendingMixin:
    """``X_pending`` handling and the chain rule shared by the two acquisition functions."""

    latent: LatentPosterior
    X_pending: Tensor | None
    qmc_samples: int
    seed: int

    def _setup(self, model: Any, link: Link | None, qmc_samples: int, seed: int) -> None:
        """BoTorch's ``__init__`` with a BoTorch model (ours wrapped) and the latent door."""
        if not is_botorch_model(model):
            model = TorchsymModel(model, link=link)
        AcquisitionFunction.__init__(self, model)  # type: ignore[arg-type]
        self.latent = as_latent_posterior(model, None if isinstance(model, TorchsymModel) else link)
        if not is_noiseless(model_label_noise(self.latent)):
            raise UnsupportedError(
                f"{type(self).__name__}: the model has label noise, and the joint gain of "
                "flipped answers over a q-batch is not implemented; use the model's own "
                "criteria (torchsym.acquisition), which take it into account"
            )
        self.qmc_samples, self.seed = qmc_samples, seed

    def set_X_pending(self, X_pending: Tensor | None = None) -> None:  # noqa: N802
        """Points whose labels are still to come (``m x d``; ``None`` clears them).

        Args:
            X_pending: ``m x d`` (or ``batch x m x d``), or ``None``.

        Raises:
            InputShapeError: For the wrong rank or width.
        """
        if X_pending is not None and X_pending.shape[-2:-1] != (0,):
            X_pending = _checked(X_pending, "X_pending", model_dim(self.latent), "pending set")
        elif X_pending is not None:
            X_pending = None
        AcquisitionFunction.set_X_pending(self, X_pending)  # type: ignore[arg-type]

    def _check_q_batch(self, X: Tensor) -> Tensor:
        if X.requires_grad and torch.is_grad_enabled():
            raise UnsupportedError(
                f"{type(self).__name__} is gradient-free: optimise it with "
                "optimize_acqf_discrete over a set of choices, not optimize_acqf"
            )
        return _checked(X, "X", model_dim(self.latent), "q-batch")

    def _joint(self, X: Tensor, X_ref: Tensor | None) -> Tensor:
        """``sum_j`` of the chain-rule terms for ``b x q x d`` (``b`` already flat or batched)."""
        latent, Xp = self.latent, self.X_pending
        batch = X.shape[:-2]
        if Xp is not None:
            Xp = Xp.to(X).expand(*batch, *Xp.shape[-2:])
            A = torch.cat([Xp, X], dim=-2)  # b x (m + q) x d: pending, then the q-batch
        else:
            A = X
        m0 = A.shape[-2] - X.shape[-2]
        mean_a, cov_aa = joint_moments(latent, A)  # b x (m + q), b x (m + q) x (m + q)
        var_a = cov_aa.diagonal(dim1=-2, dim2=-1)  # the marginal variances
        if X_ref is not None:
            mean_r, var_r = latent.marginals(X_ref)  # K (or batch x K)
            cov_ar = cross_covariance_fn(latent, X_ref)(A)  # b x (m + q) x K
        total = mean_a.new_zeros(mean_a.shape[:-1])
        for j in range(X.shape[-2]):
            i = m0 + j  # the candidate; 0..i-1 are pending for it
            args = (
                mean_a[..., :i],
                cov_aa[..., :i, :i],
                mean_a[..., i : i + 1],
                var_a[..., i : i + 1],
                cov_aa[..., i : i + 1, :i],
            )
            if X_ref is None:
                s = conditional_scores(*args, qmc_samples=self.qmc_samples, seed=self.seed)
                total = total + s.entropy[..., 0]
            else:
                s = conditional_scores(
                    *args,
                    mean_r,
                    var_r,
                    cov_ar[..., :i, :].mT,
                    cov_ar[..., i : i + 1, :],
                    qmc_samples=self.qmc_samples,
                    seed=self.seed,
                )
                total = total + s.information[..., 0]  # type: ignore[index]
        return total

    def _value(self, X: Tensor, X_ref: Tensor | None, closed: torch.nn.Module) -> Tensor:
        latent, Xp = self.latent, self.X_pending
        unbatched = reveals_unbatched(latent)
        flat_ok = unbatched and (X_ref is None or X_ref.dim() == 2)
        if X.shape[-2] == 1 and flat_ok and (Xp is None or Xp.dim() == 2):
            pool = X.reshape(-1, X.shape[-1])  # q = 1: the t-batches are one pool
            if Xp is None:
                return closed(pool).reshape(X.shape[:-2])
            s = pending_scores(
                latent, pool, X_ref, Xp, link=_PROBIT, qmc_samples=self.qmc_samples, seed=self.seed
            )
            out = s.entropy if X_ref is None else s.information
            return out.reshape(X.shape[:-2])  # type: ignore[union-attr]
        if not flat_ok or (Xp is not None and Xp.dim() > 2):
            return self._joint(X, X_ref)
        flat = X.reshape(-1, *X.shape[-2:])
        parts = [self._joint(c, X_ref) for c in flat.split(_T_BATCH_CHUNK)]
        return torch.cat(parts).reshape(X.shape[:-2])


class qGlobalEntropyReduction(_PendingMixin, AcquisitionFunction):  # noqa: N801 - BoTorch's q
    r"""The global criterion as a BoTorch acquisition function, ``b x q x d -> b`` (nats).

    ``value(X) = mean_r I(y_1, ..., y_q; y_r | D, y_pending)``: the expected reduction of the
    predictive entropy averaged over the references, for the q points' labels read together
    and after the pending points' labels (chain rule, module docstring).

    Args:
        model: A BoTorch ``Model`` with a Gaussian latent posterior (e.g.
            ``SingleTaskVariationalGP`` with a ``BernoulliLikelihood``), a
            :class:`TorchsymModel`, or anything :class:`TorchsymModel` takes (wrapped).
        X_ref: References, ``K x d``.
        X_pending: Pending points, ``m x d`` (``None``: none).
        link: ``"probit"`` or ``"logistic"`` where the model does not tell.
        qmc_samples: Sobol points over the pending latents when ``m + q - 1 >= 2``.
        seed: The Sobol sequence's scrambling seed.

    Raises:
        InputShapeError: For ``X_ref`` / ``X_pending`` of the wrong rank or width.
        UnknownLinkError: If the model's link cannot be told.

    Example:
        >>> from torchsym.testing import index_inputs, random_indexed_gaussian
        >>> acq = qGlobalEntropyReduction(random_indexed_gaussian(12), index_inputs(6, 12))
        >>> acq(index_inputs(0, 6).reshape(3, 2, 1)).shape  # three q-batches of two
        torch.Size([3])
    """

    def __init__(
        self,
        model: Model | Any,
        X_ref: Tensor,
        X_pending: Tensor | None = None,
        *,
        link: Link | None = None,
        qmc_samples: int = QMC_SAMPLES,
        seed: int = QMC_SEED,
    ) -> None:
        self._setup(model, link, qmc_samples, seed)
        X_ref = _checked(X_ref, "X_ref", model_dim(self.latent), "reference set")
        self.register_buffer("X_ref", X_ref)
        self._closed = GlobalEntropyReduction(self.latent, X_ref, link=_PROBIT)
        self.set_X_pending(X_pending)

    @t_batch_mode_transform()
    def forward(self, X: Tensor) -> Tensor:
        """The joint value of each q-batch.

        Args:
            X: ``b x q x d`` (or ``q x d``).

        Returns:
            ``b`` values (nats).
        """
        X = self._check_q_batch(X)
        self._closed.reference_X = self.X_ref
        return self._value(X, self.X_ref, self._closed)


class qLocalEntropy(_PendingMixin, AcquisitionFunction):  # noqa: N801 - BoTorch's q
    r"""The local criterion as a BoTorch acquisition function, ``b x q x d -> b`` (nats).

    ``value(X) = H(y_1, ..., y_q | D, y_pending) = sum_j H(y_j | D, y_pending, y_<j)``: the joint
    predictive entropy of the q labels after the pending ones; ``q = 1`` with no pending point
    is :class:`~torchsym.acquisition.LocalEntropy` (uncertainty sampling).

    Args:
        model: As for :class:`qGlobalEntropyReduction`.
        X_pending: Pending points, ``m x d`` (``None``: none).
        link: ``"probit"`` or ``"logistic"`` where the model does not tell.
        qmc_samples: Sobol points over the pending latents when ``m + q - 1 >= 2``.
        seed: The Sobol sequence's scrambling seed.

    Raises:
        InputShapeError: For ``X_pending`` of the wrong rank or width.
        UnknownLinkError: If the model's link cannot be told.
    """

    def __init__(
        self,
        model: Model | Any,
        X_pending: Tensor | None = None,
        *,
        link: Link | None = None,
        qmc_samples: int = QMC_SAMPLES,
        seed: int = QMC_SEED,
    ) -> None:
        self._setup(model, link, qmc_samples, seed)
        self._closed = LocalEntropy(self.latent, link=_PROBIT)
        self.set_X_pending(X_pending)

    @t_batch_mode_transform()
    def forward(self, X: Tensor) -> Tensor:
        """The joint entropy of each q-batch.

        Args:
            X: ``b x q x d`` (or ``q x d``).

        Returns:
            ``b`` entropies (nats).
        """
        X = self._check_q_batch(X)
        return self._value(X, None, self._closed)
