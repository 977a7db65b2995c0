r"""scikit-activeml query strategies for torchsym's criteria, and a conformant GP classifier.

``pip install torchsym[skactiveml]`` (scikit-activeml 1.0). A scikit-activeml user keeps the
pool loop and the classifier and swaps the query strategy only::

    from skactiveml.utils import MISSING_LABEL
    from torchsym.integrations.skactiveml import GlobalEntropyReduction, GPSymbolSkClassifier

    clf = GPSymbolSkClassifier(classes=[0, 1])
    qs = GlobalEntropyReduction(random_state=0)
    y = np.full(len(X), MISSING_LABEL)
    for _ in range(20):
        idx = qs.query(X, y, clf)
        y[idx] = y_true[idx]

* :class:`GlobalEntropyReduction` scores a candidate ``c`` by the expected reduction of the
  integrated predictive entropy over ``K`` references (Kulick et al., IJCAI 2013, eqs. 2-3),
  in closed form the mean mutual information ``mean_r I(y_c; y_r | D)`` of the probit labels
  of jointly Gaussian latents (:mod:`torchsym.acquisition.entropy`). scikit-activeml has no
  such criterion for GP classifiers: its expected error reduction refits the classifier per
  candidate and label.
* :class:`LocalEntropy` scores by the predictive entropy ``H(y_c | D)`` (eq. 4); on the
  classifier below it equals scikit-activeml's ``UncertaintySampling(method="entropy")``.
* :class:`GPSymbolSkClassifier` wraps :class:`~torchsym.models.gp_classifier.GPSymbolClassifier`
  as a :class:`skactiveml.base.SkactivemlClassifier` (binary).

Both strategies are :class:`skactiveml.base.SingleAnnotatorPoolQueryStrategy` subclasses with
the library's conventions: ``query(X, y, clf, fit_clf=True, sample_weight=None,
candidates=None, batch_size=1, return_utilities=False)``; ``y`` marks unlabelled samples with
``missing_label``; ``candidates`` is ``None`` (the unlabelled samples of ``X``), indices into
``X`` or samples of their own; the utilities are ``batch_size x n_samples`` (NaN where a
sample is no candidate: the labelled ones when ``candidates`` is ``None``) or
``batch_size x n_candidates`` for candidate samples; ties are broken at random by
``random_state``. NumPy in, NumPy out; the scores are computed in float64 torch.

Which classifiers (``clf``): a :class:`GPSymbolSkClassifier`, or scikit-activeml's
``SklearnClassifier(GaussianProcessClassifier(...))`` (binary; its fitted estimator
``estimator_`` is read through :func:`~torchsym.models.adapt.as_latent_posterior`, the logistic link
by the probit approximation of :mod:`torchsym.models.link`). Where nothing can be fitted yet
(no labels; for scikit-learn's classifier also a single labelled class, which it cannot fit and
which ``SklearnClassifier`` answers with the label counts and a warning), the scores are those
of the GP prior of the classifier's kernel. Any other classifier is refused.

Batches (``batch_size > 1``): ``batch_selection="pending"`` (the default of
:class:`LocalEntropy`) picks greedily, pick ``i`` maximising the criterion given the labels of
picks ``0 .. i - 1`` still to come (:mod:`torchsym.acquisition.pending`); row ``i`` of the
utilities is what pick ``i`` was chosen by. For the global criterion each such row costs about
100 times a scoring with one pending point and 800 times with two (``N = K = 300``: 0.06 s,
6 s, 50 s), so its default is ``"max"``: the best ``batch_size`` utilities of one scoring, by
scikit-activeml's ``simple_batch`` (as its uncertainty sampling does).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import torch
from gpytorch.distributions import MultivariateNormal
from skactiveml.base import SingleAnnotatorPoolQueryStrategy, SkactivemlClassifier
from skactiveml.classifier import SklearnClassifier
from skactiveml.utils import (
    MISSING_LABEL,
    check_equal_missing_label,
    check_n_features,
    check_scalar,
    check_type,
    rand_argmax,
    simple_batch,
)
from sklearn.base import clone
from sklearn.gaussian_process import GaussianProcessClassifier
from sklearn.gaussian_process.kernels import RBF, ConstantKernel
from sklearn.utils.validation import check_array, check_is_fitted
from torch import Tensor

from torchsym import acquisition
from torchsym.acquisition.pending import pending_global_entropy_reduction, pending_local_entropy
from torchsym.errors import InputDataError
from torchsym.models import GPSymbolClassifier, LatentPosterior, as_latent_posterior
from torchsym.models.base import check_features
from torchsym.models.link import LOGISTIC_PROBIT_SCALE, Link
from torchsym.models.posterior import joint_posterior

__all__ = [
    "BatchSelection",
    "GPSymbolSkClassifier",
    "GlobalEntropyReduction",
    "KernelPrior",
    "LocalEntropy",
    "Method",
    "classifier_posterior",
]

BatchSelection = Literal["pending", "max"]
"""How ``batch_size > 1`` candidates are chosen: greedily given the earlier picks as pending
points, or the best utilities of one scoring (scikit-activeml's ``simple_batch``)."""

Method = Literal["closed_form", "adf"]
"""How :class:`GlobalEntropyReduction` computes the reduction (see
:class:`torchsym.acquisition.GlobalEntropyReduction`; its brute-force ``"refit"`` is left out:
refitting per candidate and label is what the closed form replaces)."""


# --------------------------------------------------------------------------- the prior
class KernelPrior(torch.nn.Module):
    """The GP prior ``f ~ N(0, k)`` as a probit :class:`~torchsym.models.base.LatentPosterior`.

    What a strategy scores with before a classifier has anything to fit (one classifier,
    unbatched inputs ``N x d``).

    Args:
        kernel: ``(A, B) -> k(A, B)`` for ``A``: ``N x d``, ``B``: ``K x d``, returning
            ``N x K`` (float64) in probit units.
        diag: ``A -> Var f(A)`` (``N``), the kernel's diagonal as the classifier reports it.
        dim: The feature dimension ``d``.
    """

    link: Link = "probit"

    def __init__(
        self,
        kernel: Callable[[Tensor, Tensor], Tensor],
        diag: Callable[[Tensor], Tensor],
        dim: int,
    ) -> None:
        super().__init__()
        self._kernel, self._diag, self.dim = kernel, diag, int(dim)

    @property
    def batch_shape(self) -> torch.Size:
        """``()``: one classifier."""
        return torch.Size(())

    def _check(self, X: Tensor, name: str) -> Tensor:
        check_features(X, name, self.dim)
        if X.dim() != 2:
            raise InputDataError(f"{name} has shape {tuple(X.shape)}; the prior takes N x d")
        return X.to(torch.float64)

    def marginals(self, X: Tensor) -> tuple[Tensor, Tensor]:
        """``(0, k(x, x))`` at each input, each ``N`` (``X``: ``N x d``)."""
        var = self._diag(self._check(X, "X")).to(X)
        return torch.zeros_like(var), var

    def cross_covariance(self, X1: Tensor, X2: Tensor) -> Tensor:
        """``k(X1, X2)``, ``N x K`` (``X1``: ``N x d``, ``X2``: ``K x d``)."""
        return self._kernel(self._check(X1, "X1"), self._check(X2, "X2")).to(X1)

    def posterior(self, X: Tensor) -> MultivariateNormal:
        """The joint prior at ``X`` (``N x d``), event shape ``N``, factorised on demand."""
        return joint_posterior(self, X)


def _rbf(A: Tensor, B: Tensor, lengthscale: Tensor, outputscale: float) -> Tensor:
    """``s2 exp(-|a - b|^2_ls / 2)``, ``N x K``."""
    A, B = A / lengthscale, B / lengthscale
    d2 = (A * A).sum(-1)[:, None] + (B * B).sum(-1)[None, :] - 2.0 * A @ B.T
    return outputscale * torch.exp(-0.5 * d2.clamp(min=0.0))


def _symbol_prior(clf: GPSymbolSkClassifier, dim: int) -> KernelPrior:
    """The prior of :class:`GPSymbolClassifier` with ``clf``'s settings (probit)."""

    def standardize(X: Tensor) -> Tensor:
        if clf.loc is not None:
            X = X - torch.as_tensor(np.asarray(clf.loc, dtype=np.float64))
        if clf.scale is not None:
            X = X / torch.as_tensor(np.asarray(clf.scale, dtype=np.float64))
        return X

    ls = (
        torch.full((), dim**0.5, dtype=torch.float64)  # GPSymbolClassifier's default
        if clf.lengthscale is None
        else torch.as_tensor(np.asarray(clf.lengthscale, dtype=np.float64))
    )
    s2, jitter = float(clf.outputscale), float(clf.jitter)
    return KernelPrior(
        lambda A, B: _rbf(standardize(A), standardize(B), ls, s2),
        lambda A: torch.full(A.shape[:1], s2 + jitter, dtype=torch.float64),
        dim,
    )


def _sklearn_prior(gpc: Any, dim: int) -> KernelPrior:
    """The prior of an unfitted scikit-learn GP classifier, scaled to probit units."""
    # scikit-learn's default kernel when ``kernel=None`` (GaussianProcessClassifier.fit)
    kernel = gpc.kernel
    if kernel is None:
        kernel = ConstantKernel(1.0, constant_value_bounds="fixed") * RBF(
            1.0, length_scale_bounds="fixed"
        )
    s2 = LOGISTIC_PROBIT_SCALE**2  # logistic -> probit: f' = lambda f

    def cov(A: Tensor, B: Tensor) -> Tensor:
        return s2 * torch.as_tensor(kernel(A.numpy(), B.numpy()), dtype=torch.float64)

    def diag(A: Tensor) -> Tensor:
        return s2 * torch.as_tensor(kernel.diag(A.numpy()), dtype=torch.float64)

    return KernelPrior(cov, diag, dim)


# --------------------------------------------------------------------------- the classifier
class GPSymbolSkClassifier(SkactivemlClassifier):
    """:class:`~torchsym.models.gp_classifier.GPSymbolClassifier` as a scikit-activeml classifier.

    A binary probit GP classifier: ``classes_[1]`` is the positive class (label 1 of the GP),
    ``classes_[0]`` the negative one. :meth:`fit` ignores samples whose label is
    ``missing_label``; with no labelled sample it keeps the GP prior (``predict_proba`` is 1/2
    everywhere), as scikit-activeml's classifiers fall back to their prior. The features should
    be standardised (the default lengthscale ``sqrt(d)`` is the typical distance between two
    standardised inputs), or give ``loc`` and ``scale``.

    Args:
        classes: The two class labels; ``None``: taken from the labels seen by :meth:`fit`
            (which must then hold both).
        missing_label: The value of an unlabelled sample's label.
        cost_matrix: ``2 x 2`` costs, ``cost_matrix[i, j]`` of predicting ``classes[j]`` for
            a sample of ``classes[i]`` (only with ``classes``).
        random_state: Breaks ties in :meth:`predict` (``int``, ``RandomState`` or ``None``).
        lengthscale: RBF lengthscale, a number or one per feature (``None``: ``sqrt(d)``).
        outputscale: Prior variance of the latent function.
        learn_hyperparameters: Learn lengthscale and output scale under Gamma priors.
        loc: Offset subtracted from the features before the kernel, shape ``d`` (or ``None``).
        scale: Scale dividing the features before the kernel, shape ``d`` (or ``None``).
        iterations: Optimiser steps per fit.
        lr: Adam learning rate.
        jitter: Added to the diagonal of the kernel matrix.

    Attributes:
        classes_: The two class labels, ``2``.
        model_: The fitted :class:`GPSymbolClassifier`, ``None`` when :meth:`fit` saw no label.
        n_features_in_: ``d``.

    Example:
        >>> import numpy as np
        >>> X = np.array([[0.0], [0.2], [2.0], [2.2], [1.0]])
        >>> y = np.array([1, 1, 0, 0, np.nan])
        >>> clf = GPSymbolSkClassifier(classes=[0, 1], iterations=50).fit(X, y)
        >>> clf.predict_proba(np.array([[0.1], [2.1]])).shape
        (2, 2)
        >>> clf.predict(np.array([[0.1], [2.1]])).tolist()
        [1, 0]
    """

    def __init__(
        self,
        classes: Any = None,
        missing_label: Any = MISSING_LABEL,
        cost_matrix: Any = None,
        random_state: Any = None,
        lengthscale: float | list[float] | None = None,
        outputscale: float = 16.0,
        learn_hyperparameters: bool = False,
        loc: Any = None,
        scale: Any = None,
        iterations: int = 150,
        lr: float = 0.1,
        jitter: float = 1e-6,
    ) -> None:
        super().__init__(
            classes=classes,
            missing_label=missing_label,
            cost_matrix=cost_matrix,
            random_state=random_state,
        )
        self.lengthscale = lengthscale
        self.outputscale = outputscale
        self.learn_hyperparameters = learn_hyperparameters
        self.loc = loc
        self.scale = scale
        self.iterations = iterations
        self.lr = lr
        self.jitter = jitter

    def __sklearn_tags__(self) -> Any:
        """scikit-learn's tags: a binary classifier (no multi-class)."""
        tags = super().__sklearn_tags__()
        tags.classifier_tags.multi_class = False
        return tags

    def fit(self, X: Any, y: Any, sample_weight: Any = None) -> GPSymbolSkClassifier:
        """Fit the GP to the labelled samples of ``(X, y)``.

        Args:
            X: Samples, ``n_samples x n_features``.
            y: Labels, ``n_samples``; ``missing_label`` marks an unlabelled sample.
            sample_weight: ``None``, or ``n_samples`` weights of 0 (leave the sample out) or 1
                (keep it): the variational GP has no weighted likelihood.

        Returns:
            ``self``.

        Raises:
            ValueError: For invalid inputs (scikit-activeml's checks), more or fewer than two
                classes, or weights other than 0 and 1, or all 0 (``InputDataError``).
        """
        X, y, sample_weight = self._validate_data(
            X, y, sample_weight, check_X_dict={"ensure_min_samples": 0, "ensure_min_features": 1}
        )
        if len(self.classes_) != 2:
            raise InputDataError(
                "Only binary classification is supported. GPSymbolSkClassifier needs 2 classes "
                f"(classes=[neg, pos] or labels of both), got {len(self.classes_)} class(es) "
                f"{list(self.classes_)}"
            )
        keep = y != -1  # the label encoder's code of a missing label
        if sample_weight is not None:
            w = np.asarray(sample_weight, dtype=np.float64)
            if not np.isin(w, (0.0, 1.0)).all():
                raise InputDataError(
                    "sample_weight must be 0 (leave out) or 1 (keep) per sample: "
                    "GPSymbolClassifier has no weighted likelihood"
                )
            if len(w) and not w.any():
                raise InputDataError("sample_weight is zero for every sample")
            keep &= w == 1.0
        self.model_: GPSymbolClassifier | None = None
        if keep.any():
            model = GPSymbolClassifier(
                lengthscale=None
                if self.lengthscale is None
                else torch.as_tensor(np.asarray(self.lengthscale, dtype=np.float64)),
                outputscale=self.outputscale,
                learn_hyperparameters=self.learn_hyperparameters,
                loc=None if self.loc is None else torch.as_tensor(np.asarray(self.loc, float)),
                scale=None
                if self.scale is None
                else torch.as_tensor(np.asarray(self.scale, float)),
                iterations=self.iterations,
                lr=self.lr,
                jitter=self.jitter,
            )
            self.model_ = model.fit(_tensor(X[keep]), torch.as_tensor(y[keep], dtype=torch.float64))
        return self

    def latent_posterior(self) -> LatentPosterior:
        """The probit latent posterior (``model_``, or the GP prior when nothing was labelled).

        Raises:
            sklearn.exceptions.NotFittedError: Before :meth:`fit`.
        """
        check_is_fitted(self, "classes_")
        if self.model_ is not None:
            return self.model_
        if self.n_features_in_ is None:
            raise InputDataError("GPSymbolSkClassifier was fitted on no samples: no feature count")
        return _symbol_prior(self, self.n_features_in_)

    def predict_proba(self, X: Any) -> np.ndarray:
        """Class probabilities ``[1 - p, p]`` with ``p = Phi(mu / sqrt(1 + s2))``.

        Args:
            X: Samples, ``n_samples x n_features``.

        Returns:
            ``n_samples x 2``, columns ordered as ``classes_``.
        """
        check_is_fitted(self, "classes_")
        X = check_array(X)
        check_n_features(self, X, reset=False)
        mean, var = self.latent_posterior().marginals(_tensor(X))
        p = torch.special.ndtr(mean / torch.sqrt(1.0 + var)).numpy()
        return np.column_stack([1.0 - p, p])


def _tensor(X: np.ndarray) -> Tensor:
    """``X`` as a float64 tensor (``N x d``)."""
    return torch.as_tensor(np.asarray(X, dtype=np.float64))


# --------------------------------------------------------------------------- the adapter
def classifier_posterior(clf: Any) -> LatentPosterior:
    """The probit latent posterior a strategy scores a fitted classifier with.

    Args:
        clf: A fitted :class:`GPSymbolSkClassifier`, or a fitted scikit-activeml
            ``SklearnClassifier`` wrapping a binary ``GaussianProcessClassifier``.

    Returns:
        Its latent posterior in probit units; the GP prior where the classifier holds no fit.

    Raises:
        InputDataError: For any other classifier (a ``ValueError``).
        sklearn.exceptions.NotFittedError: For a classifier that was never fitted.
    """
    if isinstance(clf, GPSymbolSkClassifier):
        return clf.latent_posterior()
    if isinstance(clf, SklearnClassifier) and isinstance(clf.estimator, GaussianProcessClassifier):
        check_is_fitted(clf)
        if getattr(clf, "is_fitted_", False):
            return as_latent_posterior(clf.estimator_)
        if clf.n_features_in_ is None:
            raise InputDataError("SklearnClassifier was fitted on no samples: no feature count")
        return _sklearn_prior(clf.estimator, clf.n_features_in_)
    inner = getattr(clf, "estimator", None)
    what = type(clf).__name__ + (f"({type(inner).__name__})" if inner is not None else "")
    raise InputDataError(
        f"clf is a {what}; torchsym's strategies take a GPSymbolSkClassifier or a "
        "SklearnClassifier(GaussianProcessClassifier(...))"
    )


class _LatentQueryStrategy(SingleAnnotatorPoolQueryStrategy):
    """What both strategies share: the checks, the fit, the scoring door and the batch."""

    def _scorer(
        self, model: LatentPosterior, X: np.ndarray
    ) -> Callable[[Tensor, Tensor | None], Tensor]:
        """``(X_cand, X_pending) -> utilities`` for one query (references drawn once)."""
        raise NotImplementedError  # pragma: no cover - both subclasses implement it

    def _check_params(self) -> None:
        """Check the parameters of ``__init__`` (scikit-learn checks them at use, not there)."""

    def query(
        self,
        X: Any,
        y: Any,
        clf: Any,
        fit_clf: bool = True,
        sample_weight: Any = None,
        candidates: Any = None,
        batch_size: int = 1,
        return_utilities: bool = False,
    ) -> Any:
        """Determine for which candidate samples labels are to be queried.

        Args:
            X: Training samples, labelled and unlabelled, ``n_samples x n_features``.
            y: Their labels, ``n_samples`` (``missing_label`` where unlabelled).
            clf: A :class:`GPSymbolSkClassifier`, or a scikit-activeml ``SklearnClassifier``
                wrapping a binary ``GaussianProcessClassifier``.
            fit_clf: Fit (a clone of) ``clf`` on ``X``, ``y`` and ``sample_weight`` first;
                ``False``: ``clf`` is fitted already.
            sample_weight: Weights of the samples in ``X``, passed to ``clf.fit``.
            candidates: ``None`` (the unlabelled samples of ``X``), ``n_candidates`` indices
                into ``X``, or ``n_candidates x n_features`` samples of their own.
            batch_size: Samples to choose.
            return_utilities: Also return the utilities.

        Returns:
            ``query_indices`` (``batch_size``; into ``X``, or into ``candidates`` when it holds
            samples), and with ``return_utilities`` the ``utilities`` (``batch_size x
            n_samples``, NaN where a sample is no candidate, or ``batch_size x n_candidates``
            for candidate samples), in nats.

        Raises:
            TypeError: If ``clf`` is no ``SkactivemlClassifier`` or ``fit_clf`` no ``bool``
                (scikit-activeml's checks).
            ValueError: For inputs scikit-activeml refuses, or a classifier or parameter
                torchsym refuses (``InputDataError``).
        """
        X, y, candidates, batch_size, return_utilities = self._validate_data(
            X, y, candidates, batch_size, return_utilities, reset=True
        )
        if X.ndim != 2:
            raise InputDataError(f"X must be n_samples x n_features, got shape {X.shape}")
        X_cand, mapping = self._transform_candidates(candidates, X, y)
        check_type(clf, "clf", SkactivemlClassifier)
        check_equal_missing_label(clf.missing_label, self.missing_label_)
        check_type(fit_clf, "fit_clf", bool)
        self._check_params()
        if self.batch_selection not in ("pending", "max"):
            raise InputDataError(
                f"batch_selection must be 'pending' or 'max', got {self.batch_selection!r}"
            )
        if fit_clf:
            if sample_weight is None:
                clf = clone(clf).fit(X, y)
            else:
                clf = clone(clf).fit(X, y, sample_weight)
        model = classifier_posterior(clf)
        n_out = len(X) if mapping is not None else len(X_cand)
        if batch_size <= 1 or not len(X_cand) or self.batch_selection == "max":
            utilities = np.full(n_out, np.nan)
            if len(X_cand):
                with torch.no_grad():
                    utilities[_slots(mapping, len(X_cand))] = self._scorer(model, X)(
                        _tensor(X_cand), None
                    ).numpy()
            return simple_batch(
                utilities,
                self.random_state_,
                batch_size=batch_size,
                return_utilities=return_utilities,
            )
        return self._greedy(model, X, X_cand, mapping, n_out, batch_size, return_utilities)

    def _greedy(
        self,
        model: LatentPosterior,
        X: np.ndarray,
        X_cand: np.ndarray,
        mapping: np.ndarray | None,
        n_out: int,
        batch_size: int,
        return_utilities: bool,
    ) -> Any:
        """Pick ``batch_size`` candidates in turn, each given the earlier ones as pending."""
        score = self._scorer(model, X)
        Xc = _tensor(X_cand)
        slots = _slots(mapping, len(X_cand))
        picks: list[int] = []  # positions in X_cand
        rows, chosen = np.full((batch_size, n_out), np.nan), np.empty(batch_size, dtype=int)
        for i in range(batch_size):
            with torch.no_grad():
                rows[i, slots] = score(Xc, Xc[picks] if picks else None).numpy()
            rows[i, slots[picks]] = np.nan
            chosen[i] = rand_argmax(rows[i], random_state=self.random_state_)[0]
            picks.append(int(np.flatnonzero(slots == chosen[i])[0]))
        return (chosen, rows) if return_utilities else chosen


def _slots(mapping: np.ndarray | None, n_cand: int) -> np.ndarray:
    """Where the candidates' utilities go: their indices in ``X``, or ``0 .. n_cand - 1``."""
    return np.arange(n_cand) if mapping is None else np.asarray(mapping)


class GlobalEntropyReduction(_LatentQueryStrategy):
    """Expected reduction of the integrated predictive entropy (torchsym's global criterion).

    ``utility(c) = mean_r I(y_c; y_r | D)`` over ``K`` references, in closed form
    (:class:`torchsym.acquisition.GlobalEntropyReduction` on the classifier's latent
    posterior), in nats.

    Args:
        reference_X: References, ``K x n_features``; ``None``: the samples of ``X`` given to
            :meth:`query` (labelled and unlabelled: the pool stands for the input
            distribution), or, when there are more than ``n_references`` of them, a
            subsample of ``n_references`` drawn without replacement by ``random_state``
            anew at each query.
        n_references: The most references taken from ``X`` (``None``: all of ``X``); unused
            with ``reference_X``.
        method: ``"closed_form"`` (exact Bayesian update of the Gaussian posterior) or
            ``"adf"`` (one assumed-density update per label).
        chunk_size: Candidates scored at once (memory; results do not depend on it);
            ``None``: automatic.
        batch_selection: ``"max"`` (default: the best utilities of one scoring, as
            scikit-activeml's own strategies batch) or ``"pending"`` (each pick of a batch given
            the earlier ones as pending points: exact and diverse, but about 100 times a
            scoring with one pending point and 800 times with two; see the module docstring).
        missing_label: The value of an unlabelled sample's label.
        random_state: Breaks ties and draws the reference subsample (``int``,
            ``RandomState`` or ``None``).
    """

    def __init__(
        self,
        reference_X: Any = None,
        n_references: int | None = 1000,
        method: Method = "closed_form",
        chunk_size: int | None = None,
        batch_selection: BatchSelection = "max",
        missing_label: Any = MISSING_LABEL,
        random_state: Any = None,
    ) -> None:
        super().__init__(missing_label=missing_label, random_state=random_state)
        self.reference_X = reference_X
        self.n_references = n_references
        self.method = method
        self.chunk_size = chunk_size
        self.batch_selection = batch_selection

    def _check_params(self) -> None:
        if self.method not in ("closed_form", "adf"):
            raise InputDataError(f"method must be 'closed_form' or 'adf', got {self.method!r}")
        if self.method == "adf" and self.batch_selection == "pending":
            raise InputDataError(
                "method='adf' with batch_selection='pending': the pending rows are exact "
                "(closed form); use method='closed_form' or batch_selection='max'"
            )
        if self.n_references is not None:
            check_scalar(self.n_references, "n_references", int, min_val=1)
        if self.chunk_size is not None:
            check_scalar(self.chunk_size, "chunk_size", int, min_val=1)

    def references(self, X: np.ndarray) -> np.ndarray:
        """The references of a query on ``X`` (``n_samples x n_features``), ``K x n_features``.

        Draws from ``random_state_`` when it subsamples ``X`` (call after ``_validate_data``).
        """
        if self.reference_X is not None:
            R = check_array(self.reference_X)
            check_n_features(self, R, reset=False)
            return R
        if self.n_references is None or len(X) <= self.n_references:
            return X
        idx = self.random_state_.choice(len(X), self.n_references, replace=False)
        return X[np.sort(idx)]

    def _scorer(
        self, model: LatentPosterior, X: np.ndarray
    ) -> Callable[[Tensor, Tensor | None], Tensor]:
        X_ref = _tensor(self.references(X))
        crit = acquisition.GlobalEntropyReduction(model, X_ref, self.method, self.chunk_size)

        def score(X_cand: Tensor, X_pending: Tensor | None) -> Tensor:
            if X_pending is None:
                return crit(X_cand)
            return pending_global_entropy_reduction(model, X_cand, X_ref, X_pending)

        return score


class LocalEntropy(_LatentQueryStrategy):
    """Predictive entropy ``H(y_c | D)`` in nats (torchsym's local criterion).

    :class:`torchsym.acquisition.LocalEntropy` on the classifier's latent posterior; on a
    :class:`GPSymbolSkClassifier` the same utilities as scikit-activeml's
    ``UncertaintySampling(method="entropy")``.

    Args:
        batch_selection: ``"pending"`` (each pick of a batch given the earlier ones as pending
            points) or ``"max"`` (the best utilities of one scoring); see the module docstring.
        missing_label: The value of an unlabelled sample's label.
        random_state: Breaks ties (``int``, ``RandomState`` or ``None``).
    """

    def __init__(
        self,
        batch_selection: BatchSelection = "pending",
        missing_label: Any = MISSING_LABEL,
        random_state: Any = None,
    ) -> None:
        super().__init__(missing_label=missing_label, random_state=random_state)
        self.batch_selection = batch_selection

    def _scorer(
        self, model: LatentPosterior, X: np.ndarray
    ) -> Callable[[Tensor, Tensor | None], Tensor]:
        crit = acquisition.LocalEntropy(model)

        def score(X_cand: Tensor, X_pending: Tensor | None) -> Tensor:
            if X_pending is None:
                return crit(X_cand)
            return pending_local_entropy(model, X_cand, X_pending)

        return score
