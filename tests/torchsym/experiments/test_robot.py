"""Experiment 2 with a fake builder: builds.csv, built.jsonl, curves.csv and fig3.png."""

import pytest

from scenegen.io import load_scenes
from tests.torchsym.fakes import perfect_builder, shifted_builder
from torchsym.errors import InputDataError, UnknownStrategyError, UnknownSymbolError
from torchsym.experiments import BUILD_COLUMNS, CURVE_COLUMNS, run_robot_experiment
from torchsym.experiments.robot import TIMING_COLUMNS


def test_robot_experiment_writes_builds_curves_and_fig3(tmp_path):
    progress = []
    out = run_robot_experiment(
        tmp_path / "exp2",
        symbols=("close",),
        strategies=("random", "local"),
        runs=2,
        queries=2,
        test=100,
        candidates=8,
        robot=object(),
        builder=shifted_builder(0.005),
        progress=progress.append,
    )
    assert [(p.done, p.total) for p in progress][-1] == (4, 4)  # a unit per run
    assert max(p.running for p in progress) == 1 and all(p.failed == 0 for p in progress)
    builds = (out / "builds.csv").read_text().splitlines()
    assert builds[0] == ",".join(BUILD_COLUMNS) and len(builds) == 1 + 2 * 2 * 2
    row = dict(zip(BUILD_COLUMNS, builds[1].split(","), strict=True))
    assert float(row["feature_error"]) > 0 and row["failed_operations"] == "1"
    assert (row["symbol"], row["strategy"], row["run"], row["query"]) == (
        "close",
        "random",
        "0",
        "1",
    )
    curves = (out / "curves.csv").read_text().splitlines()
    assert curves[0] == ",".join(CURVE_COLUMNS) and len(curves) == 1 + 2 * 3
    assert (out / "fig3.png").stat().st_size > 1000
    scenes = load_scenes(out / "built.jsonl")
    assert len(scenes) == 2 * (len(builds) - 1)
    tags = [s.extra["experiment2"] for s in scenes]
    assert [t["scene"] for t in tags[:2]] == ["planned", "built"]
    assert tags[1]["label"] == bool(int(row["label"])) and tags[1]["query"] == 1
    assert scenes[0].query == scenes[1].query and scenes[0].objects != scenes[1].objects
    timings = (out / "timings.csv").read_text().splitlines()
    assert timings[0] == ",".join(TIMING_COLUMNS) and len(timings) == len(builds)


def test_bad_arguments_are_refused_before_any_work(tmp_path):
    with pytest.raises(InputDataError, match="runs must be >= 1"):
        run_robot_experiment(tmp_path / "x", runs=0, robot=object(), builder=perfect_builder)
    with pytest.raises(UnknownSymbolError, match="left_of"):
        run_robot_experiment(
            tmp_path / "x", symbols=("left_of",), robot=object(), builder=perfect_builder
        )
    with pytest.raises(UnknownStrategyError, match="unknown strategy"):
        run_robot_experiment(
            tmp_path / "x", strategies=("greedy",), robot=object(), builder=perfect_builder
        )
    f = tmp_path / "a_file"
    f.write_text("keep me\n")
    with pytest.raises(InputDataError, match="exists and is not a folder"):
        run_robot_experiment(f, robot=object(), builder=perfect_builder)
    assert not (tmp_path / "x").exists() and f.read_text() == "keep me\n"
