"""Per-symbol hyperparameters: the table, the classifier factory, and calibration itself."""

import pytest
import torch

from torchsym.symbols.calibration import (
    CALIBRATION_SEED,
    SYMBOL_HYPERPARAMETERS,
    calibrate,
    symbol_classifier,
)
from torchsym.symbols.data import SYMBOL_FEATURES, symbol_data
from torchsym.symbols.features import PAIR_FEATURES, feature_map

DISTANCE = 12 + PAIR_FEATURES.index("distance")


@pytest.mark.parametrize("symbol", sorted(SYMBOL_FEATURES))
def test_table_has_one_lengthscale_per_feature(symbol):
    hp = SYMBOL_HYPERPARAMETERS[symbol]
    assert len(hp.lengthscale) == feature_map(SYMBOL_FEATURES[symbol]).dim
    assert all(v > 0 for v in hp.lengthscale) and hp.outputscale > 0
    assert hp.seed == CALIBRATION_SEED


def test_symbol_classifier_uses_the_table_and_falls_back_to_the_default():
    clf = symbol_classifier("close", iterations=7)
    assert clf.config["lengthscale"] == pytest.approx(SYMBOL_HYPERPARAMETERS["close"].lengthscale)
    assert clf.config["iterations"] == 7 and not clf.config["learn_hyperparameters"]
    assert symbol_classifier("left_of").config["lengthscale"] is None


def test_calibration_finds_the_feature_close_depends_on():
    hp = calibrate("close", n=150, iterations=150)
    assert len(hp.lengthscale) == 18 and hp.n == 150
    assert min(range(18), key=hp.lengthscale.__getitem__) == DISTANCE


def test_calibrated_kernel_learns_close_from_random_labels_where_the_default_does_not():
    data = symbol_data("close", 600, 600, seed=5)
    g = torch.Generator().manual_seed(0)
    rates = {"default": [], "calibrated": []}
    for _ in range(4):
        idx = torch.randperm(600, generator=g)[:21]
        for name, clf in (
            ("default", symbol_classifier("left_of")),
            ("calibrated", symbol_classifier("close")),
        ):
            p = clf.fit(data.X_bank[idx], data.y_bank[idx]).predict_proba(data.X_test)
            rates[name].append(float(((p > 0.5) == data.y_test.bool()).double().mean()))
    default, calibrated = (sum(v) / len(v) for v in rates.values())
    assert calibrated > 0.9 and calibrated > default + 0.1, rates


def test_bad_calibration_input():
    with pytest.raises(ValueError, match="n must be at least 2"):
        calibrate("close", n=1)
    with pytest.raises(KeyError, match="left_of"):
        calibrate("left_of", n=10)


@pytest.mark.slow
@pytest.mark.parametrize("symbol", sorted(SYMBOL_FEATURES))
def test_calibration_reproduces_the_table(symbol):
    hp = calibrate(symbol)
    want = SYMBOL_HYPERPARAMETERS[symbol]
    torch.testing.assert_close(
        torch.tensor(hp.lengthscale), torch.tensor(want.lengthscale), atol=0.03, rtol=0
    )
    assert hp.outputscale == pytest.approx(want.outputscale, abs=0.03)
