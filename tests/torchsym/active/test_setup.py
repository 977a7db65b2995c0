"""``learning_setup``: the bank, test set, references and unfitted symbol of learn and teach."""

import dataclasses

import pytest
import torch

from scenegen.samplers import sample_scenes
from torchsym.active import LearningSetup, learning_setup
from torchsym.errors import InputDataError, UnknownSymbolError
from torchsym.seeds import TEST_SEED_OFFSET
from torchsym.symbols import labelled, situations


def test_the_setup_is_the_seeded_bank_test_set_and_references():
    setup = learning_setup("close", pool=60, test=40, strategy="global", reference=15, seed=3)
    assert isinstance(setup, LearningSetup)
    bank = situations(sample_scenes("close", 60, seed=3))
    assert [s.scene.to_dict() for s in setup.pool] == [s.scene.to_dict() for s in bank]
    assert [s.args for s in setup.pool] == [s.args for s in bank]
    X, y = labelled("close", 40, 3 + TEST_SEED_OFFSET)
    torch.testing.assert_close(setup.X_test, X, rtol=0, atol=0)
    torch.testing.assert_close(setup.y_test, y, rtol=0, atol=0)
    # the references: the first 15 of a permutation seeded with the seed
    idx = torch.randperm(60, generator=torch.Generator().manual_seed(3))[:15].tolist()
    assert [r is setup.pool[i] for r, i in zip(setup.reference, idx, strict=True)] == [True] * 15
    sym = setup.symbol
    assert sym.name == "close" and sym.arity == 2 and sym.features.name == "binary"
    assert not sym.classifier.fitted
    with pytest.raises(dataclasses.FrozenInstanceError):
        setup.pool = []  # type: ignore[misc]


def test_only_global_has_references_and_test_none_has_no_test_set():
    local = learning_setup("upright", pool=30, test=None, strategy="local", reference=10)
    assert local.reference is None and local.X_test is None and local.y_test is None
    assert len(local.pool) == 30 and local.symbol.features.name == "unary"


def test_the_same_seed_gives_the_same_setup_and_seeds_torch():
    a = learning_setup("on", pool=25, test=20, strategy="random", reference=5, seed=1)
    after_a = torch.rand(3)
    b = learning_setup("on", pool=25, test=20, strategy="random", reference=5, seed=1)
    torch.testing.assert_close(torch.rand(3), after_a, rtol=0, atol=0)
    torch.testing.assert_close(a.X_test, b.X_test, rtol=0, atol=0)
    assert [s.scene.to_dict() for s in a.pool] == [s.scene.to_dict() for s in b.pool]
    assert a.symbol is not b.symbol  # a fresh, unfitted symbol each time


def test_an_unknown_symbol_is_refused():
    with pytest.raises(UnknownSymbolError, match="unknown symbol 'left_of'"):
        learning_setup("left_of", pool=10, test=None, strategy="local", reference=5)


def test_workers_sample_the_same_setup_and_progress_counts_each_scene():
    """Two sampling processes give the setup of one; progress hears 0..n per stage, in order."""
    heard = []
    one = learning_setup("close", pool=14, test=9, strategy="global", reference=5, seed=2)
    two = learning_setup(
        "close", pool=14, test=9, strategy="global", reference=5, seed=2, workers=2,
        progress=lambda stage, done, total: heard.append((stage, done, total)),
    )  # fmt: skip
    assert [s.scene.to_dict() for s in two.pool] == [s.scene.to_dict() for s in one.pool]
    assert [s.args for s in two.reference] == [s.args for s in one.reference]
    torch.testing.assert_close(two.X_test, one.X_test, rtol=0, atol=0)
    torch.testing.assert_close(two.y_test, one.y_test, rtol=0, atol=0)
    assert heard == [("bank", i, 14) for i in range(15)] + [("test", i, 9) for i in range(10)]


def test_progress_without_a_test_set_hears_only_the_bank():
    heard = []
    learning_setup("upright", pool=3, test=None, strategy="local", reference=1,
                   progress=lambda *p: heard.append(p))  # fmt: skip
    assert heard == [("bank", 0, 3), ("bank", 1, 3), ("bank", 2, 3), ("bank", 3, 3)]


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"workers": 0}, "workers must be at least 1, got 0"),
        ({"pool": -1}, "pool must be at least 0, got -1"),
        ({"test": -2}, "test must be at least 0, got -2"),
    ],
)
def test_bad_sizes_are_refused_naming_the_argument(kwargs, needle):
    args = {"pool": 5, "test": 3, "strategy": "local", "reference": 1, **kwargs}
    with pytest.raises(InputDataError, match=needle):
        learning_setup("upright", **args)


def test_the_label_noise_goes_to_the_classifier_and_is_checked_before_sampling(monkeypatch):
    setup = learning_setup("upright", 5, None, "local", 1, label_noise=0.1)
    assert setup.symbol.classifier.config["label_noise"] == 0.1
    assert (
        learning_setup("upright", 5, None, "local", 1).symbol.classifier.config["label_noise"]
        == 0.0
    )
    monkeypatch.setattr("torchsym.active.setup.sample_stages", None)  # nothing is sampled
    with pytest.raises(InputDataError, match=r"learning_setup: label_noise must be a flip rate"):
        learning_setup("upright", 5, None, "local", 1, label_noise=0.7)
