"""Calibration of the symbols' kernel hyperparameters, and what the calibrated kernel buys."""

import pytest
import torch

from torchsym.errors import InputDataError, UnknownSymbolError
from torchsym.symbols import SYMBOLS, SymbolSpec, calibrate, symbol_classifier, symbol_data
from torchsym.symbols.features import PAIR_FEATURES

DISTANCE = 12 + PAIR_FEATURES.index("distance")


def test_calibration_finds_the_feature_close_depends_on():
    hp = calibrate("close", n=150, iterations=150)
    assert len(hp.lengthscale) == 18 and hp.n == 150
    assert min(range(18), key=hp.lengthscale.__getitem__) == DISTANCE


def test_calibrated_kernel_learns_close_from_random_labels_where_the_default_does_not():
    data = symbol_data("close", 600, 600, seed=5)
    g = torch.Generator().manual_seed(0)
    # the default: a registered binary symbol without calibrated hyperparameters
    uncalibrated = SymbolSpec(name="close_uncalibrated", arity=2, features="binary")
    rates = {"default": [], "calibrated": []}
    for _ in range(4):
        idx = torch.randperm(600, generator=g)[:21]
        for name, clf in (
            ("default", uncalibrated.classifier()),
            ("calibrated", symbol_classifier("close")),
        ):
            p = clf.fit(data.X_bank[idx], data.y_bank[idx]).predict_proba(data.X_test)
            rates[name].append(float(((p > 0.5) == data.y_test.bool()).double().mean()))
    default, calibrated = (sum(v) / len(v) for v in rates.values())
    assert calibrated > 0.9 and calibrated > default + 0.1, rates


def test_bad_calibration_input():
    with pytest.raises(InputDataError, match="n must be at least 2") as e:
        calibrate("close", n=1)
    assert isinstance(e.value, ValueError)
    with pytest.raises(UnknownSymbolError, match="left_of") as k:
        calibrate("left_of", n=10)
    assert isinstance(k.value, KeyError)


@pytest.mark.slow
@pytest.mark.parametrize("symbol", sorted(SYMBOLS))
def test_calibration_reproduces_the_table(symbol):
    hp = calibrate(symbol)
    want = SYMBOLS[symbol].hyperparameters
    torch.testing.assert_close(
        torch.tensor(hp.lengthscale), torch.tensor(want.lengthscale), atol=0.03, rtol=0
    )
    torch.testing.assert_close(hp.outputscale, want.outputscale, atol=0.03, rtol=0)
    assert (hp.n, hp.seed) == (want.n, want.seed)
