"""Labelled data: the oracle's labels on the sampler's situations, independent test streams."""

import dataclasses

import pytest
import torch

from scenegen.oracles import holds
from scenegen.samplers import sample_scenes
from torchsym.errors import UnknownSymbolError
from torchsym.seeds import TEST_SEED_OFFSET
from torchsym.symbols import SYMBOLS, SymbolData, feature_map, labelled, situations, symbol_data


def test_symbol_data_labels_with_the_oracle():
    data = symbol_data("upright", 300, 200, seed=0)
    assert data.symbol == "upright" and data.fmap is feature_map("unary")
    pool = situations(sample_scenes("upright", 300, seed=0))
    want = torch.tensor([holds("upright", s.scene, *s.args) for s in pool], dtype=torch.float64)
    torch.testing.assert_close(data.y_bank, want)
    torch.testing.assert_close(data.X_bank, feature_map("unary")(pool))
    assert data.X_bank.shape == (300, 6) and data.X_test.shape == (200, 6)
    X, y = labelled("upright", 200, TEST_SEED_OFFSET)
    torch.testing.assert_close(data.X_test, X)
    torch.testing.assert_close(data.y_test, y)
    with pytest.raises(TypeError):  # keyword-only
        SymbolData("upright", data.fmap, X, y, X, y)  # type: ignore[misc]


@pytest.mark.parametrize("symbol", sorted(SYMBOLS))
def test_every_symbol_has_both_classes_and_its_feature_width(symbol):
    X, y = labelled(symbol, 60, seed=3)
    assert X.shape == (60, feature_map(SYMBOLS[symbol].features).dim)
    assert 0 < float(y.mean()) < 1


def test_unknown_symbol_is_a_clear_error(monkeypatch):
    # adapted: the registry's one message for any unregistered name
    with pytest.raises(UnknownSymbolError, match="unknown symbol 'left_of'") as e:
        symbol_data("left_of", 10, 10)
    assert isinstance(e.value, KeyError)
    with pytest.raises(KeyError, match=r"registered: \['close', 'inside', 'on', 'upright'\]"):
        labelled("left_of", 10, 0)
    monkeypatch.setitem(SYMBOLS, "on", dataclasses.replace(SYMBOLS["on"], oracle=None))
    with pytest.raises(UnknownSymbolError, match="'on' has no oracle to label"):
        labelled("on", 10, 0)


def test_worker_processes_sample_the_same_data():
    one = symbol_data("close", 12, 9, seed=4)
    two = symbol_data("close", 12, 9, seed=4, workers=2)
    for name in ("X_bank", "y_bank", "X_test", "y_test"):
        torch.testing.assert_close(getattr(two, name), getattr(one, name), atol=0, rtol=0)
    with pytest.raises(ValueError, match="workers must be at least 1, got 0"):
        labelled("close", 5, 0, workers=0)
