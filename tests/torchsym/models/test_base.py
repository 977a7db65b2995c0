"""The LatentPosterior protocol, the helpers that read a model's optional members, the checks."""

import pytest
import torch
from torch.testing import assert_close

from torchsym.errors import InputDataError
from torchsym.models import (
    GPSymbolClassifier,
    LatentPosterior,
    check_features,
    check_labels,
    cross_covariance_fn,
    model_batch_shape,
    model_dim,
)
from torchsym.testing import (
    IndexedGaussian,
    MinimalPosterior,
    index_inputs,
    random_indexed_gaussian,
)

F64 = torch.float64


def test_our_models_are_latent_posteriors_and_a_minimal_one_is_not():
    mock = random_indexed_gaussian(5)
    assert isinstance(mock, LatentPosterior)
    assert isinstance(GPSymbolClassifier(), LatentPosterior)
    assert not isinstance(MinimalPosterior(mock), LatentPosterior)  # no posterior()


def test_model_dim_and_batch_shape_with_fallbacks():
    mock = random_indexed_gaussian(5, (2, 3))
    assert model_dim(mock) == 1 and model_batch_shape(mock) == (2, 3)
    minimal = MinimalPosterior(mock)
    assert model_dim(minimal) is None and model_batch_shape(minimal) == ()
    unfitted = GPSymbolClassifier()
    assert model_batch_shape(unfitted) == ()  # NotFittedError is a RuntimeError

    class WithTrainX:
        train_X = torch.zeros(4, 7)  # noqa: N815 - the attribute models have

    assert model_dim(WithTrainX()) == 7


def test_cross_covariance_fn_uses_the_shortcut_where_there_is_one():
    mock = IndexedGaussian(torch.zeros(4, dtype=F64), torch.eye(4, dtype=F64) + 0.5)
    X1, X2 = index_inputs(0, 3), index_inputs(1, 4)
    assert_close(cross_covariance_fn(mock, X2)(X1), mock.cross_covariance(X1, X2))
    calls = []

    class WithShortcut(IndexedGaussian):
        def cross_covariance_with(self, X2):
            calls.append(X2)
            return lambda X1: self.cross_covariance(X1, X2)

    fast = WithShortcut(mock.mean, mock.cov)
    f = cross_covariance_fn(fast, X2)
    assert_close(f(X1), mock.cross_covariance(X1, X2))
    assert len(calls) == 1


@pytest.mark.parametrize(
    ("X", "d", "match"),
    [
        (torch.zeros(3), None, r"X must have shape \(\.\.\. x n x d\), got \(3,\)"),
        (torch.zeros(3, 0), None, "X has no features"),
        (torch.zeros(3, 2), 4, "X has feature dimension 2, expected 4"),
        (
            torch.tensor([[0.0], [float("nan")]]),
            None,
            r"X contains NaN or inf \(first at index \[1, 0\]\)",
        ),
    ],
)
def test_check_features_raises_input_data_error(X, d, match):
    with pytest.raises(InputDataError, match=match):
        check_features(X, "X", d)


def test_check_features_and_labels_pass_good_inputs_through_and_refuse_non_tensors():
    X = torch.zeros(4, 2)
    y = torch.tensor([0.0, 1.0, 1.0, 0.0])
    assert check_features(X) is X and check_labels(y, X) is y
    with pytest.raises(TypeError, match=r"X must be a torch\.Tensor"):
        check_features([[0.0]])
    with pytest.raises(TypeError, match=r"y must be a torch\.Tensor"):
        check_labels([0, 1], X)
    with pytest.raises(InputDataError, match=r"y has shape \(3,\), expected \(4,\)"):
        check_labels(y[:3], X)
