"""The one registry of symbols: specs, calibrated classifiers, unknown names, Symbol objects."""

import dataclasses

import numpy as np
import pytest
import torch

from scenegen import Ball, Box, Cylinder, Scene, SceneObject
from scenegen.oracles import ORACLES
from scenegen.samplers import sample_scenes
from torchsym.errors import InputDataError, TorchsymError, UnknownSymbolError
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.seeds import CALIBRATION_SEED
from torchsym.symbols import (
    SYMBOLS,
    Hyperparameters,
    Symbol,
    SymbolSpec,
    feature_map,
    labelled,
    register_symbol,
    situations,
    symbol_classifier,
    symbol_spec,
)

PAPER = ["close", "inside", "on", "upright"]


def test_the_paper_symbols_are_registered_with_their_oracles():
    assert sorted(SYMBOLS) == PAPER
    for name in PAPER:
        spec = symbol_spec(name)
        assert spec.name == name and spec.has_oracle and spec.oracle is ORACLES[name]
        assert spec.arity == (1 if name == "upright" else 2)
        assert spec.features == ("unary" if name == "upright" else "binary")
        assert spec.feature_map() is feature_map(spec.features)
    with pytest.raises(dataclasses.FrozenInstanceError):
        symbol_spec("on").arity = 1  # type: ignore[misc]


@pytest.mark.parametrize("symbol", PAPER)
def test_table_has_one_lengthscale_per_feature(symbol):
    hp = SYMBOLS[symbol].hyperparameters
    assert len(hp.lengthscale) == feature_map(SYMBOLS[symbol].features).dim
    assert all(v > 0 for v in hp.lengthscale) and hp.outputscale > 0
    assert hp.seed == CALIBRATION_SEED


def test_symbol_classifier_uses_the_table_and_falls_back_to_the_default():
    clf = symbol_classifier("close", iterations=7)
    assert clf.config["lengthscale"] == pytest.approx(SYMBOLS["close"].hyperparameters.lengthscale)
    assert clf.config["outputscale"] == pytest.approx(SYMBOLS["close"].hyperparameters.outputscale)
    assert clf.config["iterations"] == 7 and not clf.config["learn_hyperparameters"]
    # adapted: the default is for a registered symbol without calibrated hyperparameters
    # (an unregistered name is now refused, below)
    uncalibrated = SymbolSpec(name="left_of", arity=2, features="binary")
    assert uncalibrated.classifier().config["lengthscale"] is None
    assert not uncalibrated.has_oracle
    ball = SceneObject("s1", Ball(0.03), np.array([0.0, 0.0, 0.03]))
    cube = SceneObject("b1", Box((0.05, 0.05, 0.05)), np.array([0.2, 0.0, 0.025]))
    with pytest.raises(UnknownSymbolError, match="'left_of' has no oracle"):
        uncalibrated.label(Scene((ball, cube)), ("s1", "b1"))


def test_unknown_symbols_are_one_error_everywhere():
    for call in (symbol_spec, symbol_classifier):
        with pytest.raises(UnknownSymbolError) as e:
            call("left_of")
        assert isinstance(e.value, KeyError) and isinstance(e.value, TorchsymError)
        msg = str(e.value)
        assert msg == f"unknown symbol 'left_of'; registered: {PAPER}"


def test_a_spec_is_checked():
    with pytest.raises(TorchsymError, match="arity 1 but its feature map 'binary' has arity 2"):
        SymbolSpec(name="x", arity=1, features="binary")
    with pytest.raises(TorchsymError, match="its oracle has arity"):
        SymbolSpec(name="x", arity=2, features="binary", oracle=ORACLES["upright"])
    hp = Hyperparameters(lengthscale=(1.0, 2.0), outputscale=1.0, n=10, seed=0)
    with pytest.raises(TorchsymError, match="2 lengthscales for 18 features"):
        SymbolSpec(name="x", arity=2, features="binary", hyperparameters=hp)
    with pytest.raises(TypeError):
        Hyperparameters((1.0,), 1.0, 10, 0)  # type: ignore[misc]


def test_register_symbol(monkeypatch):
    monkeypatch.setattr("torchsym.symbols.registry.SYMBOLS", dict(SYMBOLS))
    from torchsym.symbols import registry

    spec = SymbolSpec(name="left_of", arity=2, features="binary")
    assert register_symbol(spec) is spec and registry.SYMBOLS["left_of"] is spec
    assert registry.symbol_spec("left_of") is spec
    with pytest.raises(TorchsymError, match="'left_of' is already registered"):
        register_symbol(spec)
    other = dataclasses.replace(spec, oracle=ORACLES["close"])
    register_symbol(other, overwrite=True)
    assert registry.SYMBOLS["left_of"] is other and registry.symbol_spec("left_of").has_oracle
    assert "left_of" not in SYMBOLS  # the real registry is untouched


def test_upright_applies_to_objects_with_a_main_axis():
    ball = SceneObject("s1", Ball(0.03), np.array([0.0, 0.0, 0.03]))
    cube = SceneObject("k1", Box((0.05, 0.05, 0.05)), np.array([0.2, 0.0, 0.025]))
    can = SceneObject("c1", Cylinder(0.02, 0.12), np.array([-0.2, 0.0, 0.06]))
    scene = Scene((ball, cube, can))
    sym = symbol_spec("upright").symbol()
    assert sym.ground(scene) == [("c1",)]
    assert len(symbol_spec("on").symbol().ground(scene)) == 6


# ------------------------------------------------------------------------- Symbol objects
def test_symbol_validates_arity():
    with pytest.raises(ValueError, match="arity"):
        Symbol("on", 2, feature_map("unary"), GPSymbolClassifier())
    with pytest.raises(ValueError, match="arity must be 1 or 2"):
        Symbol("x", 3, feature_map("unary"), GPSymbolClassifier())


def test_symbol_save_load(tmp_path):
    sym = symbol_spec("close").symbol(iterations=60)
    assert sym.name == "close" and sym.arity == 2 and sym.features.name == "binary"
    assert not sym.classifier.fitted
    X, y = labelled("close", 13, seed=1)
    sym.classifier.fit(X, y)
    sym.save(tmp_path / "close.pt")
    back = Symbol.load(tmp_path / "close.pt")
    assert back.name == "close" and back.arity == 2 and back.features.name == "binary"
    pool = situations(sample_scenes("close", 30, seed=2))
    torch.testing.assert_close(back.probability(pool), sym.probability(pool))
    assert back.probability([]).shape == (0,)
    torch.save({"x": 1}, tmp_path / "bad.pt")
    with pytest.raises(InputDataError, match="not a saved torchsym Symbol") as e:
        Symbol.load(tmp_path / "bad.pt")
    assert isinstance(e.value, ValueError)


def test_a_spec_takes_its_domain_from_its_oracle():
    from scenegen.oracles import ORACLES
    from torchsym.symbols import SymbolSpec

    spec = SymbolSpec(name="upright_again", arity=1, features="unary", oracle=ORACLES["upright"])
    assert spec.domain is not None
    assert (
        SymbolSpec(name="on_again", arity=2, features="binary", oracle=ORACLES["on"]).domain is None
    )
