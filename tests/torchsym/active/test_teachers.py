"""The simulated teachers: the oracle from the registry, and a noisy oracle."""

import dataclasses

import pytest
import torch

from scenegen.oracles import holds
from scenegen.samplers import sample_scenes
from torchsym.active import NoisyTeacher, OracleTeacher, Teacher
from torchsym.errors import InputDataError, UnknownSymbolError
from torchsym.symbols import SYMBOLS, situations


@pytest.fixture(scope="module")
def close_pool():
    return situations(sample_scenes("close", 50, seed=1))


def test_oracle_teacher_answers_with_the_oracle_and_counts(close_pool):
    t = OracleTeacher("close")
    assert isinstance(t, Teacher)
    labels = [t.label(s) for s in close_pool]
    assert labels == [holds("close", s.scene, *s.args) for s in close_pool]
    assert t.queries == 50
    assert 0 < sum(labels) < 50  # both answers occur


def test_noisy_teacher_flips_with_probability_p(close_pool):
    labels = [OracleTeacher("close").label(s) for s in close_pool]
    always = NoisyTeacher(OracleTeacher("close"), p=1.0)
    assert [always.label(s) for s in close_pool[:20]] == [not v for v in labels[:20]]
    never = NoisyTeacher(OracleTeacher("close"), p=0.0)
    assert [never.label(s) for s in close_pool] == labels
    half = NoisyTeacher(OracleTeacher("close"), p=0.3, seed=4)
    flips = [half.label(s) != v for s, v in zip(close_pool, labels, strict=True)]
    rate = torch.tensor(flips, dtype=torch.float64).mean()
    assert 0.1 < float(rate) < 0.5
    again = NoisyTeacher(OracleTeacher("close"), p=0.3, seed=4)  # seeded: the same flips
    assert [again.label(s) != v for s, v in zip(close_pool, labels, strict=True)] == flips


def test_bad_teachers_raise_the_package_errors(monkeypatch):
    # adapted: an unregistered name is now the registry's UnknownSymbolError (a KeyError)
    with pytest.raises(UnknownSymbolError, match="unknown symbol 'left_of'") as e:
        OracleTeacher("left_of")
    assert isinstance(e.value, KeyError)
    # a registered symbol that only a person can teach has no oracle
    monkeypatch.setitem(SYMBOLS, "on", dataclasses.replace(SYMBOLS["on"], oracle=None))
    with pytest.raises(UnknownSymbolError, match="'on' has no oracle"):
        OracleTeacher("on")
    with pytest.raises(InputDataError, match="p must be") as v:
        NoisyTeacher(OracleTeacher("close"), 1.5)
    assert isinstance(v.value, ValueError)


def test_noisy_teacher_records_which_answers_it_flipped(close_pool):
    labels = [OracleTeacher("close").label(s) for s in close_pool]
    t = NoisyTeacher(OracleTeacher("close"), p=0.3, seed=4)
    answers = [t.label(s) for s in close_pool]
    assert t.flipped == [a != v for a, v in zip(answers, labels, strict=True)]
    assert 0 < sum(t.flipped) < len(close_pool)
