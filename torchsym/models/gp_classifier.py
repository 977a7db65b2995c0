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

Fitting: with fixed hyperparameters by Newton steps on one Gaussian site per label
(:mod:`torchsym.models.newton`; warm-started from the previous fit when ``X`` extends its
inputs), with learned ones by Adam (:mod:`torchsym.models.variational`). Beyond
``max_inducing`` labels the inducing points are that many of the inputs by greedy variance
(:mod:`torchsym.models.inducing`), and ``W = L^{-1} K_{Zx}`` above is no longer square.

Label noise (``label_noise=eps`` or ``"learn"``, :mod:`torchsym.models.noise`): the labels
follow ``eps + (1 - 2 eps) Phi(f)``, both fits use that likelihood's expected log, and the
criteria read :attr:`GPSymbolClassifier.label_noise`; ``predict_proba`` stays ``P(symbol)``.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable
from typing import Any, Literal

import gpytorch
import torch
from gpytorch.distributions import MultivariateNormal
from torch import Tensor

from torchsym.errors import InputDataError, NotFittedError
from torchsym.models.base import check_features, check_labels
from torchsym.models.inducing import greedy_inducing
from torchsym.models.link import Link
from torchsym.models.newton import SiteFit, fit_sites
from torchsym.models.noise import (
    LEARN,
    FlipBernoulliLikelihood,
    LabelNoise,
    check_label_noise,
    noise_for,
)
from torchsym.models.persistence import load_state, rebuilt
from torchsym.models.posterior import joint_posterior
from torchsym.models.variational import (
    VariationalGP,
    adam,
    learned_objective,
    rbf,
    whitened_elbo,
)

logger = logging.getLogger(__name__)
F64 = torch.float64

__all__ = ["MAX_INDUCING", "FitMethod", "GPSymbolClassifier"]

FitMethod = Literal["auto", "newton", "adam"]
"""How :meth:`GPSymbolClassifier.fit` optimises: ``"newton"`` (natural-gradient steps on the
Gaussian sites, :mod:`torchsym.models.newton`; fixed hyperparameters only), ``"adam"`` (gradient
steps on the variational parameters, and the hyperparameters when learned), ``"auto"`` (Newton
for fixed hyperparameters, Adam for learned ones)."""

_CHUNK_ELEMENTS = 1 << 21
"""Kernel entries per chunk of :meth:`GPSymbolClassifier.marginals` (16 MB in float64)."""

MAX_INDUCING = 256
"""Labels up to which the inducing points are the training inputs (exact); beyond it, this many
chosen by :func:`~torchsym.models.inducing.greedy_variance`. At 256 an exact Newton fit takes
tens of milliseconds on two cores and grows with the cube of the labels; see
``docs/performance.md``."""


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
        fit_method: ``"auto"`` (default): Newton steps (:mod:`torchsym.models.newton`) for
            fixed hyperparameters, Adam for learned ones; ``"newton"`` or ``"adam"`` to choose
            (Newton needs fixed hyperparameters).
        tolerance: Newton's convergence test: stop once no member's step moves the site
            precisions or the (relative) mean by more than this
            (:func:`~torchsym.models.newton.fit_sites`).
        max_inducing: Labels up to which the inducing points are the training inputs; beyond,
            this many of them chosen by greedy variance
            (:func:`~torchsym.models.inducing.greedy_variance`).
        label_noise: The teacher's flip rate ``eps`` (:mod:`torchsym.models.noise`): labels
            follow ``eps + (1 - 2 eps) Phi(f)``; a number in ``[0, 0.5)`` (default 0: probit),
            or ``"learn"`` to estimate one per batch member with the fit (by maximising the
            ELBO over it).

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
    """Most inputs per chunk in :meth:`marginals` (bounds memory; results do not depend on it).

    Fewer where the ``batch x n x chunk`` kernel block would exceed :data:`_CHUNK_ELEMENTS`:
    the passes over it are memory-bound, and for 1000 batched classifiers a block that stays in
    cache halved the time of a test rate on 5000 situations."""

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
        *,
        fit_method: FitMethod = "auto",
        tolerance: float = 1e-7,
        max_inducing: int = MAX_INDUCING,
        label_noise: LabelNoise = 0.0,
    ) -> None:
        super().__init__()
        noise = check_label_noise(label_noise)
        if outputscale <= 0:
            raise InputDataError(f"outputscale must be positive, got {outputscale}")
        ls = None if lengthscale is None else torch.as_tensor(lengthscale, dtype=torch.float64)
        if ls is not None and (ls.dim() > 1 or (ls <= 0).any()):
            raise InputDataError(
                f"lengthscale must be a positive number or vector, got {lengthscale}"
            )
        if iterations < 1:
            raise InputDataError(f"iterations must be >= 1, got {iterations}")
        if fit_method not in ("auto", "newton", "adam"):
            raise InputDataError(
                f"fit_method must be 'auto', 'newton' or 'adam', got {fit_method!r}"
            )
        if fit_method == "newton" and learn_hyperparameters:
            raise InputDataError(
                "fit_method='newton' needs fixed hyperparameters; learned ones take 'adam'"
            )
        if not tolerance > 0:
            raise InputDataError(f"tolerance must be positive, got {tolerance}")
        if max_inducing < 1:
            raise InputDataError(f"max_inducing must be >= 1, got {max_inducing}")
        self.config: dict[str, Any] = {
            "lengthscale": None if ls is None else ls.tolist(),
            "outputscale": float(outputscale),
            "learn_hyperparameters": bool(learn_hyperparameters),
            "iterations": int(iterations),
            "lr": float(lr),
            "jitter": float(jitter),
            "warm_iterations": int(warm_iterations),
            "fit_method": fit_method,
            "tolerance": float(tolerance),
            "max_inducing": int(max_inducing),
            "label_noise": noise,
        }
        self.register_buffer("loc", None if loc is None else torch.as_tensor(loc))
        self.register_buffer("scale", None if scale is None else torch.as_tensor(scale))
        self.gp: VariationalGP | None = None
        self.likelihood = gpytorch.likelihoods.BernoulliLikelihood()
        if noise:  # the flip likelihood, a BernoulliLikelihood too
            self.likelihood = FlipBernoulliLikelihood(noise)
        self._exact = True  # inducing points = training inputs (at most max_inducing labels)
        self._learns_noise = noise == LEARN
        self._sites: tuple[Tensor, Tensor | None] | None = None
        self.last_fit: SiteFit | None = None
        """The last Newton fit's record (sites, ELBO, steps); ``None`` after an Adam fit."""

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

    def _gp(self) -> VariationalGP:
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
        return self._from_config(self.config, self.loc, self.scale)

    @classmethod
    def _from_config(
        cls, c: dict[str, Any], loc: Tensor | None, scale: Tensor | None
    ) -> GPSymbolClassifier:
        # the config's keys are the arguments' names (an older file lacks the later ones)
        kw = {k: v for k, v in c.items() if k != "lengthscale"}
        ls = None if c["lengthscale"] is None else torch.tensor(c["lengthscale"], dtype=F64)
        return cls(ls, loc=loc, scale=scale, **kw)

    @property
    def label_noise(self) -> float | Tensor:
        """The flip rate ``eps``: the set number, or the learned ones (``batch``) after fit."""
        if self._learns_noise and self.gp is None:
            raise NotFittedError("GPSymbolClassifier: label_noise='learn' is learned by fit")
        return getattr(self.likelihood, "label_noise", 0.0)

    @property
    def fit_method(self) -> Literal["newton", "adam"]:
        """The optimiser :meth:`fit` uses (``"auto"`` resolved)."""
        m = self.config["fit_method"]
        if m == "auto":
            return "adam" if self.config["learn_hyperparameters"] else "newton"
        return m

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
        keep = self._extends(X)
        prev_sites = getattr(self, "_sites", None) if keep else None
        prev_q = self._variational_state() if keep and self._exact else None
        prev_eps = self.label_noise if keep and self._learns_noise else None
        self._train_X = X.detach()
        self._train_y = y.detach().to(X.dtype)
        Z = self._standardize(self._train_X)
        c = self.config
        ls = self._lengthscale(Z)
        if ls.dim() == 1 and ls.numel() not in (1, Z.shape[-1]):
            raise InputDataError(
                f"lengthscale has {ls.numel()} values, expected 1 or d = {Z.shape[-1]}"
            )
        M = c["max_inducing"]
        self._exact = Z.shape[-2] <= M
        inducing = Z if self._exact else greedy_inducing(Z, ls, c["outputscale"], M, c["jitter"])
        self.gp = VariationalGP(
            inducing, ls, c["outputscale"], c["learn_hyperparameters"], c["jitter"]
        ).to(Z)
        self._cache = None
        self._sites = None
        self.last_fit = None
        if self._learns_noise:  # from the previous fit's rates when extending it
            self.likelihood.start(X.shape[:-2], X, prev_eps)  # type: ignore[operator]
        if self.fit_method == "newton":
            self._fit_newton(Z, keep, prev_sites)
        else:
            iterations = c["iterations"]
            if prev_q is not None and self._exact and not c["learn_hyperparameters"]:
                m_old, chol_old = prev_q
                vd = self.gp.variational_strategy._variational_distribution
                k = m_old.shape[-1]
                with torch.no_grad():
                    vd.variational_mean[..., :k] = m_old
                    vd.chol_variational_covar[..., :k, :k] = chol_old
                iterations = c["warm_iterations"]
            self._optimize(Z, iterations)
        return self

    def _extends(self, X: Tensor) -> int:
        """How many leading labels ``X`` shares with the previous fit's inputs (0: none).

        With fixed hyperparameters a fit extending the previous training set starts from the
        previous solution: Newton from the previous sites (the new labels at their prior),
        Adam (exact inducing points only) from the previous ``q(u)``, whose whitened values
        stay valid for the old points because the Cholesky factor of the extended ``K_ZZ``
        keeps the old factor as its leading block.
        """
        old = getattr(self, "_train_X", None)
        if self.gp is None or self.config["learn_hyperparameters"] or old is None:
            return 0
        if old.shape[:-2] != X.shape[:-2] or old.shape[-1] != X.shape[-1]:
            return 0
        k = old.shape[-2]
        if k > X.shape[-2] or not torch.equal(X[..., :k, :].to(old), old):
            return 0
        return k

    def _variational_state(self) -> tuple[Tensor, Tensor]:
        vd = self._gp().variational_strategy._variational_distribution
        return vd.variational_mean.detach().clone(), vd.chol_variational_covar.detach().clone()

    def _projection(self, L: Tensor, Z: Tensor) -> tuple[Tensor, Tensor]:
        """``W = L^{-1} K_{ZX}`` (``batch x M x n``) and the prior variance left (``batch x n``).

        With the training inputs as inducing points ``W = L^T`` and what is left is the
        jitter, as GPyTorch's variational strategy has it.
        """
        jitter = self.config["jitter"]
        if self._exact:
            return L.transpose(-1, -2), torch.full((), jitter, dtype=L.dtype, device=L.device)
        inducing = self._gp().variational_strategy.inducing_points
        W = torch.linalg.solve_triangular(L, self.kernel(inducing, Z), upper=False)
        s2 = self._gp().covar_module.outputscale[..., None]
        return W, (s2 + jitter - (W * W).sum(-2)).clamp(min=jitter)

    def _quadrature(self, like: Tensor) -> tuple[Tensor, Tensor]:
        """GPyTorch's Gauss-Hermite nodes and weights / sqrt(pi), in ``like``'s dtype, ``Q``."""
        quad = self.likelihood.quadrature
        return quad.locations.to(like), quad.weights.to(like) / math.sqrt(math.pi)

    def _fit_newton(
        self, Z: Tensor, keep: int, prev_sites: tuple[Tensor, Tensor | None] | None
    ) -> None:
        gp = self._gp()
        y = self._train_y
        with torch.no_grad():
            L = self._chol(gp.variational_strategy.inducing_points)
            W, d = self._projection(L, Z)
            lam = m = None
            if prev_sites is not None:
                lam = torch.zeros_like(y)
                lam[..., :keep] = prev_sites[0]
                if self._exact and prev_sites[1] is not None:
                    m = y.new_zeros(W.shape[:-1])
                    m[..., :keep] = prev_sites[1]
            c = self.config
            res = fit_sites(
                W, d, y, self._quadrature(y), lam=lam, m=m, tol=c["tolerance"],
                label_noise=self.label_noise, learn_noise=self._learns_noise,
            )  # fmt: skip
            if res.label_noise is not None:
                self.likelihood.set_learned(res.label_noise)  # type: ignore[operator]
            if not res.converged:
                msg = "GPSymbolClassifier.fit: Newton stopped at %d steps short of tolerance %g"
                logger.warning(msg, res.iterations, c["tolerance"])
            vd = gp.variational_strategy._variational_distribution
            vd.variational_mean.copy_(res.m)
            vd.chol_variational_covar.copy_(res.chol)
        self._sites = (res.lam, res.m if self._exact else None)
        self.last_fit = res
        gp.eval()
        self.likelihood.eval()

    def _lengthscale(self, Z: Tensor) -> Tensor:
        """The configured lengthscale, or the default ``sqrt(d)`` for inputs ``Z``."""
        v = self.config["lengthscale"]
        if v is None:  # the typical distance between two standardised inputs
            return torch.full((), Z.shape[-1] ** 0.5, dtype=Z.dtype, device=Z.device)
        return torch.tensor(v, dtype=Z.dtype, device=Z.device)

    def _optimize(self, Z_all: Tensor, iterations: int) -> None:
        gp = self._gp()
        y = self._train_y
        if self.config["learn_hyperparameters"]:
            objective = learned_objective(gp, self.likelihood, Z_all, y)
        else:
            # fixed kernel: K_ZZ and its Cholesky factor are constants, so the ELBO is a cheap
            # function of (m, chol S) alone; GPyTorch's VariationalELBO with an exact log Phi
            with torch.no_grad():
                L = self._chol(gp.variational_strategy.inducing_points)
                W, d = self._projection(L, Z_all)
            objective = lambda: (self._elbo(W, d, y) / y.shape[-1]).sum()  # noqa: E731
        adam(gp, self.likelihood, objective, iterations, self.config["lr"])

    def _chol(self, Z: Tensor) -> Tensor:
        kzz = self.kernel(Z, Z)
        eye = torch.eye(kzz.shape[-1], dtype=kzz.dtype, device=kzz.device)
        return torch.linalg.cholesky(kzz + self.config["jitter"] * eye)

    def elbo_fixed(self, L: Tensor, y: Tensor) -> Tensor:
        """The ELBO per data point, as GPyTorch's ``VariationalELBO`` computes it (exact log Phi).

        :func:`~torchsym.models.variational.whitened_elbo` at the current ``q(u)``
        (``W = L^T`` and ``D`` the jitter when the inducing points are the training inputs),
        with the flip likelihood's log under label noise.

        Args:
            L: Cholesky factor of ``K_ZZ + jitter I``, ``batch x M x M``.
            y: Labels, ``batch x n``.

        Returns:
            The ELBO divided by ``n``, shape ``batch``.
        """
        W, d = self._projection(L, self._standardize(self._train_X))
        return self._elbo(W, d, y) / y.shape[-1]

    def _elbo(self, W: Tensor, d: Tensor, y: Tensor) -> Tensor:
        """The ELBO (summed over labels) at the current ``q(u)``, differentiable in it."""
        vd = self._gp().variational_strategy._variational_distribution
        noise = self.likelihood.noise() if self.config["label_noise"] else 0.0  # type: ignore[attr-defined]
        return whitened_elbo(
            vd.variational_mean, vd.chol_variational_covar, W, d, y,
            self._quadrature(W), noise_for(noise, y),
        )  # fmt: skip

    def kernel(self, A: Tensor, B: Tensor) -> Tensor:
        """The kernel ``s2 exp(-|a - b|^2_ls / 2)`` on standardised inputs.

        Args:
            A: ``batch x N x d`` or ``N x d`` (shared by every batch member).
            B: ``batch x K x d`` or ``K x d``.

        Returns:
            ``batch x N x K`` (``N x K`` when both inputs and the kernel are unbatched).
        """
        log_s2 = self._gp().covar_module.outputscale.log()[..., None, None]
        return rbf(self._scaled(A), self._scaled(B), log_s2)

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
            per = torch.broadcast_shapes(X.shape[:-2], a.shape[:-1]).numel() * a.shape[-1]
            chunk = min(self.chunk_size, max(16, _CHUNK_ELEMENTS // max(1, per)))
            for Xc in X.split(chunk, dim=-2):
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
        # the inputs divided by the lengthscales once, not at every call
        log_s2 = self._gp().covar_module.outputscale.log()[..., None, None]
        Zs, X2s = self._scaled(Z), self._scaled(X2)
        with torch.no_grad():
            Bk2 = B @ rbf(Zs, X2s, log_s2)  # batch x n x K

        def cov(X1: Tensor) -> Tensor:
            X1s = self._scaled(self._prepare(X1, "X1"))
            with torch.no_grad():
                return rbf(X1s, X2s, log_s2) + rbf(Zs, X1s, log_s2).transpose(-1, -2) @ Bk2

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
            **({"label_noise": self.label_noise} if self._learns_noise else {}),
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
        d = load_state(path, "torchsym.GPSymbolClassifier/1", "GPSymbolClassifier")
        return rebuilt(path, "GPSymbolClassifier", lambda: cls.from_state(d))

    @classmethod
    def from_state(cls, d: dict[str, Any]) -> GPSymbolClassifier:
        """Rebuild a classifier from :meth:`state`.

        Raises:
            InputDataError: If ``d`` is not such a state (a ``ValueError``).
        """
        if d.get("format") != "torchsym.GPSymbolClassifier/1":
            raise InputDataError("not a GPSymbolClassifier state")
        c = d["config"]
        clf = cls._from_config(c, d["loc"], d["scale"])
        X, y = d["train_X"], d["train_y"]
        clf._train_X, clf._train_y = X, y
        Z = clf._standardize(X)
        # the inducing points as saved (a greedy-variance subset beyond max_inducing labels)
        inducing = d["gp"].get("variational_strategy.inducing_points", Z)
        clf._exact = inducing.shape[-2] == Z.shape[-2]
        clf.gp = VariationalGP(
            inducing,
            clf._lengthscale(Z),
            c["outputscale"],
            c["learn_hyperparameters"],
            c["jitter"],
        ).to(Z)
        clf.gp.load_state_dict(d["gp"])
        if clf._learns_noise:  # the learned rates, batch
            clf.likelihood.set_learned(d["label_noise"])  # type: ignore[operator]
        clf.gp.eval()
        clf.likelihood.eval()
        clf._cache = None
        return clf
