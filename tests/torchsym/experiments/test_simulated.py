"""Experiment 1, batched: shapes, reproducibility, outputs, and batching equals single runs."""

import json

import pytest
import torch

from torchsym.errors import InputDataError, UnknownStrategyError
from torchsym.experiments import CURVE_COLUMNS, batched_runs, noisy_answers, run_experiment
from torchsym.symbols import symbol_classifier, symbol_data


def _fast():
    """The registry's classifier for upright with fewer optimiser steps (a fast, good fit)."""
    return symbol_classifier("upright", iterations=30, warm_iterations=20)


@pytest.fixture(scope="module")
def upright():
    return symbol_data("upright", 300, 200, seed=0)


@pytest.mark.parametrize("strategy", ["random", "local", "global"])
def test_batched_runs_shapes_and_reproducibility(upright, strategy):
    kw = {"runs": 6, "queries": 4, "candidates": 30, "references": 40, "classifier": _fast}
    a = batched_runs(upright, strategy, seed=1, **kw)
    b = batched_runs(upright, strategy, seed=1, **kw)
    assert a.shape == (5, 6)
    torch.testing.assert_close(a, b)
    assert ((a >= 0) & (a <= 1)).all()


def test_active_beats_random_on_upright(upright):
    kw = {"runs": 40, "queries": 12, "candidates": 60, "seed": 2, "classifier": _fast}
    r = batched_runs(upright, "random", **kw)
    loc = batched_runs(upright, "local", **kw)
    assert loc[-1].mean() > r[-1].mean(), (loc[-1].mean(), r[-1].mean())


def test_bad_strategy(upright):
    with pytest.raises(UnknownStrategyError, match="unknown strategy") as e:
        batched_runs(upright, "clever", 2, 2)
    assert isinstance(e.value, ValueError)
    with pytest.raises(InputDataError, match="candidates"):
        batched_runs(upright, "local", 2, 2, candidates=1000)


def test_run_experiment_writes_outputs(tmp_path):
    out = run_experiment(
        tmp_path / "exp",
        ["upright"],
        ["random", "local"],
        runs=3,
        queries=2,
        test=50,
        bank=80,
        candidates=20,
        references=20,
    )
    lines = (out / "curves.csv").read_text().splitlines()
    assert lines[0] == ",".join(CURVE_COLUMNS)
    assert len(lines) == 1 + 2 * 3
    rows = [x.split(",") for x in lines[1:]]
    assert [r[2] for r in rows[:3]] == ["0", "1", "2"] and all(r[5] == "3" for r in rows)
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["finished"] and cfg["runs"] == 3 and cfg["units"]["done"] == 2
    assert cfg["seconds"]["units"] > 0 and (out / "units.jsonl").read_text().count("\n") == 2
    assert (out / "fig2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_run_r_is_the_single_run_seeded_seed_plus_r(upright):
    """New contract: run ``r`` of a batch is seeded ``seed + r`` (its own generator)."""
    kw = {"queries": 2, "candidates": 30, "references": 40, "classifier": _fast}
    rates = batched_runs(upright, "global", runs=2, seed=4, **kw)
    for r in range(2):
        single = batched_runs(upright, "global", runs=1, seed=4 + r, **kw)
        torch.testing.assert_close(rates[:, r], single[:, 0], rtol=0, atol=1e-12)


def test_noisy_answers_flip_each_answer_with_probability_p_seeded_and_nested():
    labels = (torch.arange(400) % 3 == 0).to(torch.float64)
    a = noisy_answers(labels, 50, 0.1, seed=3)
    assert a.shape == (50, 400) and a.dtype == labels.dtype
    assert torch.equal(a, noisy_answers(labels, 50, 0.1, seed=3))
    flipped = a != labels
    assert abs(float(flipped.double().mean()) - 0.1) < 0.01
    more = noisy_answers(labels, 50, 0.2, seed=3) != labels
    assert (more | ~flipped).all()  # the same draws: the 10% flips are among the 20% ones
    assert torch.equal(noisy_answers(labels, 2, 0.0, seed=3), labels.expand(2, 400))
    with pytest.raises(InputDataError, match="noisy_answers: p must be in"):
        noisy_answers(labels, 2, 1.5, seed=0)


def test_batched_runs_ask_the_given_answers(upright):
    kw = {"runs": 3, "queries": 3, "candidates": 30, "references": 40, "seed": 5}
    exact = upright.y_bank.expand(3, -1)
    clean = batched_runs(upright, "global", classifier=_fast, **kw)
    torch.testing.assert_close(
        batched_runs(upright, "global", classifier=_fast, answers=exact, **kw),
        clean,
        rtol=0,
        atol=0,
    )
    noisy = noisy_answers(upright.y_bank, 3, 0.3, seed=1)

    def aware():
        return symbol_classifier("upright", label_noise=0.3)

    rates = batched_runs(upright, "global", classifier=aware, answers=noisy, **kw)
    assert rates.shape == (4, 3) and ((rates >= 0) & (rates <= 1)).all()
    torch.testing.assert_close(rates[0], clean[0], rtol=0, atol=0)  # the same first positive
    with pytest.raises(InputDataError, match=r"answers has shape \(2, 300\), expected"):
        batched_runs(upright, "global", classifier=_fast, answers=noisy[:2], **kw)
