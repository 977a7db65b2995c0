"""Labelled data: the oracle's labels on the sampler's situations, independent test streams."""

import pytest
import torch

from scenegen.oracles import holds
from scenegen.samplers import sample_scenes
from torchsym.symbols.data import SYMBOL_FEATURES, TEST_SEED_OFFSET, labelled, symbol_data
from torchsym.symbols.features import feature_map, situations


def test_symbol_data_labels_with_the_oracle():
    data = symbol_data("upright", 300, 200, seed=0)
    pool = situations(sample_scenes("upright", 300, seed=0))
    want = torch.tensor([holds("upright", s.scene, *s.args) for s in pool], dtype=torch.float64)
    torch.testing.assert_close(data.y_bank, want)
    torch.testing.assert_close(data.X_bank, feature_map("unary")(pool))
    assert data.X_bank.shape == (300, 6) and data.X_test.shape == (200, 6)
    X, y = labelled("upright", 200, TEST_SEED_OFFSET)
    torch.testing.assert_close(data.X_test, X)
    torch.testing.assert_close(data.y_test, y)


@pytest.mark.parametrize("symbol", sorted(SYMBOL_FEATURES))
def test_every_symbol_has_both_classes_and_its_feature_width(symbol):
    X, y = labelled(symbol, 60, seed=3)
    assert X.shape == (60, feature_map(SYMBOL_FEATURES[symbol]).dim)
    assert 0 < float(y.mean()) < 1


def test_unknown_symbol_is_a_clear_error():
    with pytest.raises(KeyError, match="no oracle and feature map for symbol 'left_of'"):
        symbol_data("left_of", 10, 10)
    with pytest.raises(KeyError, match="known: \\['close', 'inside', 'on', 'upright'\\]"):
        labelled("left_of", 10, 0)
