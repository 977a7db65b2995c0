r"""Symbol classifiers: variational GP classifiers with a probit link (GPyTorch).

A symbol's grounding is ``P(p(o) | s) = Phi(f(x_o))`` with ``f ~ GP(0, k)`` (eq. 1 with the
probit link the paper uses to approximate the logistic). :class:`GPSymbolClassifier` is a
GPyTorch :class:`~gpytorch.models.ApproximateGP` with a whitened
:class:`~gpytorch.variational.VariationalStrategy` whose inducing points are the training
inputs (exact for the handful of labels a teacher gives), a
:class:`~gpytorch.likelihoods.BernoulliLikelihood`, and an ARD RBF kernel on standardised
features.

The variational posterior over the whitened inducing values is ``u ~ N(m, S)``; with
``L = chol(K_ZZ)`` and ``W_x = L^{-1} K_Zx`` the latent posterior at any inputs is Gaussian,

.. math::

    E[f(x)] = W_x^T m, \qquad
    \operatorname{Cov}[f(x), f(x')] = k(x, x') + W_x^T (S - I) W_{x'},

which :meth:`GPSymbolClassifier.posterior`, :meth:`~GPSymbolClassifier.marginals` and
:meth:`~GPSymbolClassifier.cross_covariance` evaluate directly (the same numbers GPyTorch's
``model(x)`` gives in eval mode, without its mode flag); ``posterior`` holds the covariance
as a linear operator factorised only on demand (:mod:`torchsym.models.posterior`). The
predictive probability is ``Phi(mu / sqrt(1 + s2))``. The classifier is a
:class:`~torchsym.models.base.LatentPosterior`.

Batching: ``fit(X, y)`` with ``X`` of shape ``R x n x d`` and ``y`` of shape ``R x n`` fits
``R`` independent classifiers at once (``batch_shape = (R,)``); inputs to the prediction
methods are then ``R x N x d`` (or ``N x d``, shared by all ``R``). Unbatched, ``X`` is
``n x d``.

Hyperparameters are fixed by default (``learn_hyperparameters=False``): a teacher gives a
few labels, from which lengthscales cannot be estimated reliably. The defaults, lengthscale
``sqrt(d)`` on the standardised features of :mod:`torchsym.symbols.features` (the typical distance
between two inputs) and output scale 16, come from a comparison on the samplers' pools
(20 runs each, 1 positive + 10 or 20 random labels, 1500 test situations; see
``docs/guide/symbols.md``): they were the best or within one standard error of the best for
``upright``, ``on`` and ``close``, and learned hyperparameters (Gamma priors) were no better.
``learn_hyperparameters=True`` learns them jointly with the variational parameters under
Gamma priors instead.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any

import gpytorch
import torch
from gpytorch.distributions import MultivariateNormal
from torch import Tensor

from torchsym.errors import InputDataError, NotFittedError
from torchsym.models.base import check_features, check_labels
from torchsym.models.link import Link
from torchsym.models.persistence import load_state
from torchsym.models.posterior import joint_posterior

__all__ = ["GPSymbolClassifier"]


class _VariationalGP(gpytorch.models.ApproximateGP):
    """The GPyTorch model behind :class:`GPSymbolClassifier` (training only)."""

    link: Link = "probit"

    def __init__(
        self,
        inducing: Tensor,
        lengthscale: float,
        outputscale: float,
        learn: bool,
        jitter: float,
    ) -> None:
        batch = inducing.shape[:-2]
        n, d = inducing.shape[-2:]
        dist = gpytorch.variational.CholeskyVariationalDistribution(n, batch_shape=batch)
        strategy = gpytorch.variational.VariationalStrategy(
            self, inducing, dist, learn_inducing_locations=False, jitter_val=jitter
        )
        super().__init__(strategy)
        # q(u) starts at the whitened prior N(0, I), which is what GPyTorch would initialise it
        # to on its first call; mark it initialised so that a later call (in any mode) does
        # not reset parameters fitted by the fast path
        strategy.variational_params_initialized.fill_(1)
        self.mean_module = gpytorch.means.ZeroMean(batch_shape=batch)
        if learn:
            base = gpytorch.kernels.RBFKernel(
                ard_num_dims=d,
                batch_shape=batch,
                lengthscale_prior=gpytorch.priors.GammaPrior(3.0, 3.0 / lengthscale),
            )
            self.covar_module = gpytorch.kernels.ScaleKernel(
                base,
                batch_shape=batch,
                outputscale_prior=gpytorch.priors.GammaPrior(2.0, 2.0 / outputscale),
            )
        else:
            base = gpytorch.kernels.RBFKernel(ard_num_dims=d, batch_shape=batch)
            self.covar_module = gpytorch.kernels.ScaleKernel(base, batch_shape=batch)
        self.covar_module.to(inducing)  # set the values in the inputs' dtype, not float32
        self.covar_module.base_kernel.lengthscale = torch.as_tensor(
            lengthscale, dtype=inducing.dtype
        )
        self.covar_module.outputscale = torch.as_tensor(outputscale, dtype=inducing.dtype)
        if not learn:
            for p in self.covar_module.parameters():
                p.requires_grad_(False)

    def forward(self, x: Tensor) -> MultivariateNormal:
        return MultivariateNormal(self.mean_module(x), self.covar_module(x))


class GPSymbolClassifier(torch.nn.Module):
    """A probit variational GP classifier for one symbol (or ``R`` of them, batched).

    Its labels follow ``P(y = 1 | f) = Phi(f)`` (``link = "probit"``).

    Args:
        lengthscale: RBF lengthscale, a number or one per feature dimension (standardised
            units); the initial value when hyperparameters are learned. Default
            ``sqrt(d)``, taken at :meth:`fit`.
        outputscale: Prior variance of the latent function.
        learn_hyperparameters: Learn lengthscales and output scale under Gamma priors
            (centred on the values above) instead of keeping them fixed.
        loc: Offset subtracted from the inputs before the kernel (default none), shape ``d``.
        scale: Scale dividing the inputs before the kernel (default none), shape ``d``.
        iterations: Optimiser steps per :meth:`fit` from scratch.
        warm_iterations: Optimiser steps when :meth:`fit` extends the previous training set
            by new points (fixed hyperparameters): the previous variational parameters are
            kept for the old points, an exact continuation, so fewer steps suffice.
        lr: Adam learning rate.
        jitter: Added to the diagonal of ``K_ZZ`` before its Cholesky factor.

    Example:
        >>> import torch
        >>> X = torch.tensor([[0.0], [0.2], [2.0], [2.2]], dtype=torch.float64)
        >>> y = torch.tensor([1.0, 1.0, 0.0, 0.0], dtype=torch.float64)
        >>> clf = GPSymbolClassifier().fit(X, y)
        >>> p = clf.predict_proba(torch.tensor([[0.1], [2.1]], dtype=torch.float64))
        >>> bool(p[0] > 0.5 > p[1])
        True
    """

    chunk_size: int = 512
    """Inputs per chunk in :meth:`marginals` (bounds memory; results do not depend on it)."""

    link: Link = "probit"

    def __init__(
        self,
        lengthscale: float | Tensor | None = None,
        outputscale: float = 16.0,
        learn_hyperparameters: bool = False,
        loc: Tensor | None = None,
        scale: Tensor | None = None,
        iterations: int = 150,
        lr: float = 0.1,
        jitter: float = 1e-6,
        warm_iterations: int = 80,
    ) -> None:
        super().__init__()
        if outputscale <= 0:
            raise InputDataError(f"outputscale must be positive, got {outputscale}")
        ls = None if lengthscale is None else torch.as_tensor(lengthscale, dtype=torch.float64)
        if ls is not None and (ls.dim() > 1 or (ls <= 0).any()):
            raise InputDataError(
                f"lengthscale must be a positive number or vector, got {lengthscale}"
            )
        if iterations < 1:
            raise InputDataError(f"iterations must be >= 1, got {iterations}")
        self.config: dict[str, Any] = {
            "lengthscale": None if ls is None else ls.tolist(),
            "outputscale": float(outputscale),
            "learn_hyperparameters": bool(learn_hyperparameters),
            "iterations": int(iterations),
            "lr": float(lr),
            "jitter": float(jitter),
            "warm_iterations": int(warm_iterations),
        }
        self.register_buffer("loc", None if loc is None else torch.as_tensor(loc))
        self.register_buffer("scale", None if scale is None else torch.as_tensor(scale))
        self.gp: _VariationalGP | None = None
        self.likelihood = gpytorch.likelihoods.BernoulliLikelihood()

    # ----------------------------------------------------------------- properties
    @property
    def fitted(self) -> bool:
        """Whether :meth:`fit` has run."""
        return self.gp is not None

    @property
    def batch_shape(self) -> torch.Size:
        """``(R,)`` for ``R`` batched classifiers, ``()`` for one."""
        return self._gp().variational_strategy.inducing_points.shape[:-2]

    @property
    def dim(self) -> int:
        """The feature dimension ``d`` (known after :meth:`fit`)."""
        return int(self._gp().variational_strategy.inducing_points.shape[-1])

    @property
    def train_X(self) -> Tensor:  # noqa: N802 - the shape glossary's X
        """Training inputs as given to :meth:`fit` (unstandardised), ``batch x n x d``."""
        return self._train_X

    @property
    def train_y(self) -> Tensor:
        """Training labels, ``batch x n``."""
        return self._train_y

    def _gp(self) -> _VariationalGP:
        if self.gp is None:
            raise NotFittedError("GPSymbolClassifier: call fit(X, y) first")
        return self.gp

    def _standardize(self, X: Tensor) -> Tensor:
        if self.loc is not None:
            X = X - self.loc.to(X)
        if self.scale is not None:
            X = X / self.scale.to(X)
        return X

    def clone_unfitted(self) -> GPSymbolClassifier:
        """A new, unfitted classifier with the same settings."""
        c = self.config
        return GPSymbolClassifier(
            None
            if c["lengthscale"] is None
            else torch.tensor(c["lengthscale"], dtype=torch.float64),
            c["outputscale"],
            c["learn_hyperparameters"],
            self.loc,
            self.scale,
            c["iterations"],
            c["lr"],
            c["jitter"],
            c["warm_iterations"],
        )

    # ----------------------------------------------------------------- fitting
    def fit(self, X: Tensor, y: Tensor) -> GPSymbolClassifier:
        """Fit to labelled situations.

        Args:
            X: Features, ``n x d`` or ``R x n x d`` (``R`` independent classifiers).
            y: Labels in {0, 1}, ``n`` or ``R x n``.

        Returns:
            ``self``.

        Raises:
            InputDataError: For non-finite features, wrong shapes or labels outside {0, 1}
                (a ``ValueError``).
        """
        check_features(X, "X")
        if X.shape[-2] < 1:
            raise InputDataError(
                f"X must hold at least one labelled situation, got {tuple(X.shape)}"
            )
        check_labels(y, X, "y")
        if X.dim() > 3:
            raise InputDataError(f"X must be n x d or R x n x d, got {tuple(X.shape)}")
        self._prev_X = getattr(self, "_train_X", None)
        self._train_X = X.detach()
        self._train_y = y.detach().to(X.dtype)
        Z = self._standardize(self._train_X)
        c = self.config
        ls = self._lengthscale(Z)
        if ls.dim() == 1 and ls.numel() not in (1, Z.shape[-1]):
            raise InputDataError(
                f"lengthscale has {ls.numel()} values, expected 1 or d = {Z.shape[-1]}"
            )
        warm = self._warm_start_state(X)
        self.gp = _VariationalGP(
            Z, ls, c["outputscale"], c["learn_hyperparameters"], c["jitter"]
        ).to(Z)
        iterations = c["iterations"]
        if warm is not None:
            m_old, chol_old = warm
            vd = self.gp.variational_strategy._variational_distribution
            k = m_old.shape[-1]
            with torch.no_grad():
                vd.variational_mean[..., :k] = m_old
                vd.chol_variational_covar[..., :k, :k] = chol_old
            iterations = c["warm_iterations"]
        self._optimize(iterations)
        self._cache = None
        return self

    def _warm_start_state(self, X: Tensor) -> tuple[Tensor, Tensor] | None:
        """The previous fit's ``(m, chol S)`` if ``X`` extends its training inputs.

        With whitening, ``f_Z = L u`` and the Cholesky factor of the extended ``K_ZZ`` keeps
        the old factor as its leading block, so the old whitened ``q(u)`` stays valid for the
        old points and the new points start at their prior ``N(0, I)``: an exact continuation.
        Only for fixed hyperparameters (learned ones change ``L``).
        """
        if self.gp is None or self.config["learn_hyperparameters"]:
            return None
        old = getattr(self, "_prev_X", None)
        if old is None or old.shape[:-2] != X.shape[:-2] or old.shape[-1] != X.shape[-1]:
            return None
        k = old.shape[-2]
        if k > X.shape[-2] or not torch.equal(X[..., :k, :].to(old), old):
            return None
        vd = self.gp.variational_strategy._variational_distribution
        return vd.variational_mean.detach().clone(), vd.chol_variational_covar.detach().clone()

    def _lengthscale(self, Z: Tensor) -> Tensor:
        """The configured lengthscale, or the default ``sqrt(d)`` for inputs ``Z``."""
        v = self.config["lengthscale"]
        if v is None:  # the typical distance between two standardised inputs
            return torch.full((), Z.shape[-1] ** 0.5, dtype=Z.dtype, device=Z.device)
        return torch.tensor(v, dtype=Z.dtype, device=Z.device)

    def _optimize(self, iterations: int) -> None:
        gp = self._gp()
        Z = gp.variational_strategy.inducing_points
        y = self._train_y
        gp.train()
        self.likelihood.train()
        params = [p for p in gp.parameters() if p.requires_grad]
        opt = torch.optim.Adam(params, lr=self.config["lr"])
        if self.config["learn_hyperparameters"]:
            n = y.shape[-1]
            mll = gpytorch.mlls.VariationalELBO(
                self.likelihood, gp, num_data=n, combine_terms=False
            )

            def objective() -> Tensor:
                # per-member likelihood and KL terms, plus the log prior of every member's
                # hyperparameters once (VariationalELBO would add the sum over all members'
                # priors to each member's ELBO, counting them R times in a batch)
                ell, kl = mll(gp(Z), y)[:2]
                log_prior = sum(
                    prior.log_prob(closure(module)).sum()
                    for _, module, prior, closure, _ in gp.named_priors()
                )
                return (ell - kl).sum() + log_prior / n

        else:
            # fixed kernel: K_ZZ and its Cholesky factor are constants, so the ELBO is a cheap
            # function of (m, chol S) alone; GPyTorch's VariationalELBO with an exact log Phi
            with torch.no_grad():
                L = self._chol(Z)
            objective = lambda: self.elbo_fixed(L, y).sum()  # noqa: E731
        for _ in range(iterations):
            opt.zero_grad(set_to_none=True)
            loss = -objective()
            loss.backward()
            opt.step()
        gp.eval()
        self.likelihood.eval()

    def _chol(self, Z: Tensor) -> Tensor:
        kzz = self.kernel(Z, Z)
        eye = torch.eye(kzz.shape[-1], dtype=kzz.dtype, device=kzz.device)
        return torch.linalg.cholesky(kzz + self.config["jitter"] * eye)

    def elbo_fixed(self, L: Tensor, y: Tensor) -> Tensor:
        """The ELBO per data point, as GPyTorch's ``VariationalELBO`` computes it (exact log Phi).

        With inducing points at the training inputs and whitening, ``q(f) = N(L m, L S L^T)``
        at the training inputs; the expected log-likelihood uses GPyTorch's Gauss–Hermite
        quadrature of ``log Phi((2y - 1) f)`` and the KL term is that of ``N(m, S)`` from
        ``N(0, I)``.

        Args:
            L: Cholesky factor of ``K_ZZ + jitter I``, ``batch x n x n``.
            y: Labels, ``batch x n``.

        Returns:
            The ELBO divided by ``n``, shape ``batch``.
        """
        vd = self._gp().variational_strategy._variational_distribution
        m = vd.variational_mean
        C = torch.tril(vd.chol_variational_covar)
        n = y.shape[-1]
        mean = (L @ m.unsqueeze(-1)).squeeze(-1)
        LC = L @ C
        var = (LC * LC).sum(-1) + self.config["jitter"]
        sign = 2.0 * y - 1.0
        # as BernoulliLikelihood.expected_log_prob: Gauss-Hermite quadrature (GPyTorch's own
        # nodes and weights) of log Phi((2y - 1) f), with torch's log_ndtr in place of
        # GPyTorch's log_normal_cdf (the same function, several times faster under autograd)
        quad = self.likelihood.quadrature
        shape = (-1,) + (1,) * mean.dim()
        nodes = quad.locations.to(mean).reshape(shape)
        weights = quad.weights.to(mean).reshape(shape) / math.sqrt(math.pi)
        fs = torch.sqrt(2.0 * var) * nodes + mean
        ell = (weights * torch.special.log_ndtr(fs * sign)).sum(0).sum(-1)
        diag = torch.diagonal(C, dim1=-2, dim2=-1)
        kl = 0.5 * ((C * C).sum((-1, -2)) + (m * m).sum(-1) - n - 2 * diag.abs().log().sum(-1))
        return (ell - kl) / n

    def kernel(self, A: Tensor, B: Tensor) -> Tensor:
        """The kernel ``s2 exp(-|a - b|^2_ls / 2)`` on standardised inputs.

        Args:
            A: ``batch x N x d`` or ``N x d`` (shared by every batch member).
            B: ``batch x K x d`` or ``K x d``.

        Returns:
            ``batch x N x K`` (``N x K`` when both inputs and the kernel are unbatched).
        """
        k = self._gp().covar_module
        A, B = self._scaled(A), self._scaled(B)
        # -|a - b|^2 / 2 + log s2 = a.b - (|a|^2 / 2 - log s2) - |b|^2 / 2: one matrix product
        # (a shared 2-D input meets all batch members in one product, not a copy per member),
        # then passes in place, capped at log s2 (the value at a = b) against round-off
        log_s2 = k.outputscale.log()[..., None, None]
        t = (A @ B.transpose(-1, -2)) - (0.5 * (A * A).sum(-1, keepdim=True) - log_s2)
        t.sub_(0.5 * (B * B).sum(-1).unsqueeze(-2))
        return t.clamp_(max=log_s2).exp_()

    def _scaled(self, X: Tensor) -> Tensor:
        """Inputs divided by the lengthscales; a shared one when hyperparameters are fixed."""
        ls = self._gp().covar_module.base_kernel.lengthscale  # batch x 1 x d
        if not self.config["learn_hyperparameters"]:
            ls = ls.reshape(-1, ls.shape[-1])[0]  # fixed: the same for every member
        return X / ls

    # ----------------------------------------------------------------- posterior
    def _terms(self) -> tuple[Tensor, ...]:
        """``(Z, L, m, S - I, a, B)`` for the current fit, cached (``b x n x d``, ...)."""
        if getattr(self, "_cache", None) is None:
            gp = self._gp()
            with torch.no_grad():
                Z = gp.variational_strategy.inducing_points
                L = self._chol(Z)
                eye = torch.eye(L.shape[-1], dtype=L.dtype, device=L.device)
                vd = gp.variational_strategy._variational_distribution
                m = vd.variational_mean.detach()
                chol = torch.tril(vd.chol_variational_covar.detach())
                S = chol @ chol.transpose(-1, -2)
                # a = L^-T m and B = L^-T (S - I) L^-1, so that E f = k^T a, Var f = k** + k^T B k
                a = torch.linalg.solve_triangular(
                    L.transpose(-1, -2), m.unsqueeze(-1), upper=True
                ).squeeze(-1)
                li = torch.linalg.solve_triangular(L, eye.expand_as(L), upper=False)
                B = li.transpose(-1, -2) @ (S - eye) @ li
                self._cache = (Z, L, m, S - eye, a, B)
        return self._cache  # type: ignore[return-value]

    def _prepare(self, X: Tensor, name: str = "X") -> Tensor:
        """Checked, standardised inputs: ``N x d`` (shared by the batch) or ``batch x N x d``."""
        check_features(X, name, self.dim)
        batch = self.batch_shape
        if X.dim() > 2:
            try:
                torch.broadcast_shapes(X.shape[:-2], batch)
            except RuntimeError:
                raise InputDataError(
                    f"{name} has batch shape {tuple(X.shape[:-2])}, which does not broadcast "
                    f"with the classifier's {tuple(batch)}; give {name} as N x d, "
                    f"{(*batch, 'N', 'd')} or a batch that broadcasts with it"
                ) from None
        return self._standardize(X.to(self.train_X))

    def marginals(self, X: Tensor) -> tuple[Tensor, Tensor]:
        """Posterior mean and variance of the latent ``f`` at each input.

        Args:
            X: Features, ``N x d`` or ``R x N x d``.

        Returns:
            ``(mean, variance)``, each ``batch x N``.
        """
        return self._marginals(X, variance=True)  # type: ignore[return-value]

    def _marginals(self, X: Tensor, variance: bool) -> tuple[Tensor, Tensor | None]:
        X = self._prepare(X)
        Z, _, _, _, a, B = self._terms()
        kxx = self._gp().covar_module.outputscale[..., None] + self.config["jitter"]
        means, variances = [], []
        with torch.no_grad():
            # chunks of inputs keep the batch x n x chunk temporaries small (memory bound)
            for Xc in X.split(self.chunk_size, dim=-2):
                k = self.kernel(Z, Xc)  # batch x n x chunk
                means.append((a.unsqueeze(-2) @ k).squeeze(-2))
                if variance:
                    variances.append(kxx + (k * (B @ k)).sum(-2))
        mean = torch.cat(means, -1)
        if not variance:
            return mean, None
        return mean, torch.cat(variances, -1).clamp(min=1e-12)

    def cross_covariance(self, X1: Tensor, X2: Tensor) -> Tensor:
        """Posterior covariance of the latent values at two sets of inputs.

        Args:
            X1: Features, ``N x d`` or ``R x N x d``.
            X2: Features, ``K x d`` or ``R x K x d``.

        Returns:
            ``Cov[f(X1), f(X2)]``, shape ``batch x N x K``.
        """
        return self.cross_covariance_with(X2)(X1)

    def cross_covariance_with(self, X2: Tensor) -> Callable[[Tensor], Tensor]:
        """``X1 -> Cov[f(X1), f(X2)]``, with the ``X2`` side (checks, kernel, ``B k``) done once.

        ``Cov = k(X1, X2) + k(Z, X1)^T B k(Z, X2)``; scoring many chunks of candidates against
        one reference set reuses ``B k(Z, X2)``.

        Args:
            X2: Features, ``K x d`` or ``R x K x d``.

        Returns:
            A function of ``X1`` (``N x d`` or ``R x N x d``) returning ``batch x N x K``.
        """
        X2 = self._prepare(X2, "X2")
        Z, _, _, _, _, B = self._terms()
        with torch.no_grad():
            Bk2 = B @ self.kernel(Z, X2)  # batch x n x K

        def cov(X1: Tensor) -> Tensor:
            X1 = self._prepare(X1, "X1")
            with torch.no_grad():
                return self.kernel(X1, X2) + self.kernel(Z, X1).transpose(-1, -2) @ Bk2

        return cov

    def posterior(self, X: Tensor) -> MultivariateNormal:
        """The joint Gaussian posterior of the latent ``f`` at the inputs, factorised lazily.

        The mean and the variances are those of :meth:`marginals` (GPyTorch's jitter included
        on the diagonal), the covariance off the diagonal that of :meth:`cross_covariance`; the
        ``N x N`` covariance is a :class:`~torchsym.models.posterior.PosteriorCovariance`,
        factorised (with escalating jitter) only to sample or evaluate densities, so that a
        few thousand inputs in float32 work.

        Args:
            X: Features, ``N x d`` or ``R x N x d``.

        Returns:
            A ``MultivariateNormal`` with batch shape ``batch`` and event shape ``N``.
        """
        return joint_posterior(self, X)

    def predict_proba(self, X: Tensor) -> Tensor:
        """``P(y = 1 | x, D) = Phi(mu / sqrt(1 + s2))``, shape ``batch x N``."""
        mean, var = self.marginals(X)
        return torch.special.ndtr(mean / torch.sqrt(1.0 + var))

    def predict(self, X: Tensor) -> Tensor:
        """The class at threshold 0.5, ``P(y = 1 | x, D) > 0.5``, shape ``batch x N`` (bool).

        ``Phi(mu / sqrt(1 + s2)) > 1/2`` exactly when ``mu > 0``, so only the posterior mean is
        computed (no variances): about half the work of :meth:`predict_proba`.
        """
        mean, _ = self._marginals(X, variance=False)
        return mean > 0

    # ----------------------------------------------------------------- persistence
    def state(self) -> dict[str, Any]:
        """The fitted classifier as plain tensors and numbers (what :meth:`save` writes)."""
        gp = self._gp()
        return {
            "format": "torchsym.GPSymbolClassifier/1",
            "config": self.config,
            "loc": self.loc,
            "scale": self.scale,
            "train_X": self.train_X,
            "train_y": self.train_y,
            "gp": gp.state_dict(),
        }

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the fitted classifier (settings, training data, variational parameters)."""
        torch.save(self.state(), path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> GPSymbolClassifier:
        """Read a classifier written by :meth:`save` (``weights_only``: no pickled code).

        Raises:
            InputDataError: If the file is not a saved classifier (a ``ValueError``).
        """
        return cls.from_state(
            load_state(path, "torchsym.GPSymbolClassifier/1", "GPSymbolClassifier")
        )

    @classmethod
    def from_state(cls, d: dict[str, Any]) -> GPSymbolClassifier:
        """Rebuild a classifier from :meth:`state`.

        Raises:
            InputDataError: If ``d`` is not such a state (a ``ValueError``).
        """
        if d.get("format") != "torchsym.GPSymbolClassifier/1":
            raise InputDataError("not a GPSymbolClassifier state")
        c = d["config"]
        clf = cls(
            None
            if c["lengthscale"] is None
            else torch.tensor(c["lengthscale"], dtype=torch.float64),
            c["outputscale"],
            c["learn_hyperparameters"],
            d["loc"],
            d["scale"],
            c["iterations"],
            c["lr"],
            c["jitter"],
            c.get("warm_iterations", 80),
        )
        X, y = d["train_X"], d["train_y"]
        clf._train_X, clf._train_y = X, y
        Z = clf._standardize(X)
        clf.gp = _VariationalGP(
            Z,
            clf._lengthscale(Z),
            c["outputscale"],
            c["learn_hyperparameters"],
            c["jitter"],
        ).to(Z)
        clf.gp.load_state_dict(d["gp"])
        clf.gp.eval()
        clf.likelihood.eval()
        clf._cache = None
        return clf
