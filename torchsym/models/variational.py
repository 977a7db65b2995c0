"""The GPyTorch model behind :class:`~torchsym.models.GPSymbolClassifier`, and its RBF kernel.

:class:`VariationalGP` is a GPyTorch :class:`~gpytorch.models.ApproximateGP` with a whitened
:class:`~gpytorch.variational.VariationalStrategy` over given inducing points, a zero mean and a
scaled ARD RBF kernel whose hyperparameters are fixed or learned under Gamma priors; the
classifier fits its variational parameters (:mod:`torchsym.models.newton` or Adam) and reads
them. :func:`rbf` is the kernel as one matrix product, the classifier's fast path; :func:`adam`
runs Adam on an objective, :func:`learned_objective` is the ELBO with the hyperparameters'
log priors.
"""

from __future__ import annotations

from collections.abc import Callable

import gpytorch
import torch
from gpytorch.distributions import MultivariateNormal
from torch import Tensor

from torchsym.models.link import Link

__all__ = ["VariationalGP", "adam", "learned_objective", "rbf"]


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
    """Maximise ``objective`` over the model's trainable parameters by Adam steps.

    The model and likelihood are in train mode during the steps and in eval mode after.

    Args:
        gp: The model (its parameters with ``requires_grad`` are optimised).
        likelihood: Its likelihood.
        objective: A function of no arguments giving a scalar to maximise.
        iterations: Adam steps.
        lr: Learning rate.
    """
    gp.train()
    likelihood.train()
    params = [p for p in gp.parameters() if p.requires_grad]
    opt = torch.optim.Adam(params, lr=lr)
    for _ in range(iterations):
        opt.zero_grad(set_to_none=True)
        loss = -objective()
        loss.backward()
        opt.step()
    gp.eval()
    likelihood.eval()
