"""Experiment 3 end to end through the command line, at tiny sizes; bad arguments."""

import csv
import json

import pytest

from torchsym.cli import main
from torchsym.experiments.cleanup import (
    REWARD_COLUMNS,
    RUN_COLUMNS,
    SETTING_COLUMNS,
    TIMING_COLUMNS,
)
from torchsym.relational.rules import parse_rules

TINY = [
    "--runs", "1", "--actions", "3", "--queries", "2", "--transitions", "16", "--episode", "8",
    "--pool", "30", "--candidates", "10", "--samples", "64", "--horizon", "2",
]  # fmt: skip


def rows(path):
    with open(path, encoding="utf-8") as f:
        return list(csv.reader(f))


def test_a_tiny_run_writes_every_output(tmp_path, capsys):
    out = tmp_path / "exp3"
    assert main(["cleanup", "-o", str(out), *TINY]) == 0
    assert "wrote" in capsys.readouterr().err
    rewards = rows(out / "rewards.csv")
    assert tuple(rewards[0]) == REWARD_COLUMNS
    settings = [(r[0], r[1]) for r in rewards[1:]]
    assert list(dict.fromkeys(settings)) == [
        ("active", "2"),
        ("random", "2"),
        ("oracle", "0"),
        ("optimal", "0"),
    ]
    assert len(rewards) == 1 + 4 * 4  # steps 0..3 per setting
    for r in rewards[1:]:
        assert r[5] == "1" and float(r[4]) == 0.0  # one run: std 0
        if r[2] == "0":
            assert float(r[3]) == 0.0  # before the first action
    runs = rows(out / "runs.csv")
    assert tuple(runs[0]) == RUN_COLUMNS and len(runs) == 1 + 4 * 3
    assert tuple(rows(out / "settings.csv")[0]) == SETTING_COLUMNS
    assert (out / "fig5.png").stat().st_size > 0
    texts = sorted((out / "rules").glob("*.txt"))
    names = [p.name for p in texts]
    assert names == ["active-2-run0.txt", "oracle-0-run0.txt", "random-2-run0.txt"]
    for p in texts:
        assert len(list(parse_rules(p.read_text(encoding="utf-8")))) >= 1
    config = json.loads((out / "config.json").read_text())
    assert config["finished"] and config["units"]["done"] == 1 and config["queries"] == [2]
    timings = rows(out / "timings.csv")
    assert tuple(timings[0]) == TIMING_COLUMNS and len(timings) == 1 + 3


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--groundings", "active,psychic"], "--groundings: unknown ['psychic']"),
        (["--queries", "10,x"], "--queries: expected whole numbers"),
        (["--queries", "0"], "--queries: expected whole numbers"),
        (["--pool", "5", "--queries", "10"], "pool (5) must exceed the largest queries"),
        (["--discount", "1.5"], "discount must be in (0, 1]"),
        (["-o", "{file}"], "exists and is not a folder"),
    ],
)
def test_bad_arguments_are_one_line_before_any_work(tmp_path, capsys, extra, needle):
    f = tmp_path / "a_file"
    f.write_text("keep me\n")
    code = main(["cleanup", "-o", str(tmp_path / "out"), *[x.format(file=f) for x in extra]])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1, err
    assert f.read_text() == "keep me\n" and not (tmp_path / "out" / "rewards.csv").exists()


def test_a_count_below_one_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as e:
        main(["cleanup", "-o", "x", "--runs", "0"])
    assert e.value.code == 2 and "--runs: must be >= 1" in capsys.readouterr().err
