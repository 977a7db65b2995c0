"""Fuzzing the symbol files: a damaged file loads or raises InputDataError naming it.

Two kinds of damage: the bytes of a saved symbol (torch's zip format), and the values of the
saved dict (the right format entry, wrong types and shapes inside), written back with
``torch.save`` so that only torchsym's own checks stand between them and the classifier.
"""

import io
import warnings

import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from tests.fuzzing import FUZZ, damaged_bytes
from torchsym.errors import InputDataError
from torchsym.symbols import Symbol, symbol_spec

ODD = st.one_of(
    st.none(),
    st.integers(-3, 3),
    st.text(max_size=5),
    st.just(torch.zeros(0)),
    st.just(torch.ones(2, 3)),
    st.just(torch.tensor([float("nan")])),
    st.just({}),
)


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    g = torch.Generator().manual_seed(0)
    X = torch.randn(6, 18, generator=g, dtype=torch.float64)
    y = torch.tensor([1.0, 0.0, 1.0, 0.0, 1.0, 0.0], dtype=torch.float64)
    sym = symbol_spec("on").symbol()
    sym.classifier.fit(X, y)
    path = tmp_path_factory.mktemp("sym") / "on.pt"
    sym.save(path)
    return path


def _paths(d, prefix=()):
    out = []
    for k, v in d.items():
        out.append((*prefix, k))
        if isinstance(v, dict):
            out += _paths(v, (*prefix, k))
    return out


def _loads_or_names_the_file(path) -> None:
    try:
        with warnings.catch_warnings():  # e.g. GPyTorch's note on an old strategy: still loads
            warnings.simplefilter("ignore")
            Symbol.load(path)
    except InputDataError as e:
        assert str(path) in str(e), str(e)


@FUZZ
@given(data=st.data())
def test_damaged_symbol_bytes_load_or_name_the_file(tmp_path_factory, saved, data):
    path = tmp_path_factory.mktemp("b") / "on.pt"
    path.write_bytes(data.draw(damaged_bytes(saved.read_bytes())))
    _loads_or_names_the_file(path)


@FUZZ
@given(data=st.data())
def test_damaged_symbol_values_load_or_name_the_file(tmp_path_factory, saved, data):
    d = torch.load(saved, weights_only=True)
    keys = data.draw(st.sampled_from([p for p in _paths(d) if p != ("format",)]))
    target = d
    for k in keys[:-1]:
        target = target[k]
    if data.draw(st.booleans()):
        target.pop(keys[-1])
    else:
        target[keys[-1]] = data.draw(ODD)
    buf = io.BytesIO()
    torch.save(d, buf)
    path = tmp_path_factory.mktemp("v") / "on.pt"
    path.write_bytes(buf.getvalue())
    _loads_or_names_the_file(path)
