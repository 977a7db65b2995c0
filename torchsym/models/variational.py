"""The GPyTorch model behind :class:`~torchsym.models.GPSymbolClassifier`, and its RBF kernel.

:class:`VariationalGP` is a GPyTorch :class:`~gpytorch.models.ApproximateGP` with a whitened
:class:`~gpytorch.variational.VariationalStrategy` over given inducing points, a zero mean and a
scaled ARD RBF kernel whose hyperparameters are fixed or learned under Gamma priors; the
classifier fits its variational parameters (:mod:`torchsym.models.newton` or Adam) and reads
them. :func:`rbf` is the kernel as one matrix product, the classifier's fast path; :func:`adam`
runs Adam on an objective, :func:`learned_objective` is the ELBO with the hyperparameters'
log priors; :func:`whitened_elbo` is the fixed-kernel ELBO Adam ascends when they are fixed.
"""

from __future__ import annotations

from collections.abc import Callable

import gpytorch
import torch
from gpytorch.distributions import MultivariateNormal
from torch import Tensor

from torchsym.models.link import Link
from torchsym.models.noise import flip_log_likelihood

__all__ = ["VariationalGP", "adam", "learned_objective", "rbf", "whitened_elbo"]


def rbf(A: Tensor, B: Tensor, log_s2: Tensor) -> Tensor:
    """``exp(log_s2 - |a - b|^2 / 2)`` for inputs already divided by the lengthscales.

    ``-|a - b|^2 / 2 + log s2 = a.b - (|a|^2 / 2 - log s2) - |b|^2 / 2``: one matrix product (a
    shared 2-D input meets all batch members in one product, not a copy per member), then
    passes in place, capped at ``log s2`` (the value at ``a = b``) against round-off.

    Args:
        A: ``batch x N x d`` or ``N x d``.
        B: ``batch x K x d`` or ``K x d``.
        log_s2: Log output scale, broadcastable to ``batch x 1 x 1``.

    Returns:
        ``batch x N x K``.
    """
    t = (A @ B.transpose(-1, -2)) - (0.5 * (A * A).sum(-1, keepdim=True) - log_s2)
    t.sub_(0.5 * (B * B).sum(-1).unsqueeze(-2))
    return t.clamp_(max=log_s2).exp_()


class VariationalGP(gpytorch.models.ApproximateGP):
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
        """The prior ``N(0, k(x, x))`` at inputs ``x`` (``batch x N x d``)."""
        return MultivariateNormal(self.mean_module(x), self.covar_module(x))


def whitened_elbo(
    m: Tensor,
    chol: Tensor,
    W: Tensor,
    d: Tensor,
    y: Tensor,
    quadrature: tuple[Tensor, Tensor],
    label_noise: float | Tensor = 0.0,
) -> Tensor:
    """The fixed-kernel ELBO of ``q(u) = N(m, C C^T)`` (whitened), summed over the labels.

    ``q(f) = N(W^T m, W^T S W + D)`` at the training inputs; the expected log-likelihood as
    ``BernoulliLikelihood.expected_log_prob`` computes it, Gauss-Hermite quadrature (GPyTorch's
    own nodes and weights) of ``log Phi((2y - 1) f)``, with torch's ``log_ndtr`` in place of
    GPyTorch's ``log_normal_cdf`` (the same function, several times faster under autograd); with
    label noise the flip likelihood's log (:func:`~torchsym.models.noise.flip_log_likelihood`,
    differentiable in a tensor ``eps``). The KL term is that of ``N(m, S)`` from ``N(0, I)``.

    Args:
        m: Whitened variational mean, ``batch x M``.
        chol: Its Cholesky factor (the lower triangle is used), ``batch x M x M``.
        W: ``L^{-1} K_{Zx}``, ``batch x M x n``.
        d: Prior variance the inducing points leave at the inputs, ``batch x n`` (or
            broadcastable).
        y: Labels in {0, 1}, ``batch x n``.
        quadrature: Gauss-Hermite ``(nodes, weights / sqrt(pi))``, each ``Q``.
        label_noise: The flip rate, a float or broadcastable to ``batch x n``.

    Returns:
        The ELBO, ``batch``, differentiable in ``m``, ``chol`` and a tensor ``label_noise``.
    """
    C = torch.tril(chol)
    M = m.shape[-1]
    Wt = W.transpose(-1, -2)  # L itself when the inducing points are the training inputs
    mean = (Wt @ m.unsqueeze(-1)).squeeze(-1)
    WtC = Wt @ C
    var = (WtC * WtC).sum(-1) + d
    sign = 2.0 * y - 1.0
    nodes, weights = quadrature
    shape = (-1,) + (1,) * mean.dim()
    fs = torch.sqrt(2.0 * var) * nodes.reshape(shape) + mean
    log_lik = flip_log_likelihood(torch.special.log_ndtr(fs * sign), label_noise)
    ell = (weights.reshape(shape) * log_lik).sum(0)
    diag = torch.diagonal(C, dim1=-2, dim2=-1)
    kl = 0.5 * ((C * C).sum((-1, -2)) + (m * m).sum(-1) - M - 2 * diag.abs().log().sum(-1))
    return ell.sum(-1) - kl


def learned_objective(
    gp: VariationalGP, likelihood: gpytorch.likelihoods.Likelihood, X: Tensor, y: Tensor
) -> Callable[[], Tensor]:
    """The ELBO of learned hyperparameters: summed over members, with their log priors once.

    Per member the likelihood and KL terms of GPyTorch's ``VariationalELBO``; the log prior of
    every member's hyperparameters is added once (``VariationalELBO`` would add the sum over all
    members' priors to each member's ELBO, counting them ``R`` times in a batch).

    Args:
        gp: The model.
        likelihood: Its Bernoulli likelihood.
        X: Standardised training inputs, ``batch x n x d``.
        y: Labels, ``batch x n``.

    Returns:
        A function of no arguments giving the scalar objective (per label).
    """
    n = y.shape[-1]
    mll = gpytorch.mlls.VariationalELBO(likelihood, gp, num_data=n, combine_terms=False)

    def objective() -> Tensor:
        ell, kl = mll(gp(X), y)[:2]
        log_prior = sum(
            prior.log_prob(closure(module)).sum()
            for _, module, prior, closure, _ in gp.named_priors()
        )
        return (ell - kl).sum() + log_prior / n

    return objective


def adam(
    gp: VariationalGP,
    likelihood: gpytorch.likelihoods.Likelihood,
    objective: Callable[[], Tensor],
    iterations: int,
    lr: float,
) -> None:
    """Maximise ``objective`` over the trainable parameters of the model and likelihood by Adam.

    The model and likelihood are in train mode during the steps and in eval mode after.

    Args:
        gp: The model (its parameters with ``requires_grad`` are optimised).
        likelihood: Its likelihood (its trainable parameters too: a learned flip rate).
        objective: A function of no arguments giving a scalar to maximise.
        iterations: Adam steps.
        lr: Learning rate.
    """
    gp.train()
    likelihood.train()
    params = [p for p in (*gp.parameters(), *likelihood.parameters()) if p.requires_grad]
    opt = torch.optim.Adam(params, lr=lr)
    for _ in range(iterations):
        opt.zero_grad(set_to_none=True)
        loss = -objective()
        loss.backward()
        opt.step()
    gp.eval()
    likelihood.eval()
