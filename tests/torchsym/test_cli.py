"""The ``torchsym`` command: state, learn, experiment and calibrate; one-line errors."""

import json
import subprocess
import sys

import numpy as np
import pytest

from scenegen import Ball, Box, Cylinder, Scene, SceneObject, Tray, save_scenes
from torchsym.cli import main
from torchsym.symbols import Symbol, symbolic_state


def _scene():
    b = SceneObject("b1", Box((0.06, 0.06, 0.06)), np.array([0.0, 0.0, 0.03]))
    s = SceneObject("s1", Ball(0.03), np.array([0.0, 0.0, 0.09]))
    c = SceneObject("c1", Cylinder(0.02, 0.12), np.array([0.3, 0.0, 0.06]))
    t = SceneObject("t1", Tray((0.3, 0.2, 0.05), 0.01), np.array([-0.3, 0.0, 0.025]))
    return Scene((b, s, c, t))


# ------------------------------------------------------------------------------ state
def test_cli_state(tmp_path, capsys):
    f = tmp_path / "s.jsonl"
    save_scenes(f, [_scene(), _scene()])
    assert main(["state", str(f), "--index", "1", "--json"]) == 0
    atoms = json.loads(capsys.readouterr().out)
    assert atoms == sorted(symbolic_state(_scene()))
    assert main(["state", str(f), "--symbols", "upright"]) == 0
    assert capsys.readouterr().out.splitlines() == ["0: upright(c1)", "1: upright(c1)"]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["state", "/no/such.jsonl"], "no such file"),
        (["state", "{f}", "--symbols", "left_of"], "no oracle"),
        (["state", "{f}", "--index", "7"], "no such scene"),
        (["nope"], "invalid choice"),
    ],
)
def test_cli_errors_are_one_line(tmp_path, args, needle):
    f = tmp_path / "s.jsonl"
    save_scenes(f, [_scene()])
    r = subprocess.run(
        [sys.executable, "-m", "torchsym.cli", *(a.format(f=f) for a in args)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    assert needle in r.stderr.strip().splitlines()[-1] and "Traceback" not in r.stderr


# ------------------------------------------------------------------------------ learn
def test_cli_learn_small(tmp_path):
    out = tmp_path / "close.pt"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "torchsym.cli",
            "learn",
            "close",
            "--strategy",
            "global",
            "--queries",
            "3",
            "--pool",
            "120",
            "--test",
            "100",
            "--reference",
            "40",
            "--candidates",
            "30",
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    lines = [x for x in r.stdout.splitlines() if x.startswith("query")]
    assert len(lines) == 4 and "test rate" in lines[-1]
    assert "(initial example)" in lines[0]
    sym = Symbol.load(out)
    assert sym.name == "close" and sym.classifier.train_X.shape == (4, 18)
    bad = subprocess.run(
        [sys.executable, "-m", "torchsym.cli", "learn", "left_of"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "invalid choice" in bad.stderr.strip().splitlines()[-1]


def test_cli_learn_with_the_robot_uses_the_robot_source(tmp_path, capsys, monkeypatch):
    """``learn --robot`` with the fake builder: each line says how the query was built."""
    import torch

    from tests.torchsym.fakes import noisy_builder
    from torchsym.active import robot

    monkeypatch.setattr(torch, "set_num_threads", lambda n: None)  # leave the test's threads

    class FakeRobotSource(robot.RobotSource):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **{**kwargs, "robot": object(), "builder": noisy_builder})

    monkeypatch.setattr("torchsym.active.RobotSource", FakeRobotSource)
    out = tmp_path / "close.pt"
    code = main(["learn", "close", "--robot", "--strategy", "local", "--queries", "2",
                 "--pool", "30", "--test", "50", "--candidates", "8", "-o", str(out)])  # fmt: skip
    assert code == 0
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("query")]
    assert len(lines) == 3 and "(initial example, on the table)" in lines[0]
    assert all("built in 3 operations (1 failed" in x for x in lines[1:])
    assert Symbol.load(out).classifier.train_X.shape == (3, 18)


# ------------------------------------------------------------------------------ experiment
@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--candidates", "6000"], "candidates (6000) must be at least 1 and below bank (100)"),
        (["--references", "200"], "references (200) must be between 1 and bank (100)"),
        (["--symbols", "left_of"], "--symbols: unknown ['left_of']"),
        (["--strategies", "greedy"], "--strategies: unknown ['greedy']"),
        (["-o", "{file}"], "exists and is not a folder"),
    ],
)
def test_experiment_bad_input_is_one_line_before_any_work(tmp_path, capsys, extra, needle):
    f = tmp_path / "a_file"
    f.write_text("keep me\n")
    args = ["experiment", "-o", str(tmp_path / "out"), "--bank", "100", "--candidates", "50"]
    code = main(args + [x.format(file=f) for x in extra])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1, err
    assert f.read_text() == "keep me\n" and not (tmp_path / "out" / "curves.csv").exists()


# ------------------------------------------------------------------------------ calibrate
def test_calibrate_prints_the_hyperparameters(capsys):
    assert main(["calibrate", "upright", "-n", "60", "--iterations", "20"]) == 0
    got = json.loads(capsys.readouterr().out)["upright"]
    assert len(got["lengthscale"]) == 6 and got["n"] == 60 and got["outputscale"] > 0


def test_calibrate_rejects_a_tiny_set(capsys):
    with pytest.raises(SystemExit):
        main(["calibrate", "upright", "-n", "1"])
    assert "-n: must be >= 2" in capsys.readouterr().err
