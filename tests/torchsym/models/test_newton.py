"""The Newton fit of the fixed-kernel ELBO: against autograd, long Adam runs, and its contracts."""

import math

import pytest
import torch
from torch.testing import assert_close

from tests.torchsym.models.references import long_adam_fit
from torchsym.models import GPSymbolClassifier
from torchsym.models.newton import expected_log_phi, fit_sites

F64 = torch.float64


def _problem(n=15, d=2, batch=(), seed=0, noise=0.5, dtype=F64):
    g = torch.Generator().manual_seed(seed)
    X = torch.randn(*batch, n, d, generator=g, dtype=dtype)
    y = ((X[..., 0] + noise * torch.randn(*batch, n, generator=g, dtype=dtype)) > 0).to(dtype)
    return X, y


def _quadrature():
    q = GPSymbolClassifier().likelihood.quadrature
    return q.locations.to(F64), q.weights.to(F64) / math.sqrt(math.pi)


def test_expected_log_phi_derivatives_match_autograd_and_price():
    """Both derivatives are the quadrature's own (autograd); de/dvar is, up to the
    quadrature's error, E[d2 log Phi] / 2 (Price's theorem), negative."""
    g = torch.Generator().manual_seed(1)
    mean = (3 * torch.randn(40, generator=g, dtype=F64)).requires_grad_()
    var = (0.01 + 10 * torch.rand(40, generator=g, dtype=F64)).requires_grad_()
    sign = torch.where(torch.rand(40, generator=g) > 0.5, 1.0, -1.0).to(F64)
    e, de_dmean, de_dvar = expected_log_phi(mean, var, sign, *_quadrature())
    gm, gv = torch.autograd.grad(e.sum(), (mean, var))
    assert_close(de_dmean, gm, rtol=1e-10, atol=1e-12)
    assert_close(de_dvar, gv, rtol=1e-10, atol=1e-12)
    assert (de_dvar <= 0).all()
    x, w = _quadrature()
    t = (torch.sqrt(2 * var.detach())[None] * x[:, None] + mean.detach()[None]) * sign
    r = torch.exp(-0.5 * t * t - 0.5 * math.log(2 * math.pi) - torch.special.log_ndtr(t))
    price = 0.5 * (w[:, None] * (-r * (t + r))).sum(0)
    assert_close(de_dvar, price, rtol=2e-2, atol=1e-5)


def _adam_reference(X, y, steps=4000):
    """A long Adam run with a decaying step size: the optimum the old fit approached."""
    clf = long_adam_fit(X, y, steps)
    with torch.no_grad():
        return clf.elbo_fixed(clf._chol(clf.gp.variational_strategy.inducing_points), y)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_newton_reaches_the_elbo_of_a_long_adam_run(seed):
    X, y = _problem(n=12, batch=(3,), seed=seed)
    newton = GPSymbolClassifier(lengthscale=1.0, outputscale=16.0).fit(X, y)
    assert newton.fit_method == "newton" and newton.last_fit.converged
    Z = newton.gp.variational_strategy.inducing_points
    with torch.no_grad():
        e_newton = newton.elbo_fixed(newton._chol(Z), y)
    e_adam = _adam_reference(X, y)
    # the same ELBO to 1e-6 relative, and Adam never above the optimum beyond that
    assert_close(e_newton, e_adam, rtol=1e-6, atol=0)
    assert (e_adam <= e_newton + 1e-6 * e_newton.abs()).all()
    # the record's ELBO is the classifier's (a sum over labels)
    assert_close(newton.last_fit.elbo, e_newton * y.shape[-1], rtol=1e-12, atol=1e-12)


def test_the_fixed_point_is_stationary():
    """At the optimum the ELBO's gradient in (m, chol S) vanishes (autograd)."""
    X, y = _problem(n=10, seed=3)
    clf = GPSymbolClassifier(lengthscale=1.0, outputscale=16.0, tolerance=1e-9).fit(X, y)
    vd = clf.gp.variational_strategy._variational_distribution
    Z = clf.gp.variational_strategy.inducing_points
    L = clf._chol(Z)
    m = vd.variational_mean.detach().requires_grad_()
    C = vd.chol_variational_covar.detach().requires_grad_()
    vd.variational_mean, vd.chol_variational_covar = torch.nn.Parameter(m), torch.nn.Parameter(C)
    e = clf.elbo_fixed(L, y) * y.shape[-1]
    gm, gc = torch.autograd.grad(e, (vd.variational_mean, vd.chol_variational_covar))
    assert gm.abs().max() < 1e-5
    assert torch.tril(gc).abs().max() < 1e-5


def test_warm_start_from_the_previous_sites_takes_fewer_steps_and_agrees():
    X, y = _problem(n=20, seed=4)
    clf = GPSymbolClassifier(lengthscale=1.0, outputscale=16.0).fit(X[:19], y[:19])
    clf.fit(X, y)
    warm = clf.last_fit
    cold = GPSymbolClassifier(lengthscale=1.0, outputscale=16.0).fit(X, y).last_fit
    assert warm.iterations < cold.iterations
    assert_close(warm.elbo, cold.elbo, rtol=1e-10, atol=0)
    Xt = _problem(n=30, seed=5)[0]
    other = GPSymbolClassifier(lengthscale=1.0, outputscale=16.0).fit(X, y)
    assert_close(clf.predict_proba(Xt), other.predict_proba(Xt), atol=1e-5, rtol=0)


def test_fit_sites_never_decreases_the_elbo_and_reports_its_budget():
    X, y = _problem(n=15, batch=(4,), seed=6)
    clf = GPSymbolClassifier(lengthscale=1.0, outputscale=16.0).fit(X, y)
    Z = clf.gp.variational_strategy.inducing_points
    W, d = clf._projection(clf._chol(Z), Z)
    q = _quadrature()
    previous = None
    for budget in (1, 2, 3, 5, 8):
        res = fit_sites(W, d, y, q, tol=1e-300, max_iterations=budget)
        assert res.iterations == budget and not res.converged
        assert (res.lam >= 0).all()
        if previous is not None:
            assert (res.elbo >= previous - 1e-12 * previous.abs()).all()
        previous = res.elbo


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_newton_fit_in_either_dtype(dtype):
    X, y = _problem(n=15, seed=7, dtype=dtype)
    clf = GPSymbolClassifier(lengthscale=1.0, outputscale=16.0).fit(X, y)
    p = clf.predict_proba(X)
    assert p.dtype == dtype
    assert clf.last_fit.converged
    ref = GPSymbolClassifier(lengthscale=1.0, outputscale=16.0).fit(X.double(), y.double())
    assert_close(p.double(), ref.predict_proba(X.double()), atol=1e-3, rtol=0)


def test_newton_needs_fixed_hyperparameters():
    with pytest.raises(ValueError, match="fit_method='newton' needs fixed hyperparameters"):
        GPSymbolClassifier(learn_hyperparameters=True, fit_method="newton")
    with pytest.raises(ValueError, match="fit_method must be"):
        GPSymbolClassifier(fit_method="lbfgs")
    assert GPSymbolClassifier(learn_hyperparameters=True).fit_method == "adam"
    assert GPSymbolClassifier().fit_method == "newton"


@pytest.mark.parametrize("name", ["max_iterations", "max_halvings"])
def test_fit_sites_refuses_an_empty_budget(name):
    X, y = _problem(n=5, seed=8)
    clf = GPSymbolClassifier(lengthscale=1.0, outputscale=4.0).fit(X, y)
    Z = clf.gp.variational_strategy.inducing_points
    W, d = clf._projection(clf._chol(Z), Z)
    with pytest.raises(ValueError, match=f"fit_sites: {name} must be at least 1, got 0"):
        fit_sites(W, d, y, _quadrature(), **{name: 0})
