"""The flip likelihood (label noise): its numerics, both fits, a learned rate, and its door."""

import math

import gpytorch
import numpy as np
import pytest
import torch
from scipy import integrate, stats
from torch.testing import assert_close

from tests.torchsym.models.references import long_adam_fit
from torchsym.errors import InputDataError, NotFittedError
from torchsym.models import GPSymbolClassifier, GPyTorchPosterior, ProbitScaledPosterior
from torchsym.models.link import likelihood_link
from torchsym.models.newton import expected_log_likelihood, expected_log_phi, fit_sites
from torchsym.models.noise import (
    MAX_LEARNED_NOISE,
    FlipBernoulliLikelihood,
    check_label_noise,
    flip_log_likelihood,
    flip_probability,
    model_label_noise,
)

F64 = torch.float64


def _problem(n=15, d=2, batch=(), seed=0, flip=0.15, dtype=F64):
    """Labels of ``x0 > 0`` with a share ``flip`` of them flipped."""
    g = torch.Generator().manual_seed(seed)
    X = torch.randn(*batch, n, d, generator=g, dtype=dtype)
    y = (X[..., 0] > 0).to(dtype)
    wrong = torch.rand(*batch, n, generator=g) < flip
    return X, torch.where(wrong, 1 - y, y)


def _quadrature():
    q = GPSymbolClassifier().likelihood.quadrature
    return q.locations.to(F64), q.weights.to(F64) / math.sqrt(math.pi)


def _elbo(clf, y):
    """The classifier's ELBO (a sum over labels) at its current fit."""
    Z = clf.gp.variational_strategy.inducing_points
    with torch.no_grad():
        return clf.elbo_fixed(clf._chol(Z), y) * y.shape[-1]


# --------------------------------------------------------------------------- numerics
@pytest.mark.parametrize(
    ("value", "want"), [(0, 0.0), (0.1, 0.1), ("0.2", 0.2), ("learn", "learn")]
)
def test_check_label_noise_accepts_flip_rates_and_learn(value, want):
    assert check_label_noise(value) == want


@pytest.mark.parametrize("value", [-0.1, 0.5, 0.7, "x", True, math.nan, None])
def test_check_label_noise_names_the_argument(value):
    with pytest.raises(InputDataError, match=r"^my_arg must be a flip rate in \[0, 0.5\)"):
        check_label_noise(value, "my_arg")
    with pytest.raises(InputDataError, match="label_noise must be a flip rate"):
        GPSymbolClassifier(label_noise=value)


@pytest.mark.parametrize("eps", [0.01, 0.1, 0.3])
def test_flip_log_likelihood_is_the_log_of_the_flipped_probability(eps):
    t = torch.linspace(-40.0, 9.0, 200, dtype=F64)
    got = flip_log_likelihood(torch.special.log_ndtr(t), eps)
    want = torch.log(eps + (1 - 2 * eps) * torch.special.ndtr(t))
    assert_close(got, want, rtol=1e-13, atol=1e-15)
    as_tensor = flip_log_likelihood(torch.special.log_ndtr(t), torch.tensor(eps, dtype=F64))
    assert_close(as_tensor, want, rtol=1e-13, atol=1e-15)
    assert_close(flip_probability(torch.special.ndtr(t), eps), want.exp(), rtol=1e-13, atol=0)


def test_zero_noise_passes_the_probit_values_through_untouched():
    t = torch.linspace(-5.0, 5.0, 11, dtype=F64)
    log_cdf = torch.special.log_ndtr(t)
    assert flip_log_likelihood(log_cdf, 0.0) is log_cdf
    assert flip_probability(t, 0.0) is t
    g = torch.Generator().manual_seed(0)
    mean = 3 * torch.randn(30, generator=g, dtype=F64)
    var = 0.01 + 10 * torch.rand(30, generator=g, dtype=F64)
    sign = torch.where(torch.rand(30, generator=g) > 0.5, 1.0, -1.0).to(F64)
    for a, b in zip(
        expected_log_likelihood(mean, var, sign, *_quadrature(), 0.0),
        expected_log_phi(mean, var, sign, *_quadrature()),
        strict=True,
    ):
        assert torch.equal(a, b)


@pytest.mark.parametrize("eps", [0.05, 0.3, "per member"])
def test_expected_log_likelihood_derivatives_match_autograd(eps):
    """Both derivatives are the quadrature's own, for a float or a per-member rate."""
    g = torch.Generator().manual_seed(1)
    mean = (4 * torch.randn(5, 8, generator=g, dtype=F64)).requires_grad_()
    var = (0.01 + 10 * torch.rand(5, 8, generator=g, dtype=F64)).requires_grad_()
    sign = torch.where(torch.rand(5, 8, generator=g) > 0.5, 1.0, -1.0).to(F64)
    if eps == "per member":
        eps = 0.4 * torch.rand(5, 1, generator=g, dtype=F64)
    e, de_dmean, de_dvar = expected_log_likelihood(mean, var, sign, *_quadrature(), eps)
    gm, gv = torch.autograd.grad(e.sum(), (mean, var))
    assert_close(de_dmean, gm, rtol=1e-10, atol=1e-12)
    assert_close(de_dvar, gv, rtol=1e-10, atol=1e-12)
    # not log-concave: labels far on the wrong side have de/dvar > 0
    assert (de_dvar > 0).any() and (de_dvar < 0).any()


def test_expected_log_likelihood_matches_adaptive_quadrature():
    """The Gauss-Hermite value against scipy's adaptive quadrature of the same integral."""
    eps = 0.1
    for m, v, s in [(0.3, 0.5, 1.0), (-1.5, 1.0, 1.0), (2.0, 0.8, -1.0), (0.0, 0.2, -1.0)]:
        e, _, _ = expected_log_likelihood(
            torch.tensor([m], dtype=F64), torch.tensor([v], dtype=F64),
            torch.tensor([s], dtype=F64), *_quadrature(), eps,
        )  # fmt: skip
        want, _ = integrate.quad(
            lambda f, m=m, v=v, s=s: (
                stats.norm.pdf(f, m, math.sqrt(v))
                * math.log(eps + (1 - 2 * eps) * stats.norm.cdf(s * f))
            ),
            -30,
            30,
            epsabs=1e-13,
        )
        assert_close(float(e), want, rtol=1e-6, atol=1e-9)


# --------------------------------------------------------------------------- fits
@pytest.mark.parametrize("fit_method", ["newton", "adam"])
def test_zero_noise_is_the_probit_classifier_exactly(fit_method):
    X, y = _problem(n=12, batch=(2,), seed=2)
    a = GPSymbolClassifier(fit_method=fit_method, iterations=30).fit(X, y)
    b = GPSymbolClassifier(fit_method=fit_method, iterations=30, label_noise=0.0).fit(X, y)
    assert type(b.likelihood) is gpytorch.likelihoods.BernoulliLikelihood
    Xt = _problem(n=20, seed=3)[0]
    for u, w in zip(a.marginals(Xt), b.marginals(Xt), strict=True):
        assert torch.equal(u, w)
    assert b.label_noise == 0.0


@pytest.mark.parametrize("seed", [0, 1])
def test_newton_reaches_the_flip_elbo_of_a_long_adam_run_with_negative_sites(seed):
    X, y = _problem(n=14, batch=(3,), seed=seed, flip=0.2)
    newton = GPSymbolClassifier(lengthscale=1.0, outputscale=16.0, label_noise=0.1).fit(X, y)
    assert newton.last_fit.converged
    assert (newton.last_fit.lam < 0).any()  # an answer on the wrong side widens the posterior
    e_newton, e_adam = _elbo(newton, y), _elbo(long_adam_fit(X, y, label_noise=0.1), y)
    assert_close(e_newton, e_adam, rtol=1e-6, atol=0)
    assert (e_adam <= e_newton + 1e-6 * e_newton.abs()).all()
    assert_close(newton.last_fit.elbo, e_newton, rtol=1e-12, atol=1e-12)


def test_the_noisy_fixed_point_is_stationary():
    """At the optimum the flip ELBO's gradient in (m, chol S) vanishes (autograd)."""
    X, y = _problem(n=12, seed=3, flip=0.2)
    clf = GPSymbolClassifier(lengthscale=1.0, outputscale=16.0, tolerance=1e-9, label_noise=0.2)
    clf.fit(X, y)
    vd = clf.gp.variational_strategy._variational_distribution
    L = clf._chol(clf.gp.variational_strategy.inducing_points)
    m = torch.nn.Parameter(vd.variational_mean.detach())
    C = torch.nn.Parameter(vd.chol_variational_covar.detach())
    vd.variational_mean, vd.chol_variational_covar = m, C
    gm, gc = torch.autograd.grad(clf.elbo_fixed(L, y) * y.shape[-1], (m, C))
    assert gm.abs().max() < 1e-5
    assert torch.tril(gc).abs().max() < 1e-5


def test_fit_sites_with_noise_never_decreases_the_elbo():
    X, y = _problem(n=15, batch=(4,), seed=6, flip=0.2)
    clf = GPSymbolClassifier(lengthscale=1.0, outputscale=16.0).fit(X, y)
    Z = clf.gp.variational_strategy.inducing_points
    W, d = clf._projection(clf._chol(Z), Z)
    previous = None
    for budget in (1, 2, 3, 5, 8, 13):
        for learn in (False, True):
            res = fit_sites(
                W, d, y, _quadrature(), tol=1e-300, max_iterations=budget,
                label_noise=0.1, learn_noise=learn,
            )  # fmt: skip
            assert res.iterations == budget and not res.converged
            assert (res.label_noise is not None) == learn
        if previous is not None:
            assert (res.elbo >= previous - 1e-12 * previous.abs()).all()
        previous = res.elbo


def test_the_learned_rate_maximises_the_elbo():
    """Per member: the learned ELBO is that of a fit at the learned rate, and a fit at a nudged
    rate, started from the learned solution, does no better (the ELBO is not concave, so
    this is a local maximum); Adam from the same start learns the same rate."""
    X, y = _problem(n=16, batch=(3,), seed=4, flip=0.2)
    kw = {"lengthscale": 1.0, "outputscale": 16.0}
    learned = GPSymbolClassifier(**kw, label_noise="learn").fit(X, y)
    eps, res = learned.label_noise, learned.last_fit
    assert eps.shape == (3,) and res.converged
    assert ((eps >= 0) & (eps <= MAX_LEARNED_NOISE)).all() and (eps > 0).any()
    Z = learned.gp.variational_strategy.inducing_points
    W, d = learned._projection(learned._chol(Z), Z)
    at = fit_sites(W, d, y, _quadrature(), lam=res.lam, m=res.m, label_noise=eps)
    assert_close(at.elbo, res.elbo, rtol=1e-9, atol=0)
    for step in (-3e-3, 3e-3):  # small: the fit a nudge further may jump to another branch
        nudged = (eps + step).clamp(0, MAX_LEARNED_NOISE)
        near = fit_sites(W, d, y, _quadrature(), lam=res.lam, m=res.m, label_noise=nudged)
        assert (near.elbo <= res.elbo + 1e-9 * res.elbo.abs()).all()
    adam = long_adam_fit(X, y, 6000, label_noise="learn")
    assert_close(adam.label_noise, eps, atol=2e-3, rtol=0)
    assert_close(_elbo(adam, y), res.elbo, rtol=1e-5, atol=0)


def test_a_learned_rate_warm_starts_an_extending_fit(monkeypatch):
    """An extending fit starts from the previous fit's rates (and sites) and reaches the cold
    fit's optimum."""
    X, y = _problem(n=16, batch=(2,), seed=5, flip=0.2)
    kw = {"lengthscale": 1.0, "outputscale": 16.0, "label_noise": "learn"}
    clf = GPSymbolClassifier(**kw).fit(X[:, :15], y[:, :15])
    before = clf.label_noise
    starts = []
    original = FlipBernoulliLikelihood.start

    def spy(self, batch_shape, like, previous):
        starts.append(previous)
        original(self, batch_shape, like, previous)

    monkeypatch.setattr(FlipBernoulliLikelihood, "start", spy)
    clf.fit(X, y)
    cold = GPSymbolClassifier(**kw).fit(X, y)
    assert torch.equal(starts[0], before) and starts[1] is None
    assert_close(clf.label_noise, cold.label_noise, atol=1e-5, rtol=0)
    assert_close(clf.last_fit.elbo, cold.last_fit.elbo, rtol=1e-8, atol=0)


def test_learned_hyperparameters_learn_the_rate_too():
    X, y = _problem(n=14, seed=6, flip=0.25)
    clf = GPSymbolClassifier(learn_hyperparameters=True, label_noise="learn", iterations=60)
    clf.fit(X, y)
    eps = clf.label_noise
    assert eps.shape == () and 0 < float(eps) < MAX_LEARNED_NOISE
    assert abs(float(eps) - 0.05) > 1e-3  # it moved from where it started


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_noisy_fit_in_either_dtype(dtype):
    X, y = _problem(n=15, seed=7, dtype=dtype)
    clf = GPSymbolClassifier(lengthscale=1.0, label_noise=0.1).fit(X, y)
    p = clf.predict_proba(X)
    assert p.dtype == dtype and clf.last_fit.converged
    ref = GPSymbolClassifier(lengthscale=1.0, label_noise=0.1).fit(X.double(), y.double())
    assert_close(p.double(), ref.predict_proba(X.double()), atol=3e-3, rtol=0)


# --------------------------------------------------------------------------- the likelihood
def test_the_gpytorch_likelihood_is_the_flip_likelihood():
    lik = FlipBernoulliLikelihood(0.1)
    assert likelihood_link(lik) == "probit" and lik.label_noise == 0.1
    mean = torch.tensor([[-1.0, 0.5, 2.0]], dtype=F64)
    var = torch.tensor([[0.3, 1.0, 4.0]], dtype=F64)
    dist = gpytorch.distributions.MultivariateNormal(mean, torch.diag_embed(var))
    y = torch.tensor([[1.0, 0.0, 1.0]], dtype=F64)
    want, _, _ = expected_log_likelihood(mean, var, 2 * y - 1, *_quadrature(), 0.1)
    assert_close(lik.expected_log_prob(y, dist), want, rtol=1e-12, atol=1e-14)
    p = flip_probability(torch.special.ndtr(mean / torch.sqrt(1 + var)), 0.1)
    assert_close(lik.marginal(dist).probs, p, rtol=1e-12, atol=0)
    assert_close(lik(torch.zeros(2, dtype=F64)).probs, torch.full((2,), 0.5, dtype=F64))


def test_save_load_and_clone_keep_the_noise(tmp_path):
    X, y = _problem(n=12, batch=(2,), seed=8, flip=0.2)
    clf = GPSymbolClassifier(label_noise="learn").fit(X, y)
    clf.save(tmp_path / "c.pt")
    back = GPSymbolClassifier.load(tmp_path / "c.pt")
    assert_close(back.label_noise, clf.label_noise, rtol=1e-12, atol=1e-15)
    Xt = _problem(n=9, seed=9)[0]
    assert_close(back.predict_proba(Xt), clf.predict_proba(Xt), rtol=0, atol=0)
    fixed = GPSymbolClassifier(label_noise=0.2).fit(X, y)
    fixed.save(tmp_path / "f.pt")
    assert GPSymbolClassifier.load(tmp_path / "f.pt").label_noise == 0.2
    assert fixed.clone_unfitted().config["label_noise"] == 0.2
    fresh = clf.clone_unfitted()
    with pytest.raises(NotFittedError, match="label_noise='learn' is learned by fit"):
        _ = fresh.label_noise


# --------------------------------------------------------------------------- the door
class _Plain:
    pass


def test_model_label_noise_reads_the_model_then_its_likelihood_else_zero():
    assert model_label_noise(_Plain()) == 0.0
    m = _Plain()
    m.label_noise = 0.2
    assert model_label_noise(m) == 0.2
    assert model_label_noise(ProbitScaledPosterior(m)) == 0.2  # the adapter passes it on
    w = _Plain()
    w.likelihood = FlipBernoulliLikelihood(0.05)
    assert model_label_noise(w) == 0.05
    gp = GPSymbolClassifier().fit(*_problem(n=5, seed=1)).gp
    gp.likelihood = FlipBernoulliLikelihood(0.15)
    assert model_label_noise(GPyTorchPosterior(gp)) == 0.15
    t = _Plain()
    t.label_noise = torch.tensor([0.0, 0.3], dtype=F64)
    assert_close(model_label_noise(t), t.label_noise)
    for bad in (0.6, "learn", torch.tensor([0.1, 0.7])):
        t.label_noise = bad
        with pytest.raises(InputDataError, match=r"_Plain\.label_noise"):
            model_label_noise(t)


def test_the_learned_rate_is_an_estimate_that_grows_with_the_flips():
    """Many labels, a known flip rate: the learned one is near it (seeded, 1 positive start)."""
    g = torch.Generator().manual_seed(11)
    X = torch.randn(4, 200, 1, generator=g, dtype=F64)
    y = (X[..., 0] > 0).to(F64)
    rates = torch.tensor([0.0, 0.05, 0.1, 0.2], dtype=F64)
    wrong = torch.rand(4, 200, generator=g, dtype=F64) < rates[:, None]
    clf = GPSymbolClassifier(lengthscale=2.0, outputscale=4.0, label_noise="learn")
    eps = clf.fit(X, torch.where(wrong, 1 - y, y)).label_noise
    assert (eps.diff() > 0).all()
    assert_close(eps, wrong.double().mean(-1), atol=0.04, rtol=0)
    assert np.isfinite(eps.numpy()).all()
