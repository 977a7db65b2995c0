"""The AcquisitionFunction base, the input check and the one strategy registry."""

import pytest
import torch

from torchsym.acquisition import (
    STRATEGIES,
    AcquisitionFunction,
    GlobalEntropyReduction,
    LocalEntropy,
    RandomScore,
    check_inputs,
    check_strategy,
    make_acquisition,
)
from torchsym.errors import InputDataError, TorchsymError, UnknownStrategyError
from torchsym.models import GPSymbolClassifier
from torchsym.testing import index_inputs, random_indexed_gaussian

F64 = torch.float64


def test_acquisition_function_is_abstract_and_a_module():
    with pytest.raises(TypeError):
        AcquisitionFunction(random_indexed_gaussian(8))  # type: ignore[abstract]
    X = torch.tensor([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]], dtype=F64)
    clf = GPSymbolClassifier(iterations=5).fit(X, torch.tensor([1.0, 1.0, 0.0], dtype=F64))
    acq = GlobalEntropyReduction(clf, torch.rand(5, 2, dtype=F64))
    assert isinstance(acq, torch.nn.Module)
    assert acq.model is clf and "reference_X" in dict(acq.named_buffers())
    assert acq.to(torch.float64)._gl20_u.dtype == F64


def test_strategies_are_the_three_names_in_order():
    assert STRATEGIES == ("random", "local", "global")


def test_make_acquisition_builds_each_strategy():
    model = random_indexed_gaussian(20, batch_shape=(2,))
    ref = index_inputs(10, 20)
    g = torch.Generator().manual_seed(0)
    assert isinstance(make_acquisition("random", model, generator=g), RandomScore)
    assert make_acquisition("random", model, generator=g).generator is g
    gens = [torch.Generator().manual_seed(r) for r in range(2)]
    assert make_acquisition("random", model, generator=gens)(index_inputs(0, 5)).shape == (2, 5)
    assert isinstance(make_acquisition("local", model), LocalEntropy)
    acq = make_acquisition("global", model, ref, method="adf")
    assert isinstance(acq, GlobalEntropyReduction) and acq.method == "adf"
    assert make_acquisition("global", model, ref).method == "closed_form"
    torch.testing.assert_close(
        acq(index_inputs(0, 5)), GlobalEntropyReduction(model, ref, "adf")(index_inputs(0, 5))
    )


def test_make_acquisition_errors():
    model = random_indexed_gaussian(5)
    with pytest.raises(
        UnknownStrategyError,
        match=r"unknown strategy 'best'; expected one of \('random', 'local', 'global'\)",
    ) as e:
        make_acquisition("best", model)  # type: ignore[arg-type]
    assert isinstance(e.value, ValueError) and isinstance(e.value, TorchsymError)
    with pytest.raises(InputDataError, match="'global' needs reference_X"):
        make_acquisition("global", model)


def test_check_strategy():
    for s in STRATEGIES:
        assert check_strategy(s) == s
    with pytest.raises(UnknownStrategyError, match="expected one of"):
        check_strategy("Global")


def test_check_inputs_converts_integers_and_names_the_argument():
    X = check_inputs(torch.arange(6).reshape(3, 2), "pool", 2)
    assert X.dtype == torch.get_default_dtype()
    with pytest.raises(
        InputDataError, match=r"pool has shape \(3, 2\), expected \(\.\.\. x 3 x 4\)"
    ):
        check_inputs(X, "pool", 4)
    with pytest.raises(InputDataError, match="refs: empty reference set"):
        check_inputs(torch.zeros(0, 2), "refs", 2, "reference set")
    with pytest.raises(TypeError, match="pool must be a torch"):
        check_inputs([[0.0]], "pool", None)
