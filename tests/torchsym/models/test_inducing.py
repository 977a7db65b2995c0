"""Inducing points beyond ``max_inducing`` labels: greedy variance, and the classifier with them."""

import pytest
import torch
from torch.testing import assert_close

from torchsym.models import GPSymbolClassifier, greedy_variance

F64 = torch.float64


def _rbf(ls=1.0):
    def k(A, B):
        d2 = (A.unsqueeze(-2) - B.unsqueeze(-3)).pow(2).sum(-1)
        return torch.exp(-0.5 * d2 / ls**2)

    return k


def _brute_force(X, kernel, M):
    """Greedy by explicit Nystrom residuals: diag(K - K_xS K_SS^-1 K_Sx), argmax each time."""
    chosen = []
    K = kernel(X, X)
    for _ in range(M):
        if chosen:
            S = torch.tensor(chosen)
            Q = K[:, S] @ torch.linalg.solve(K[S][:, S], K[S, :])
            res = torch.diagonal(K - Q).clone()
        else:
            res = torch.diagonal(K).clone()
        res[chosen] = -1.0
        chosen.append(int(res.argmax()))
    S = torch.tensor(chosen)
    res = torch.diagonal(K - K[:, S] @ torch.linalg.solve(K[S][:, S], K[S, :]))
    return S, res


@pytest.mark.parametrize("batch", [(), (3,)])
def test_greedy_variance_equals_the_brute_force_rule(batch):
    g = torch.Generator().manual_seed(0)
    X = torch.randn(*batch, 40, 3, generator=g, dtype=F64)
    index, residual = greedy_variance(X, _rbf(), 12)
    assert index.shape == (*batch, 12) and residual.shape == (*batch, 40)
    for r in range(batch[0] if batch else 1):
        Xr = X[r] if batch else X
        want_idx, want_res = _brute_force(Xr, _rbf(), 12)
        got_idx = index[r] if batch else index
        got_res = residual[r] if batch else residual
        assert got_idx.tolist() == want_idx.tolist()
        assert_close(got_res, want_res.clamp(min=0), atol=1e-9, rtol=0)
        assert len(set(got_idx.tolist())) == 12
    assert (residual >= 0).all()


def test_greedy_variance_of_all_points_leaves_nothing():
    X = torch.randn(10, 2, generator=torch.Generator().manual_seed(1), dtype=F64)
    index, residual = greedy_variance(X, _rbf(), 10, jitter=1e-9)
    assert sorted(index.tolist()) == list(range(10))
    assert_close(residual, torch.zeros(10, dtype=F64), atol=1e-8, rtol=0)
    with pytest.raises(ValueError, match=r"M must lie in \[1, 10\], got 11"):
        greedy_variance(X, _rbf(), 11)


def _problem(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    X = torch.randn(n, 2, generator=g, dtype=F64)
    y = (X[:, 0] + 0.3 * X[:, 1] > 0).to(F64)
    return X, y


def test_subset_inducing_points_beyond_max_inducing():
    X, y = _problem(120)
    Xt, yt = _problem(300, seed=1)
    exact = GPSymbolClassifier(lengthscale=1.0, outputscale=4.0).fit(X, y)
    sub = GPSymbolClassifier(lengthscale=1.0, outputscale=4.0, max_inducing=40).fit(X, y)
    Z = sub.gp.variational_strategy.inducing_points
    assert Z.shape == (40, 2) and exact.gp.variational_strategy.inducing_points.shape == (120, 2)
    # the subset is 40 of the training inputs, the ones greedy variance picks
    idx, _ = greedy_variance(X, sub.kernel, 40, sub.config["jitter"])
    assert_close(Z, X[idx], atol=0, rtol=0)
    assert sub.last_fit.converged
    # a smooth problem: the subset predicts as the exact fit does, and as well
    assert_close(sub.predict_proba(Xt), exact.predict_proba(Xt), atol=0.05, rtol=0)
    acc = (sub.predict(Xt) == yt.bool()).double().mean()
    assert acc > 0.95
    # its marginals are GPyTorch's posterior with those inducing points
    with torch.no_grad():
        ref = sub.gp(Xt)
    mean, var = sub.marginals(Xt)
    assert_close(mean, ref.mean, atol=1e-10, rtol=0)
    assert_close(var, ref.variance, atol=1e-10, rtol=1e-8)


def test_subset_fit_maximises_its_elbo_as_adam_does():
    X, y = _problem(60, seed=2)
    kw = {"lengthscale": 1.0, "outputscale": 4.0, "max_inducing": 20}
    newton = GPSymbolClassifier(**kw).fit(X, y)
    adam = GPSymbolClassifier(**kw, fit_method="adam", iterations=3000, lr=0.02).fit(X, y)
    L = newton._chol(newton.gp.variational_strategy.inducing_points)
    with torch.no_grad():
        e_n, e_a = newton.elbo_fixed(L, y), adam.elbo_fixed(L, y)
    assert_close(
        adam.gp.variational_strategy.inducing_points,
        newton.gp.variational_strategy.inducing_points,
        atol=0,
        rtol=0,
    )
    assert e_a <= e_n + 1e-9
    assert_close(e_a, e_n, rtol=1e-4, atol=0)


def test_subset_save_load_and_warm_start(tmp_path):
    X, y = _problem(50, seed=3)
    clf = GPSymbolClassifier(lengthscale=1.0, outputscale=4.0, max_inducing=16).fit(X[:49], y[:49])
    clf.fit(X, y)  # sites carry over; the inducing subset is chosen anew
    cold = GPSymbolClassifier(lengthscale=1.0, outputscale=4.0, max_inducing=16).fit(X, y)
    Xt, _ = _problem(30, seed=4)
    assert_close(clf.predict_proba(Xt), cold.predict_proba(Xt), atol=1e-6, rtol=0)
    clf.save(tmp_path / "c.pt")
    back = GPSymbolClassifier.load(tmp_path / "c.pt")
    assert back.gp.variational_strategy.inducing_points.shape == (16, 2)
    assert_close(back.predict_proba(Xt), clf.predict_proba(Xt), atol=0, rtol=0)


def test_bad_max_inducing_raises():
    with pytest.raises(ValueError, match="max_inducing must be >= 1, got 0"):
        GPSymbolClassifier(max_inducing=0)
