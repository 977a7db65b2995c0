"""The BoTorch acquisition functions, run by BoTorch's own optimiser on real BoTorch models."""

import numpy as np
import pytest
import torch
from torch.testing import assert_close

botorch = pytest.importorskip("botorch", reason="the BoTorch extra (torchsym[botorch]) is absent")

from botorch.exceptions import BotorchError, BotorchTensorDimensionError, UnsupportedError  # noqa: E402
from botorch.models import SingleTaskGP, SingleTaskVariationalGP  # noqa: E402
from botorch.optim import optimize_acqf_discrete  # noqa: E402
from botorch.posteriors.gpytorch import GPyTorchPosterior  # noqa: E402
from gpytorch.likelihoods import BernoulliLikelihood  # noqa: E402
from gpytorch.mlls import VariationalELBO  # noqa: E402

from tests.torchsym.acquisition.test_pending import brute_information  # noqa: E402
from tests.torchsym.classifiers import fitted_classifier  # noqa: E402
from torchsym.acquisition import (  # noqa: E402
    GlobalEntropyReduction,
    LocalEntropy,
    bivariate_normal_cdf,
)
from torchsym.acquisition.pending import (  # noqa: E402
    pending_global_entropy_reduction,
    pending_local_entropy,
)
from torchsym.errors import InputDataError, TorchsymError, UnknownLinkError  # noqa: E402
from torchsym.integrations.botorch import (  # noqa: E402
    InputShapeError,
    TorchsymModel,
    qGlobalEntropyReduction,
    qLocalEntropy,
)
from torchsym.models import GPSymbolClassifier  # noqa: E402
from torchsym.testing import index_inputs, random_indexed_gaussian  # noqa: E402

F64 = torch.float64


def _uniform(*shape, seed):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(*shape, generator=g, dtype=F64) * 4 - 2


@pytest.fixture(scope="module")
def clf():
    return fitted_classifier(n=8, seed=2, iterations=30)


@pytest.fixture(scope="module")
def variational_gp():
    """A SingleTaskVariationalGP with a Bernoulli likelihood, trained a few Adam steps."""
    torch.manual_seed(0)
    X = _uniform(16, 2, seed=4)
    y = (X[:, 0] - X[:, 1] > 0).to(F64)
    # binary outcomes are not standardised on purpose: switch off BoTorch's scaling check
    with botorch.settings.validate_input_scaling(False):
        model = SingleTaskVariationalGP(X, y[:, None], likelihood=BernoulliLikelihood())
    mll = VariationalELBO(model.likelihood, model.model, num_data=len(y))
    opt = torch.optim.Adam(model.parameters(), lr=0.1)
    model.train()
    for _ in range(25):
        opt.zero_grad()
        (-mll(model.model(X), y)).backward()
        opt.step()
    return model.eval()


@pytest.fixture(scope="module")
def data():
    return _uniform(40, 2, seed=5), _uniform(15, 2, seed=6)  # pool N x d, references K x d


# --------------------------------------------------------------------------- q = 1
@pytest.mark.parametrize("which", ["classifier", "variational_gp"])
def test_discrete_optimiser_picks_our_best_candidate(which, clf, variational_gp, data):
    pool, ref = data
    model = TorchsymModel(clf) if which == "classifier" else variational_gp
    ours = GlobalEntropyReduction(clf if which == "classifier" else variational_gp, ref)(pool)
    acq = qGlobalEntropyReduction(model, ref)
    X, value = optimize_acqf_discrete(acq, q=1, choices=pool)
    assert_close(X, pool[ours.argmax()][None])
    assert_close(value, ours.max(), atol=1e-10, rtol=0)
    assert_close(acq(pool[:, None, :]), ours, atol=1e-10, rtol=0)


def test_local_entropy_is_ours(clf, variational_gp, data):
    pool, _ = data
    for model, raw in ((TorchsymModel(clf), clf), (variational_gp, variational_gp)):
        assert_close(
            qLocalEntropy(model)(pool[:, None, :]), LocalEntropy(raw)(pool), atol=1e-12, rtol=0
        )


def test_a_classifier_is_wrapped_for_you(clf, data):
    pool, ref = data
    acq = qGlobalEntropyReduction(clf, ref)
    assert isinstance(acq.model, TorchsymModel)
    assert_close(acq(pool[:, None, :]), GlobalEntropyReduction(clf, ref)(pool), atol=1e-12, rtol=0)


def test_a_model_with_label_noise_is_refused_not_scored_as_noise_free(data):
    g = torch.Generator().manual_seed(3)
    X = torch.rand(8, 2, generator=g, dtype=F64) * 4 - 2
    y = (X[:, 0] > 0).to(F64)
    y[0], y[1] = 1.0, 0.0
    noisy = GPSymbolClassifier(label_noise=0.1).fit(X, y)
    for make in (lambda: qGlobalEntropyReduction(noisy, data[1]), lambda: qLocalEntropy(noisy)):
        with pytest.raises(UnsupportedError, match="label noise"):
            make()


# --------------------------------------------------------------------------- X_pending
def _moments(model, X):
    """Mean and covariance of the latent at ``X`` from the BoTorch posterior, as NumPy."""
    with torch.no_grad():
        post = model.posterior(X)
    return post.mean.squeeze(-1).numpy(), post.distribution.covariance_matrix.numpy()


@pytest.mark.parametrize("which", ["classifier", "variational_gp"])
def test_one_pending_point_equals_enumerating_its_two_labels(which, clf, variational_gp, data):
    pool, ref = data
    model = TorchsymModel(clf) if which == "classifier" else variational_gp
    pending, cands, refs = pool[:1], pool[1:4], ref[:4]
    acq = qGlobalEntropyReduction(model, refs, X_pending=pending)
    got = acq(cands[:, None, :])
    mu, C = _moments(model, torch.cat([pending, cands, refs]))
    for i in range(3):
        brute = np.mean([brute_information(mu, C, [0], 1 + i, 4 + r, 100) for r in range(4)])
        assert abs(float(got[i]) - brute) < 1e-9


def test_set_x_pending_is_the_constructor_argument(clf, data):
    pool, ref = data
    a = qGlobalEntropyReduction(clf, ref, X_pending=pool[:2])
    b = qGlobalEntropyReduction(clf, ref)
    b.set_X_pending(pool[:2])
    assert_close(a(pool[2:, None, :]), b(pool[2:, None, :]), atol=0, rtol=0)
    b.set_X_pending(None)
    assert_close(b(pool[:, None, :]), GlobalEntropyReduction(clf, ref)(pool), atol=1e-12, rtol=0)


# --------------------------------------------------------------------------- q > 1
def test_q2_joint_value_is_the_sum_of_the_chain_rule_terms(clf, data):
    pool, ref = data
    X = pool[:12].reshape(6, 2, 2)  # 6 q-batches of 2
    for pend in (None, pool[20:21]):
        acq = qGlobalEntropyReduction(clf, ref, X_pending=pend)
        first = pending_global_entropy_reduction(clf, X[:, 0, :], ref, pend)
        S = X[:, :1, :] if pend is None else torch.cat([pend.expand(6, 1, 2), X[:, :1, :]], 1)
        second = pending_global_entropy_reduction(clf, X[:, 1:, :], ref, S)[:, 0]
        assert_close(acq(X), first + second, atol=1e-12, rtol=0)


def test_q2_joint_entropy_equals_the_bivariate_table(clf, data):
    pool, _ = data
    X = pool[:8].reshape(4, 2, 2)
    got = qLocalEntropy(TorchsymModel(clf))(X)
    post = TorchsymModel(clf).posterior(X)
    mean, cov = post.mean.squeeze(-1), post.distribution.covariance_matrix
    s = torch.sqrt(1 + cov.diagonal(dim1=-2, dim2=-1))
    h = mean / s
    rho = cov[:, 0, 1] / (s[:, 0] * s[:, 1])
    want = torch.zeros(4, dtype=F64)
    for a in (1.0, -1.0):
        for b in (1.0, -1.0):
            p = bivariate_normal_cdf(a * h[:, 0], b * h[:, 1], a * b * rho)
            want -= p * p.log()
    assert_close(got, want, atol=1e-10, rtol=0)
    assert_close(
        qLocalEntropy(clf, X_pending=pool[9:10])(pool[10:13, None, :]),
        pending_local_entropy(clf, pool[10:13], pool[9:10]),
        atol=1e-12,
        rtol=0,
    )


def test_sequential_greedy_q3_returns_three_distinct_points_worth_their_sum(clf, data):
    pool, ref = data
    acq = qGlobalEntropyReduction(TorchsymModel(clf), ref)
    X, values = optimize_acqf_discrete(acq, q=3, choices=pool)
    assert X.shape == (3, 2) and values.shape == (3,)
    assert len({tuple(x) for x in X.tolist()}) == 3
    assert acq.X_pending is None  # BoTorch restores the pending state
    assert_close(acq(X[None]), values.sum().reshape(1), atol=1e-10, rtol=0)


# --------------------------------------------------------------------------- shapes
def test_shapes_and_t_batch_broadcasting():
    model = TorchsymModel(random_indexed_gaussian(24, seed=1))
    acq = qGlobalEntropyReduction(model, index_inputs(16, 24), X_pending=index_inputs(15, 16))
    X = index_inputs(0, 12).reshape(2, 3, 2, 1)  # 2 x 3 t-batches of q = 2
    out = acq(X)
    assert out.shape == (2, 3)
    assert_close(out.reshape(-1), acq(X.reshape(6, 2, 1)), atol=1e-14, rtol=0)
    assert acq(X[0, 0]).shape == (1,)  # q x d: one t-batch
    assert qLocalEntropy(model)(X).shape == (2, 3)


def test_device_and_dtype_follow_the_inputs():
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    for device in devices:
        for dtype in (torch.float32, torch.float64):
            model = TorchsymModel(random_indexed_gaussian(10, seed=2, dtype=dtype, device=device))
            ref = index_inputs(6, 10, dtype=dtype, device=device)
            X = index_inputs(0, 6, dtype=dtype, device=device).reshape(3, 2, 1)
            for acq in (
                qGlobalEntropyReduction(model, ref, X_pending=X[0, :1]),
                qLocalEntropy(model),
            ):
                out = acq(X)
                assert out.dtype == dtype and out.device.type == device and out.shape == (3,)


def test_the_wrapper_is_a_botorch_model(clf):
    model = TorchsymModel(clf)
    X = _uniform(3, 4, 2, seed=8)
    post = model.posterior(X)
    assert isinstance(post, GPyTorchPosterior)
    assert post.mean.shape == (3, 4, 1) and model.num_outputs == 1 and model.batch_shape == ()
    mean, var = clf.marginals(X)
    assert_close(post.mean.squeeze(-1), mean)
    assert_close(post.variance.squeeze(-1), var)
    with pytest.raises(UnsupportedError, match="observation_noise"):
        model.posterior(X, observation_noise=True)
    with pytest.raises(UnsupportedError, match="condition"):
        model.condition_on_observations(X[0], torch.zeros(4, 1))


# --------------------------------------------------------------------------- bad input
def test_bad_input_is_refused_in_one_line(clf, data):
    pool, ref = data
    acq = qGlobalEntropyReduction(clf, ref)
    bad = torch.zeros(4, 1, 3, dtype=F64)
    with pytest.raises(InputShapeError, match="X has shape") as e:
        acq(bad)
    assert isinstance(e.value, BotorchTensorDimensionError) and isinstance(e.value, InputDataError)
    assert "\n" not in str(e.value)
    with pytest.raises(BotorchError, match="X_pending"):
        acq.set_X_pending(torch.zeros(2, 3, dtype=F64))
    with pytest.raises(TorchsymError, match="X_ref"):
        qGlobalEntropyReduction(clf, torch.zeros(3, 5, dtype=F64))
    with pytest.raises(UnknownLinkError, match="link must be one of"):
        qGlobalEntropyReduction(clf, ref, link="cauchit")
    with pytest.raises(UnsupportedError, match="optimize_acqf_discrete"):
        acq(pool[:2, None, :].clone().requires_grad_(True))


def test_a_regression_model_needs_a_link(data):
    pool, ref = data
    X = _uniform(10, 2, seed=9)
    with botorch.settings.validate_input_scaling(False):  # inputs in [-2, 2]^2 on purpose
        gp = SingleTaskGP(X, (X[:, :1] > 0).to(F64) * 2 - 1).eval()
    with pytest.raises(UnknownLinkError, match="link"):
        qGlobalEntropyReduction(gp, ref)
    acq = qGlobalEntropyReduction(gp, ref, link="probit")
    assert_close(
        acq(pool[:, None, :]),
        GlobalEntropyReduction(gp, ref, link="probit")(pool),
        atol=1e-10,
        rtol=0,
    )


def test_the_core_criterion_itself_takes_botorchs_t_batches():
    """``optimize_acqf_discrete(GlobalEntropyReduction(clf, ref), q=1, choices=pool)`` works.

    BoTorch scores ``b x 1 x d`` choices; the core criterion broadcasts them with the unbatched
    classifier (``b x 1`` scores) and picks what it picks on the ``N x d`` pool.
    """
    clf = fitted_classifier(seed=4)
    pool, ref = _uniform(300, 2, seed=5), _uniform(40, 2, seed=6)
    acq = GlobalEntropyReduction(clf, ref)
    x, value = optimize_acqf_discrete(acq, q=1, choices=pool)
    best = int(acq(pool).argmax())
    assert_close(x, pool[best : best + 1])
    assert_close(value, acq(pool)[best : best + 1])
