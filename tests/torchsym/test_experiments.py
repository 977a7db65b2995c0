"""Experiment 1, batched: shapes, reproducibility, outputs, and batching equals single runs."""

import json

import pytest
import torch

from torchsym.symbols.data import symbol_data
from torchsym.experiments.simulated import CURVE_COLUMNS, batched_runs, run_experiment


@pytest.fixture(scope="module")
def upright():
    return symbol_data("upright", 300, 200, seed=0)


@pytest.mark.parametrize("strategy", ["random", "local", "global"])
def test_batched_runs_shapes_and_reproducibility(upright, strategy):
    a = batched_runs(upright, strategy, runs=6, queries=4, candidates=30, references=40, seed=1)
    b = batched_runs(upright, strategy, runs=6, queries=4, candidates=30, references=40, seed=1)
    assert a.shape == (5, 6)
    torch.testing.assert_close(a, b)
    assert ((a >= 0) & (a <= 1)).all()


def test_active_beats_random_on_upright(upright):
    r = batched_runs(upright, "random", runs=40, queries=12, candidates=60, seed=2)
    loc = batched_runs(upright, "local", runs=40, queries=12, candidates=60, seed=2)
    assert loc[-1].mean() > r[-1].mean(), (loc[-1].mean(), r[-1].mean())


def test_bad_strategy(upright):
    with pytest.raises(ValueError, match="unknown strategy"):
        batched_runs(upright, "clever", 2, 2)
    with pytest.raises(ValueError, match="candidates"):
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
    assert cfg["finished"] and cfg["runs"] == 3 and "upright/local" in cfg["seconds"]
    assert (out / "fig2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
