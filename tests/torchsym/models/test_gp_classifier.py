"""The GP symbol classifier against GPyTorch's own computations, and its contracts.

Its LatentPosterior contract at large is checked by torchsym.testing's conformance case
(tests/torchsym/testing/test_conformance.py); here: the numbers against GPyTorch, fitting,
persistence, errors, and the lazily factorised posterior.
"""

import collections
import math
import pickle

import gpytorch
import pytest
import torch
from torch.testing import assert_close

from torchsym.errors import InputDataError, NotFittedError, TorchsymError
from torchsym.models import GPSymbolClassifier, PosteriorCovariance

F64 = torch.float64


def _data(n=20, d=2, batch=(), seed=0, dtype=F64):
    g = torch.Generator().manual_seed(seed)
    X = torch.randn(*batch, n, d, generator=g, dtype=dtype)
    w = torch.linspace(1.0, -0.5, d, dtype=dtype)
    y = ((X @ w) > 0.1).to(dtype)
    return X, y


def _test_points(n=15, d=2, batch=(), seed=99):
    g = torch.Generator().manual_seed(seed)
    return 1.5 * torch.randn(*batch, n, d, generator=g, dtype=F64)


@pytest.fixture(scope="module")
def fitted():
    X, y = _data(n=20)
    return GPSymbolClassifier(iterations=60).fit(X, y)


@pytest.fixture(scope="module")
def fitted_batch():
    X, y = _data(n=12, batch=(3,), seed=4)
    return GPSymbolClassifier(iterations=40).fit(X, y)


def _gpytorch_posterior(clf, X):
    with torch.no_grad():
        return clf.gp(clf._standardize(X))


# ------------------------------------------------------------------ against GPyTorch
@pytest.mark.parametrize("which", ["single", "batch"])
def test_posterior_equals_gpytorch_eval(fitted, fitted_batch, which):
    clf = fitted if which == "single" else fitted_batch
    batch = () if which == "single" else (3,)
    X = _test_points(batch=batch)
    assert not clf.gp.training
    ref = _gpytorch_posterior(clf, X)
    mean, var = clf.marginals(X)
    assert mean.shape == var.shape == (*batch, 15)
    assert_close(mean, ref.mean, atol=1e-10, rtol=0)
    assert_close(var, ref.variance, atol=1e-10, rtol=1e-8)
    post = clf.posterior(X)
    assert isinstance(post, gpytorch.distributions.MultivariateNormal)
    assert post.event_shape == (15,) and post.batch_shape == batch
    assert_close(post.mean, ref.mean, atol=1e-10, rtol=0)
    jitter = clf.config["jitter"]
    # GPyTorch adds the jitter on the diagonal; posterior() does the same
    assert_close(post.covariance_matrix, ref.covariance_matrix.to_dense(), atol=1e-10, rtol=1e-8)
    cross = clf.cross_covariance(X, X)
    eye = torch.eye(15, dtype=F64)
    assert_close(cross + jitter * eye, ref.covariance_matrix.to_dense(), atol=1e-10, rtol=1e-8)


def test_posterior_on_the_training_inputs(fitted):
    X = fitted.train_X
    ref = _gpytorch_posterior(fitted, X)
    mean, var = fitted.marginals(X)
    assert_close(mean, ref.mean, atol=1e-10, rtol=0)
    assert_close(var, ref.variance, atol=1e-10, rtol=1e-8)


def _gpytorch_elbo(clf, y):
    clf.gp.train()
    clf.likelihood.train()
    try:
        Z = clf.gp.variational_strategy.inducing_points
        mll = gpytorch.mlls.VariationalELBO(clf.likelihood, clf.gp, num_data=y.shape[-1])
        with torch.no_grad():
            return mll(clf.gp(Z), y)
    finally:
        clf.gp.eval()
        clf.likelihood.eval()


@pytest.mark.parametrize(
    ("outputscale", "iterations"),
    [
        (4.0, 1),
        (4.0, 80),
        (16.0, 80),
        (16.0, 1),
    ],
)
@pytest.mark.parametrize("batch", [(), (3,)])
def test_elbo_fixed_equals_gpytorch_variational_elbo(outputscale, iterations, batch):
    X, y = _data(n=15, batch=batch, seed=2)
    clf = GPSymbolClassifier(
        lengthscale=1.0, outputscale=outputscale, iterations=iterations, fit_method="adam"
    )
    clf.fit(X, y)
    Z = clf.gp.variational_strategy.inducing_points
    with torch.no_grad():
        fast = clf.elbo_fixed(clf._chol(Z), y)
    ref = _gpytorch_elbo(clf, y)
    assert fast.shape == ref.shape == batch
    assert_close(fast, ref, rtol=1e-4, atol=1e-8)
    # and the modes are restored: predictions still equal GPyTorch's eval posterior
    assert not clf.gp.training and not clf.likelihood.training
    Xt = _test_points(batch=batch)
    assert_close(clf.marginals(Xt)[0], _gpytorch_posterior(clf, Xt).mean, atol=1e-10, rtol=0)


@pytest.mark.parametrize(
    "outputscale",
    [
        1.0,
        4.0,
        16.0,
        100.0,
    ],
)
def test_elbo_fixed_at_the_prior(outputscale):
    """Before any step (lr 0) q(u) is N(0, I): the KL term is zero and the ELBO per point is
    E log Phi(f), f ~ N(0, s2 + jitter), the same for every label; the exact integral (scipy)
    and GPyTorch's value agree with it."""
    scipy_integrate = pytest.importorskip("scipy.integrate")
    special = pytest.importorskip("scipy.special")
    X, y = _data(n=10, seed=3)
    clf = GPSymbolClassifier(outputscale=outputscale, iterations=1, lr=0.0, fit_method="adam").fit(
        X, y
    )
    Z = clf.gp.variational_strategy.inducing_points
    with torch.no_grad():
        e = clf.elbo_fixed(clf._chol(Z), y)
    sd = math.sqrt(outputscale + clf.config["jitter"])
    exact, _ = scipy_integrate.quad(
        lambda f: (
            special.log_ndtr(f) * math.exp(-0.5 * (f / sd) ** 2) / (sd * math.sqrt(2 * math.pi))
        ),
        -math.inf,
        math.inf,
        epsabs=1e-12,
        limit=500,
    )
    assert e.item() < math.log(0.5)  # Jensen
    # the fast path uses GPyTorch's own 20-point Gauss-Hermite nodes with the exact log Phi
    # (torch's log_ndtr); GPyTorch's VariationalELBO uses an approximate log Phi, off by up
    # to 5e-5 near f = -2, so the two differ by up to 3e-4 relative (s2 = 1). The quadrature
    # itself is off the exact integral by < 1e-6 (s2 <= 4) to ~1e-3 (s2 = 100), relative
    assert_close(e, _gpytorch_elbo(clf, y), rtol=5e-4, atol=1e-9)
    if outputscale <= 4.0:
        assert_close(e.item(), exact, rtol=2e-6, atol=0)
    assert_close(e.item(), exact, rtol=2e-3, atol=0)


@pytest.mark.parametrize("which", ["single", "batch"])
def test_predict_proba_is_probit_of_scaled_mean(fitted, fitted_batch, which):
    clf = fitted if which == "single" else fitted_batch
    batch = () if which == "single" else (3,)
    X = _test_points(batch=batch)
    mean, var = clf.marginals(X)
    p = clf.predict_proba(X)
    assert p.shape == (*batch, 15)
    assert_close(p, torch.special.ndtr(mean / torch.sqrt(1 + var)), atol=0, rtol=0)
    assert ((p >= 0) & (p <= 1)).all()
    # GPyTorch's Bernoulli marginal of the eval posterior
    with torch.no_grad():
        ref = clf.likelihood(clf.gp(clf._standardize(X))).mean
    assert_close(p, ref, atol=1e-9, rtol=0)


# ------------------------------------------------------------------ learning
@pytest.mark.parametrize("d", [1, 2])
def test_learns_a_separable_problem(d):
    g = torch.Generator().manual_seed(10 + d)
    w = torch.tensor([1.0, -0.7][:d], dtype=F64)

    def sample(n):
        X = 2 * torch.rand(n, d, generator=g, dtype=F64) - 1
        return X, (X @ w > 0.1).to(F64)

    X, y = sample(30)
    assert 0 < y.sum() < 30
    clf = GPSymbolClassifier(lengthscale=0.5, iterations=100).fit(X, y)
    Xt, yt = sample(500)
    acc = ((clf.predict_proba(Xt) > 0.5).to(F64) == yt).to(F64).mean().item()
    assert acc > 0.9, acc
    train_acc = ((clf.predict_proba(X) > 0.5).to(F64) == y).to(F64).mean().item()
    assert train_acc > 0.9, train_acc


@pytest.mark.parametrize(("method", "atol"), [("adam", 1e-10), ("newton", 1e-5)])
def test_batched_fit_equals_independent_fits(method, atol):
    """Adam is elementwise and the batch members have disjoint parameters, so the gradient of
    the summed loss is each member's own gradient: the updates are the same. Newton's line
    search is per member, but a batch steps until every member has converged: a member alone
    stops sooner, within the tolerance."""
    X, y = _data(n=25, batch=(4,), seed=1)
    Xt = _test_points(n=30, batch=(4,))
    b = GPSymbolClassifier(iterations=60, fit_method=method).fit(X, y)
    assert b.batch_shape == (4,)
    pb = b.predict_proba(Xt)
    assert pb.shape == (4, 30)
    vb = b.gp.variational_strategy._variational_distribution
    for r in range(4):
        c = GPSymbolClassifier(iterations=60, fit_method=method).fit(X[r], y[r])
        assert c.batch_shape == ()
        assert_close(pb[r], c.predict_proba(Xt[r]), atol=atol, rtol=0)
        vc = c.gp.variational_strategy._variational_distribution
        assert_close(vb.variational_mean[r], vc.variational_mean, atol=10 * atol, rtol=0)
        assert_close(
            vb.chol_variational_covar[r], vc.chol_variational_covar, atol=10 * atol, rtol=0
        )


def test_batched_fit_of_identical_data_and_shared_inputs():
    X, y = _data(n=15, seed=5)
    b = GPSymbolClassifier(iterations=50).fit(X.expand(4, -1, -1), y.expand(4, -1))
    c = GPSymbolClassifier(iterations=50).fit(X, y)
    Xt = _test_points()
    # N x d inputs are shared by all R members
    pb = b.predict_proba(Xt)
    assert pb.shape == (4, 15)
    assert_close(pb, c.predict_proba(Xt).expand(4, -1), atol=1e-10, rtol=0)
    assert_close(b.predict_proba(Xt.expand(4, -1, -1)), pb, atol=1e-12, rtol=0)


def test_batched_learned_fit_equals_independent_fits():
    X, y = _data(n=25, batch=(4,), seed=1)
    Xt = _test_points(n=30, batch=(4,))
    b = GPSymbolClassifier(learn_hyperparameters=True, iterations=30).fit(X, y)
    pb = b.predict_proba(Xt)
    for r in range(4):
        c = GPSymbolClassifier(learn_hyperparameters=True, iterations=30).fit(X[r], y[r])
        assert_close(pb[r], c.predict_proba(Xt[r]), atol=1e-5, rtol=0)


def test_learned_batch_of_one_equals_unbatched():
    X, y = _data(n=20, seed=6)
    b = GPSymbolClassifier(learn_hyperparameters=True, iterations=30).fit(X[None], y[None])
    c = GPSymbolClassifier(learn_hyperparameters=True, iterations=30).fit(X, y)
    Xt = _test_points()
    assert_close(b.predict_proba(Xt)[0], c.predict_proba(Xt), atol=1e-8, rtol=0)


# ------------------------------------------------------------------ covariance
@pytest.mark.parametrize("which", ["single", "batch"])
def test_cross_covariance_diagonal_and_psd(fitted, fitted_batch, which):
    clf = fitted if which == "single" else fitted_batch
    batch = () if which == "single" else (3,)
    X = _test_points(n=40, batch=batch)
    jitter = clf.config["jitter"]
    _, var = clf.marginals(X)
    C = clf.cross_covariance(X, X)
    assert C.shape == (*batch, 40, 40)
    diag = torch.diagonal(C, dim1=-2, dim2=-1)
    # marginals() includes the jitter on the prior variance (as GPyTorch does), the
    # cross covariance does not: they differ by exactly the jitter
    assert_close(diag, var, atol=2 * jitter, rtol=0)
    assert_close(diag + jitter, var, atol=1e-10, rtol=1e-10)
    assert_close(C, C.transpose(-1, -2), atol=1e-10, rtol=1e-10)
    assert torch.linalg.eigvalsh(C).min() > -1e-8
    post = clf.posterior(X)
    assert torch.linalg.eigvalsh(post.covariance_matrix).min() > 0
    torch.linalg.cholesky(post.covariance_matrix)  # does not raise
    # cross covariance of two different sets: blocks of the joint
    X2 = _test_points(n=7, batch=batch, seed=5)
    joint = clf.cross_covariance(torch.cat([X, X2], -2), torch.cat([X, X2], -2))
    assert_close(clf.cross_covariance(X, X2), joint[..., :40, 40:], atol=1e-10, rtol=1e-10)


def test_marginals_do_not_depend_on_chunk_size(fitted, monkeypatch):
    X = _test_points(n=50)
    mean, var = fitted.marginals(X)
    monkeypatch.setattr(fitted, "chunk_size", 7)
    m2, v2 = fitted.marginals(X)
    assert_close(m2, mean, atol=1e-10, rtol=1e-10)
    assert_close(v2, var, atol=1e-10, rtol=1e-10)


# ------------------------------------------------------------------ persistence
@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"learn_hyperparameters": True, "iterations": 30},
        {"loc": torch.tensor([0.5, -0.5], dtype=F64), "scale": torch.tensor([2.0, 0.5], dtype=F64)},
        {"lengthscale": torch.tensor([0.5, 2.0])},
    ],
    ids=["default", "learned", "loc_scale", "ard"],
)
@pytest.mark.parametrize("batch", [(), (2,)])
def test_save_load_round_trip(tmp_path, kwargs, batch):
    X, y = _data(n=12, batch=batch, seed=7)
    clf = GPSymbolClassifier(**{"iterations": 40, **kwargs}).fit(X, y)
    path = tmp_path / "clf.pt"
    clf.save(path)
    raw = torch.load(path, weights_only=True)  # no pickled classes in the file
    assert isinstance(raw, dict) and raw["format"] == "torchsym.GPSymbolClassifier/1"
    back = GPSymbolClassifier.load(path)
    assert back.fitted
    assert back.config == clf.config
    assert back.batch_shape == clf.batch_shape
    assert_close(back.train_X, clf.train_X, atol=0, rtol=0)
    assert_close(back.train_y, clf.train_y, atol=0, rtol=0)
    Xt = _test_points(n=20, batch=batch)
    assert_close(back.predict_proba(Xt), clf.predict_proba(Xt), atol=0, rtol=0)
    m0, v0 = clf.marginals(Xt)
    m1, v1 = back.marginals(Xt)
    assert_close(m1, m0, atol=0, rtol=0)
    assert_close(v1, v0, atol=0, rtol=0)
    assert_close(
        back.gp.covar_module.base_kernel.lengthscale,
        clf.gp.covar_module.base_kernel.lengthscale,
        atol=0,
        rtol=0,
    )


@pytest.mark.parametrize(
    "content",
    [{"a": 1}, torch.ones(3), {"format": "something/else"}, [1, 2]],
    ids=["dict", "tensor", "other_format", "list"],
)
def test_load_of_a_non_classifier_file_raises(tmp_path, content):
    path = tmp_path / "other.pt"
    torch.save(content, path)
    with pytest.raises(ValueError, match="not a saved GPSymbolClassifier"):
        GPSymbolClassifier.load(path)


class _Pickled:
    pass


@pytest.mark.parametrize("kind", ["text", "pickled_class"])
def test_load_of_a_foreign_file_raises_value_error(tmp_path, kind):
    path = tmp_path / "other.pt"
    if kind == "text":
        path.write_text("not a checkpoint\n")
    else:
        torch.save(collections.OrderedDict(obj=_Pickled()), path)
    with pytest.raises(ValueError, match="not a saved GPSymbolClassifier"):
        GPSymbolClassifier.load(path)


def test_foreign_file_is_refused_without_running_code(tmp_path):
    """Whatever the exception type, weights_only refuses to unpickle arbitrary classes."""
    path = tmp_path / "other.pt"
    torch.save({"obj": _Pickled()}, path)
    with pytest.raises((ValueError, pickle.UnpicklingError, RuntimeError)):
        GPSymbolClassifier.load(path)


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_features_raise(fitted, bad):
    X, y = _data(n=10)
    X[3, 1] = bad
    with pytest.raises(ValueError, match=r"X contains NaN or inf \(first at index \[3, 1\]\)"):
        GPSymbolClassifier().fit(X, y)
    with pytest.raises(ValueError, match="X contains NaN or inf"):
        fitted.predict_proba(X)
    with pytest.raises(ValueError, match="X1 contains NaN or inf"):
        fitted.cross_covariance(X, X[:2].nan_to_num())
    with pytest.raises(ValueError, match="X2 contains NaN or inf"):
        fitted.cross_covariance(X[:2].nan_to_num(), X)


def test_wrong_feature_width_at_predict(fitted):
    X = _test_points(d=3)
    for method in (fitted.predict_proba, fitted.marginals, fitted.posterior):
        with pytest.raises(ValueError, match="X has feature dimension 3, expected 2"):
            method(X)
    with pytest.raises(ValueError, match="X2 has feature dimension 3, expected 2"):
        fitted.cross_covariance(_test_points(), X)
    with pytest.raises(ValueError, match=r"X must have shape"):
        fitted.predict_proba(torch.zeros(2, dtype=F64))


@pytest.mark.parametrize("label", [2.0, -1.0, 0.5, float("nan")])
def test_labels_outside_zero_one_raise(label):
    X, y = _data(n=10)
    y[4] = label
    with pytest.raises(ValueError, match="y must contain only labels 0 and 1"):
        GPSymbolClassifier().fit(X, y)


def test_integer_and_boolean_labels_are_accepted():
    X, y = _data(n=10)
    p = GPSymbolClassifier(iterations=20).fit(X, y).predict_proba(X)
    for yy in (y.long(), y.bool()):
        clf = GPSymbolClassifier(iterations=20).fit(X, yy)
        assert clf.train_y.dtype == F64
        assert_close(clf.predict_proba(X), p, atol=0, rtol=0)


@pytest.mark.parametrize("shape", [(9,), (11,), (1, 10), (10, 1)])
def test_label_shape_mismatch_raises(shape):
    X, _ = _data(n=10)
    with pytest.raises(ValueError, match=r"y has shape .* expected \(10,\)"):
        GPSymbolClassifier().fit(X, torch.zeros(shape, dtype=F64))


def test_empty_and_malformed_training_inputs_raise():
    with pytest.raises(ValueError, match="X must hold at least one"):
        GPSymbolClassifier().fit(torch.zeros(0, 2, dtype=F64), torch.zeros(0, dtype=F64))
    with pytest.raises(ValueError, match="X must hold at least one"):
        GPSymbolClassifier().fit(torch.zeros(3, 0, 2, dtype=F64), torch.zeros(3, 0, dtype=F64))
    with pytest.raises(ValueError, match="X must have shape"):
        GPSymbolClassifier().fit(torch.zeros(5, dtype=F64), torch.zeros(5, dtype=F64))
    with pytest.raises(ValueError, match="X must be n x d or R x n x d"):
        GPSymbolClassifier().fit(torch.zeros(2, 2, 3, 1, dtype=F64), torch.zeros(2, 2, 3))
    with pytest.raises(TypeError, match=r"X must be a torch\.Tensor"):
        GPSymbolClassifier().fit([[0.0], [1.0]], torch.zeros(2))
    with pytest.raises(TypeError, match=r"y must be a torch\.Tensor"):
        GPSymbolClassifier().fit(torch.zeros(2, 1, dtype=F64), [0, 1])


def test_zero_width_features_raise():
    with pytest.raises(ValueError, match="X"):
        GPSymbolClassifier(iterations=2).fit(
            torch.zeros(5, 0, dtype=F64), torch.zeros(5, dtype=F64)
        )


def test_predict_before_fit_raises():
    clf = GPSymbolClassifier()
    assert not clf.fitted
    X = _test_points()
    for call in (
        lambda: clf.predict_proba(X),
        lambda: clf.marginals(X),
        lambda: clf.posterior(X),
        lambda: clf.cross_covariance(X, X),
        lambda: clf.kernel(X, X),
        lambda: clf.batch_shape,
        lambda: clf.dim,
    ):
        with pytest.raises(NotFittedError, match=r"call fit\(X, y\) first") as e:
            call()
        assert isinstance(e.value, RuntimeError) and isinstance(e.value, TorchsymError)


def test_save_before_fit_raises(tmp_path):
    with pytest.raises(RuntimeError, match="fit"):
        GPSymbolClassifier().save(tmp_path / "x.pt")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"outputscale": 0.0}, "outputscale"),
        ({"lengthscale": -1.0}, "lengthscale"),
        ({"lengthscale": torch.tensor([1.0, 0.0])}, "lengthscale"),
        ({"iterations": 0}, "iterations"),
    ],
)
def test_bad_settings_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        GPSymbolClassifier(**kwargs)


def test_lengthscale_of_wrong_length_raises_at_fit():
    X, y = _data(n=10, d=2)
    with pytest.raises(ValueError, match="lengthscale has 3 values, expected 1 or d = 2"):
        GPSymbolClassifier(lengthscale=torch.ones(3)).fit(X, y)


def test_empty_prediction_inputs(fitted):
    X = torch.zeros(0, 2, dtype=F64)
    assert fitted.predict_proba(X).shape == (0,)
    mean, var = fitted.marginals(X)
    assert mean.shape == var.shape == (0,)
    assert fitted.cross_covariance(X, _test_points()).shape == (0, 15)


# ------------------------------------------------------------------ hyperparameters
def test_learned_hyperparameters_move():
    X, y = _data(n=20, seed=8)
    learned = GPSymbolClassifier(
        lengthscale=1.0, outputscale=4.0, learn_hyperparameters=True, iterations=40
    )
    learned.fit(X, y)
    k = learned.gp.covar_module
    assert k.base_kernel.lengthscale.shape == (1, 2)
    assert k.base_kernel.raw_lengthscale.requires_grad and k.raw_outputscale.requires_grad
    assert (k.base_kernel.lengthscale - 1.0).abs().max() > 1e-3
    assert abs(k.outputscale.item() - 4.0) > 1e-3
    assert len(list(learned.gp.named_priors())) == 2
    # the learned values are what the kernel and GPyTorch's posterior use
    Xt = _test_points()
    assert_close(
        learned.marginals(Xt)[0], _gpytorch_posterior(learned, Xt).mean, atol=1e-10, rtol=0
    )


def _hyper(clf):
    k = clf.gp.covar_module
    return k.base_kernel.lengthscale.detach().clone(), k.outputscale.detach().clone()


def test_fixed_hyperparameters_stay_fixed():
    X, y = _data(n=20, seed=8)
    ls = torch.tensor([0.7, 1.3], dtype=F64)
    one = GPSymbolClassifier(lengthscale=ls, outputscale=3.3, iterations=1).fit(X, y)
    many = GPSymbolClassifier(lengthscale=ls, outputscale=3.3, iterations=60).fit(X, y)
    # unchanged by the optimiser (bit for bit), and the values asked for
    for a, b in zip(_hyper(one), _hyper(many), strict=True):
        assert_close(a, b, atol=0, rtol=0)
    lengthscale, outputscale = _hyper(many)
    assert_close(lengthscale, ls[None], atol=1e-6, rtol=0)
    assert_close(outputscale, torch.tensor(3.3, dtype=F64), atol=1e-6, rtol=0)
    kf = many.gp.covar_module
    assert not any(p.requires_grad for p in kf.parameters())
    assert not list(many.gp.named_priors())
    # while the variational parameters did move
    vd = many.gp.variational_strategy._variational_distribution
    assert vd.variational_mean.abs().max() > 0.1


def test_fixed_hyperparameters_are_exact_in_float64():
    X, y = _data(n=10, seed=8)
    ls = torch.tensor([0.7, 1.3], dtype=F64)
    lengthscale, outputscale = _hyper(
        GPSymbolClassifier(lengthscale=ls, outputscale=3.3, iterations=1).fit(X, y)
    )
    assert_close(lengthscale, ls[None], atol=1e-12, rtol=0)
    assert_close(outputscale, torch.tensor(3.3, dtype=F64), atol=1e-12, rtol=0)


def test_kernel_closed_form(fitted):
    A, B = _test_points(n=4), _test_points(n=3, seed=1)
    ls = fitted.gp.covar_module.base_kernel.lengthscale.detach()
    s2 = fitted.gp.covar_module.outputscale.detach()
    d2 = (((A[:, None, :] - B[None, :, :]) / ls) ** 2).sum(-1)
    assert_close(fitted.kernel(A, B), s2 * torch.exp(-0.5 * d2), atol=1e-12, rtol=1e-10)
    with torch.no_grad():
        ref = fitted.gp.covar_module(A, B).to_dense()
    assert_close(fitted.kernel(A, B), ref, atol=1e-12, rtol=1e-10)


@pytest.mark.parametrize("how", ["clone", "load"])
def test_lengthscale_survives_clone_and_load_exactly(tmp_path, how):
    X, y = _data(n=8)
    clf = GPSymbolClassifier(lengthscale=0.7, iterations=5).fit(X, y)
    if how == "clone":
        other = clf.clone_unfitted()
    else:
        clf.save(tmp_path / "c.pt")
        other = GPSymbolClassifier.load(tmp_path / "c.pt")
    assert other.config["lengthscale"] == clf.config["lengthscale"] == 0.7


def test_clone_unfitted_has_the_same_settings():
    loc, scale = torch.tensor([1.0, 2.0], dtype=F64), torch.tensor([3.0, 4.0], dtype=F64)
    clf = GPSymbolClassifier(
        lengthscale=torch.tensor([0.5, 2.0]), outputscale=2.0, loc=loc, scale=scale, iterations=30
    )
    X, y = _data(n=10)
    clf.fit(X, y)
    c = clf.clone_unfitted()
    assert not c.fitted and c.config == clf.config
    assert_close(c.loc, loc) and assert_close(c.scale, scale)
    assert_close(c.fit(X, y).predict_proba(X), clf.predict_proba(X), atol=0, rtol=0)


# ------------------------------------------------------------------ dtypes and standardisation
def test_float32_inputs():
    X, y = _data(n=20, dtype=torch.float32)
    clf = GPSymbolClassifier(iterations=60).fit(X, y)
    assert clf.train_X.dtype == torch.float32 and clf.train_y.dtype == torch.float32
    Xt = _test_points().float()
    p = clf.predict_proba(Xt)
    assert p.dtype == torch.float32 and p.shape == (15,)
    assert torch.isfinite(p).all() and ((p >= 0) & (p <= 1)).all()
    p64 = GPSymbolClassifier(iterations=60).fit(X.double(), y.double()).predict_proba(Xt.double())
    assert_close(p.double(), p64, atol=0.05, rtol=0)
    # float64 inputs to a float32 classifier are converted
    assert clf.predict_proba(Xt.double()).dtype == torch.float32
    _, var = clf.marginals(Xt)
    assert (var > 0).all()
    post = clf.posterior(Xt)
    assert post.covariance_matrix.dtype == torch.float32


def test_loc_scale_equal_standardising_by_hand():
    X, y = _data(n=20, d=3, seed=9)
    loc = torch.tensor([0.3, -1.0, 2.0], dtype=F64)
    scale = torch.tensor([0.5, 2.0, 0.1], dtype=F64)
    raw_X = X * scale + loc  # so that (raw_X - loc) / scale == X
    Xt = _test_points(d=3)
    raw_Xt = Xt * scale + loc
    a = GPSymbolClassifier(loc=loc, scale=scale, iterations=60).fit(raw_X, y)
    b = GPSymbolClassifier(iterations=60).fit(X, y)
    assert_close(a.predict_proba(raw_Xt), b.predict_proba(Xt), atol=1e-10, rtol=0)
    ma, va = a.marginals(raw_Xt)
    mb, vb = b.marginals(Xt)
    assert_close(ma, mb, atol=1e-10, rtol=0)
    assert_close(va, vb, atol=1e-10, rtol=0)
    assert_close(a.cross_covariance(raw_Xt, raw_X), b.cross_covariance(Xt, X), atol=1e-10, rtol=0)
    # train_X is kept as given, unstandardised
    assert_close(a.train_X, raw_X, atol=0, rtol=0)
    # only loc, or only scale
    only_loc = GPSymbolClassifier(loc=loc, iterations=60).fit(X + loc, y)
    assert_close(only_loc.predict_proba(Xt + loc), b.predict_proba(Xt), atol=1e-10, rtol=0)
    only_scale = GPSymbolClassifier(scale=scale, iterations=60).fit(X * scale, y)
    assert_close(only_scale.predict_proba(Xt * scale), b.predict_proba(Xt), atol=1e-10, rtol=0)


def test_features_into_classifier():
    """The standardised features of torchsym.symbols.features feed the classifier directly."""
    from scenegen.oracles import holds
    from scenegen.samplers import sample_scenes
    from torchsym.symbols.features import feature_map, situations

    pool = situations(sample_scenes("upright", 60, seed=5))
    X = feature_map("unary")(pool)
    y = torch.tensor([float(holds("upright", s.scene, *s.args)) for s in pool], dtype=F64)
    assert 0 < y.sum() < len(y)
    clf = GPSymbolClassifier(iterations=80).fit(X[:40], y[:40])
    acc = ((clf.predict_proba(X[40:]) > 0.5).to(F64) == y[40:]).to(F64).mean().item()
    assert acc >= 0.7, acc


def test_default_lengthscale_is_sqrt_d():
    for d in (1, 3):
        X, y = _data(n=8, d=d, seed=d)
        lengthscale, _ = _hyper(GPSymbolClassifier(iterations=2).fit(X, y))
        assert_close(lengthscale, torch.full((1, d), math.sqrt(d), dtype=F64), atol=1e-6, rtol=0)


@pytest.mark.parametrize("how", ["refit", "clone"])
def test_default_lengthscale_is_taken_at_each_fit(how):
    X2, y = _data(n=8, d=2, seed=1)
    X5, _ = _data(n=8, d=5, seed=1)
    clf = GPSymbolClassifier(iterations=2).fit(X2, y)
    clf = clf.fit(X5, y) if how == "refit" else clf.clone_unfitted().fit(X5, y)
    lengthscale, _ = _hyper(clf)
    assert_close(lengthscale, torch.full((1, 5), math.sqrt(5), dtype=F64), atol=1e-6, rtol=0)


def test_predict_is_predict_proba_at_one_half_and_shared_inputs_match_expanded():
    X, y = _data(n=20, batch=(3,), seed=8)
    clf = GPSymbolClassifier(iterations=40).fit(X, y)
    Xt = _test_points(n=700)  # more than one chunk
    p = clf.predict_proba(Xt)
    assert clf.predict(Xt).dtype == torch.bool
    assert torch.equal(clf.predict(Xt), p > 0.5)
    mean, var = clf.marginals(Xt)
    mean_e, var_e = clf.marginals(Xt.expand(3, -1, -1))
    assert_close(mean, mean_e, atol=1e-12, rtol=0)
    assert_close(var, var_e, atol=1e-12, rtol=0)


def test_kernel_equals_the_rbf_formula_and_batch_mismatch_is_an_error():
    X, y = _data(n=10, batch=(2,), seed=9)
    clf = GPSymbolClassifier(lengthscale=torch.tensor([0.5, 2.0]), outputscale=3.0, iterations=5)
    clf.fit(X, y)
    A, B = _test_points(n=6), _test_points(n=4, seed=1)
    ls = torch.tensor([0.5, 2.0], dtype=torch.float64)
    want = 3.0 * torch.exp(-0.5 * (((A[:, None] - B[None]) / ls) ** 2).sum(-1))
    assert_close(clf.kernel(A, B), want.expand(2, -1, -1), atol=1e-12, rtol=0)
    with pytest.raises(ValueError, match="X has batch shape \\(5,\\), which does not broadcast"):
        clf.predict_proba(_test_points(n=4).expand(5, -1, -1))


# ------------------------------------------------------------------ the lazy posterior
@pytest.mark.parametrize("dtype", [torch.float32, F64])
@pytest.mark.parametrize(("batch", "N"), [((), 180), ((), 2500), ((2,), 180)])
def test_posterior_on_a_few_thousand_points(dtype, batch, N):
    """Regression: posterior() on ~180 float32 points raised torch._C._LinAlgError (a dense
    covariance factorised at construction). Now nothing is factorised until sampled, and then
    with escalating jitter."""
    X, y = _data(n=20, d=3, batch=batch, seed=11, dtype=dtype)
    clf = GPSymbolClassifier(iterations=40).fit(X, y)
    Xt = _test_points(n=N, d=3, seed=12).to(dtype)
    post = clf.posterior(Xt)
    assert isinstance(post.lazy_covariance_matrix, PosteriorCovariance)
    assert post.batch_shape == batch and post.event_shape == (N,)
    mean, var = clf.marginals(Xt)
    assert_close(post.mean, mean, atol=0, rtol=0)
    assert_close(post.variance, var, atol=0, rtol=0)
    s = post.rsample(torch.Size([3]))
    assert s.shape == (3, *batch, N) and s.dtype == dtype and torch.isfinite(s).all()
    assert torch.isfinite(post.log_prob(s)).all()
    cov = post.covariance_matrix
    cross = clf.cross_covariance(Xt, Xt)
    off = ~torch.eye(N, dtype=torch.bool)
    tol = 1e-3 * float(var.max()) if dtype == torch.float32 else 1e-10
    assert_close(cov[..., off], cross[..., off], atol=tol, rtol=0)


def test_posterior_samples_have_the_posterior_covariance():
    X, y = _data(n=10, seed=13)
    clf = GPSymbolClassifier(iterations=40).fit(X, y)
    Xt = _test_points(n=4, seed=14)
    post = clf.posterior(Xt)
    torch.manual_seed(0)
    s = post.sample(torch.Size([20000]))
    assert_close(s.mean(0), post.mean, atol=0.1, rtol=0)
    assert_close(torch.cov(s.T), post.covariance_matrix, atol=0.15, rtol=0.05)


def test_bad_settings_and_inputs_raise_input_data_error():
    with pytest.raises(InputDataError):
        GPSymbolClassifier(outputscale=-1.0)
    X, y = _data(n=6)
    with pytest.raises(InputDataError, match="y must contain only labels"):
        GPSymbolClassifier().fit(X, y + 2)
    assert issubclass(InputDataError, ValueError)
