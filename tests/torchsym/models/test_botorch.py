"""A BoTorch Model read as a latent posterior, as it is (no unwrapping by the user)."""

import pytest
import torch
from torch.testing import assert_close

from torchsym.acquisition import GlobalEntropyReduction, LocalEntropy
from torchsym.errors import InputDataError, UnknownLinkError
from torchsym.models import BoTorchPosterior, as_latent_posterior
from torchsym.models.botorch import is_botorch_model

botorch = pytest.importorskip("botorch", reason="the BoTorch adapter needs the botorch extra")
from botorch.models import SingleTaskGP, SingleTaskVariationalGP  # noqa: E402
from gpytorch.likelihoods import BernoulliLikelihood  # noqa: E402

F64 = torch.float64
# BoTorch warns that classification labels are not standardised: they are labels
pytestmark = pytest.mark.filterwarnings("ignore::botorch.exceptions.InputDataWarning")


def _data(seed=0, n=20):
    g = torch.Generator().manual_seed(seed)
    X = torch.rand(n, 2, generator=g, dtype=F64)
    y = ((X - 0.5).norm(dim=-1) < 0.3).to(F64)
    return X, y


def _variational(seed=0):
    X, y = _data(seed)
    torch.manual_seed(seed)
    model = SingleTaskVariationalGP(
        X, y[:, None], likelihood=BernoulliLikelihood(), inducing_points=X[:8].clone()
    )
    with torch.no_grad():  # a posterior that is not the prior
        model.model.variational_strategy._variational_distribution.variational_mean.normal_()
    return model.eval()


def test_marginals_and_cross_covariance_are_the_models_own_posterior():
    model = _variational()
    post = BoTorchPosterior(model)
    assert is_botorch_model(model) and post.link == "probit" and post.dim == 2
    g = torch.Generator().manual_seed(1)
    A, B = torch.rand(12, 2, generator=g, dtype=F64), torch.rand(6, 2, generator=g, dtype=F64)
    with torch.no_grad():
        ref = model.posterior(A)
        joint = model.posterior(torch.cat([A, B])).distribution.covariance_matrix
    mean, var = post.marginals(A)
    assert_close(mean, ref.mean.squeeze(-1))
    assert_close(var, ref.variance.squeeze(-1))
    assert_close(post.cross_covariance(A, B), joint[:12, 12:])
    # t-batches of candidates against one reference set: flattened, the same numbers
    tb = post.cross_covariance(A.reshape(12, 1, 2), B)
    assert tb.shape == (12, 1, 6)
    assert_close(tb.squeeze(-2), joint[:12, 12:])
    assert_close(post.posterior(A).variance, var)


def test_criteria_take_the_botorch_model_as_it_is_and_equal_its_inner_gpytorch_model():
    model = _variational(seed=2)
    X, ref = torch.rand(30, 2, dtype=F64), torch.rand(10, 2, dtype=F64)
    outer = GlobalEntropyReduction(model, ref)(X)
    inner = GlobalEntropyReduction(model.model, ref, link="probit")(X)
    assert_close(outer, inner)
    assert LocalEntropy(model)(X.unsqueeze(-2)).shape == (30, 1)


def test_a_regression_model_needs_a_link_and_multi_output_is_refused():
    X, y = _data()
    exact = SingleTaskGP(X, y[:, None])
    with pytest.raises(UnknownLinkError, match="ExactGP, a regression model"):
        as_latent_posterior(exact)
    s = GlobalEntropyReduction(exact, X[:5], link="probit")(X)
    assert s.shape == (20,)
    two = SingleTaskGP(X, torch.stack([y, 1 - y], -1))
    with pytest.raises(InputDataError, match="num_outputs=2"):
        BoTorchPosterior(two, link="probit")
    with pytest.raises(UnknownLinkError, match="contradicts"):
        as_latent_posterior(_variational(), link="logistic")
