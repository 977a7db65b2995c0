r"""scikit-learn's ``GaussianProcessClassifier`` as a latent posterior (Laplace, logistic).

A fitted binary :class:`~sklearn.gaussian_process.GaussianProcessClassifier` holds the Laplace
approximation of the posterior over its latent ``f`` (Rasmussen and Williams 2006, Alg. 3.2):
with the training inputs ``X_t``, ``pi = sigmoid(f_hat)``, ``W = diag(pi (1 - pi))`` and
``L = chol(I + W^1/2 K W^1/2)``,

.. math::

    E[f_*] = k_*^T (y - \pi), \qquad
    \mathrm{Cov}[f_1, f_2] = k(X_1, X_2) - v_1^T v_2, \quad v = L^{-1} W^{1/2} k(X_t, X).

The link is the logistic one (``P(y = 1 | f) = sigmoid(f)``), which the criteria score through
the probit approximation (:mod:`torchsym.models.link`).

What is read, and from where:

* the marginals: the public ``GaussianProcessClassifier.latent_mean_and_variance(X)``
  (scikit-learn >= 1.7) and the fitted kernel ``kernel_`` (public);
* the cross-covariance, which scikit-learn has no public method for: the binary estimator
  ``base_estimator_`` (public attribute) and its *private* fitted attributes ``X_train_``,
  ``W_sr_`` (``W^1/2``) and ``L_``, the same ones ``latent_mean_and_variance`` uses. They are
  checked at the door, so that a scikit-learn release that renames them fails with a message
  that says which attribute is missing, not with a wrong number.

scikit-learn computes in NumPy float64; the adapter converts at the door and returns tensors of
the dtype and on the device of the inputs. Nothing here imports scikit-learn.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from gpytorch.distributions import MultivariateNormal
from torch import Tensor

from torchsym.errors import InputDataError, NotFittedError
from torchsym.models.base import check_features
from torchsym.models.link import Link
from torchsym.models.posterior import posterior_mvn

__all__ = ["SklearnGPCPosterior", "is_sklearn_gpc"]

_PRIVATE = ("X_train_", "W_sr_", "L_")


def is_sklearn_gpc(model: object) -> bool:
    """Whether ``model`` is a scikit-learn ``GaussianProcessClassifier`` (by class, no import)."""
    return any(
        c.__name__ == "GaussianProcessClassifier" and c.__module__.startswith("sklearn.")
        for c in type(model).__mro__
    )


class SklearnGPCPosterior(torch.nn.Module):
    """The Laplace posterior of a fitted binary scikit-learn ``GaussianProcessClassifier``.

    Args:
        gpc: The fitted classifier (two classes; ``y = 1`` is its second class,
            ``classes_[1]``).

    Raises:
        NotFittedError: If ``gpc`` is not fitted (a ``RuntimeError``).
        InputDataError: If it has more than two classes, or lacks one of the attributes read
            (a ``ValueError``).

    Example:
        >>> import numpy as np
        >>> from sklearn.gaussian_process import GaussianProcessClassifier
        >>> X = np.array([[0.0], [1.0], [2.0], [3.0]])
        >>> gpc = GaussianProcessClassifier(random_state=0).fit(X, [0, 0, 1, 1])
        >>> post = SklearnGPCPosterior(gpc)
        >>> post.cross_covariance(torch.zeros(3, 1), torch.ones(2, 1)).shape
        torch.Size([3, 2])
    """

    link: Link = "logistic"

    def __init__(self, gpc: Any) -> None:
        super().__init__()
        name = type(gpc).__name__
        if not hasattr(gpc, "base_estimator_"):
            raise NotFittedError(f"{name} is not fitted: call fit(X, y) before scoring with it")
        if getattr(gpc, "n_classes_", 2) != 2:
            raise InputDataError(
                f"{name} has {gpc.n_classes_} classes; the criteria score binary classifiers "
                "(one GaussianProcessClassifier per symbol)"
            )
        base = gpc.base_estimator_
        missing = [a for a in _PRIVATE if not hasattr(base, a)]
        if missing:
            raise InputDataError(
                f"{name}.base_estimator_ lacks {missing}: this scikit-learn release stores its "
                "Laplace posterior differently; SklearnGPCPosterior reads X_train_, W_sr_, L_"
            )
        self.gpc = gpc
        self._base = base

    @property
    def dim(self) -> int:
        """The feature dimension ``d`` of the training inputs."""
        return int(np.asarray(self._base.X_train_).shape[-1])

    @property
    def batch_shape(self) -> torch.Size:
        """``()``: one classifier."""
        return torch.Size(())

    def _numpy(self, X: Tensor, name: str) -> np.ndarray:
        check_features(X, name, self.dim)
        if X.dim() != 2:
            raise InputDataError(
                f"{name} has shape {tuple(X.shape)}; a scikit-learn classifier takes N x d"
            )
        return X.detach().cpu().double().numpy()

    def _v(self, X: np.ndarray) -> np.ndarray:
        """``L^-1 W^1/2 k(X_t, X)``, ``n x N`` (the part of the variance the labels explain)."""
        base = self._base
        k = base.kernel_(base.X_train_, X)
        return _solve_lower(base.L_, base.W_sr_[:, None] * k)

    def _flat(self, X: Tensor, name: str) -> tuple[np.ndarray, torch.Size]:
        lead = X.shape[:-1]
        return self._numpy(X.reshape(-1, X.shape[-1]), name), lead

    def marginals(self, X: Tensor) -> tuple[Tensor, Tensor]:
        """Laplace posterior mean and variance of ``f``, through ``latent_mean_and_variance``.

        Args:
            X: Inputs, ``batch x N x d`` (or ``N x d``); the batch is flattened for
                scikit-learn and restored.

        Returns:
            ``(mean, variance)``, each ``batch x N``, in ``X``'s dtype and device.
        """
        Xn, lead = self._flat(X, "X")
        mean, var = self.gpc.latent_mean_and_variance(Xn)
        out = [
            torch.as_tensor(a, dtype=X.dtype, device=X.device).reshape(lead) for a in (mean, var)
        ]
        return out[0], out[1].clamp(min=1e-12)

    def cross_covariance(self, X1: Tensor, X2: Tensor) -> Tensor:
        """``Cov[f(X1), f(X2)] = k(X1, X2) - v1^T v2``.

        Args:
            X1: ``batch x N x d`` (or ``N x d``).
            X2: ``K x d``.

        Returns:
            ``batch x N x K``.
        """
        return self.cross_covariance_with(X2)(X1)

    def cross_covariance_with(self, X2: Tensor) -> Callable[[Tensor], Tensor]:
        """``X1 -> Cov[f(X1), f(X2)]`` with ``v2`` computed once.

        Args:
            X2: ``K x d``.

        Returns:
            A function of ``X1`` (``batch x N x d`` or ``N x d``) returning ``batch x N x K``.
        """
        X2n = self._numpy(X2, "X2")
        v2 = self._v(X2n)
        kernel = self._base.kernel_

        def cov(X1: Tensor) -> Tensor:
            X1n, lead = self._flat(X1, "X1")
            c = kernel(X1n, X2n) - self._v(X1n).T @ v2
            return torch.as_tensor(c, dtype=X1.dtype, device=X1.device).reshape(*lead, X2n.shape[0])

        return cov

    def posterior(self, X: Tensor) -> MultivariateNormal:
        """The joint Laplace posterior of ``f`` at ``X`` (``N x d``), factorised only on demand.

        Returns:
            A ``MultivariateNormal``, event shape ``N``.
        """
        mean, var = self.marginals(X)
        cov = self.cross_covariance(X, X)
        return posterior_mvn(mean, cov, var)


def _solve_lower(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``L^-1 B`` for a lower-triangular ``L`` (float64 in torch: scipy is not a dependency)."""
    Lt = torch.from_numpy(np.ascontiguousarray(L, dtype=np.float64))
    Bt = torch.from_numpy(np.ascontiguousarray(B, dtype=np.float64))
    return torch.linalg.solve_triangular(Lt, Bt, upper=False).numpy()
