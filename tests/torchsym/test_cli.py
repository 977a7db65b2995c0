"""The ``torchsym`` command: state, learn, experiment and calibrate; one-line errors."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from scenegen import Ball, Box, Cylinder, Scene, SceneObject, Tray, save_scenes
from scenegen.samplers import sample_scene, scene_rng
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
SMALL = ["--queries", "3", "--pool", "120", "--test", "100", "--reference", "40",
         "--candidates", "30"]  # fmt: skip
TINY = ["--queries", "1", "--pool", "30", "--test", "20", "--reference", "10", "--candidates", "8"]


def _jsonl(path):
    return [json.loads(x) for x in path.read_text().splitlines()]


def test_cli_learn_small(tmp_path, capsys):
    """The legend, the scene of each question, progress on stderr, and the files beside it."""
    out = tmp_path / "close.pt"
    r = subprocess.run(
        [sys.executable, "-m", "torchsym.cli", "learn", "close", *SMALL, "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    legend, *rest = r.stdout.splitlines()
    assert legend.startswith("legend: b box, s ball, c cylinder, t tray") and "belief:" in legend
    assert "scene N: situation N of the 120 in the bank" in legend
    lines = [x for x in rest if x.startswith("query")]
    assert len(lines) == 4 and "test rate" in lines[-1] and len(rest) == 4
    assert "(initial example)" in lines[0]
    # progress from the start: the sampling bars, the first fit, the end
    stages = ["sampling close situations: 120 for the bank and 100 for the test set"]
    stages += ["sampling the bank", "120/120"]
    stages += ["sampling the test set", "100/100", "fitting the classifier", "saved "]
    assert [x for x in stages if x not in r.stderr] == []
    sym = Symbol.load(out)
    assert sym.name == "close" and sym.classifier.train_X.shape == (4, 18)
    # one JSON line per query: the very scene of the bank that was asked about, and the answer
    rows = _jsonl(tmp_path / "close.queries.jsonl")
    assert [row["asked"]["number"] for row in rows] == [0, 1, 2, 3]
    for line, row in zip(lines, rows, strict=True):
        asked, n = row["asked"], row["asked"]["scene"]
        assert (
            f"{asked['atom']} in scene {n}" in line
            and f"test rate {asked['test_rate']:.3f}" in line
        )
        assert ("-> yes" in line) == asked["label"] or asked["number"] == 0
        bank_scene = sample_scene("close", scene_rng(0, "close", n)).to_dict()
        assert {k: v for k, v in row.items() if k != "asked"} == bank_scene
        assert asked["atom"] == f"close({','.join(row['query']['args'])})"
    assert rows[0]["asked"]["label"] is True and rows[0]["asked"]["belief"] is None
    assert all(0.0 <= row["asked"]["belief"] <= 1.0 for row in rows[1:])
    # ... that `torchsym state` reads: the oracle agrees with each answer
    assert main(["state", str(tmp_path / "close.queries.jsonl"), "--json"]) == 0
    states = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [row["asked"]["atom"] in st for row, st in zip(rows, states, strict=True)] == [
        row["asked"]["label"] for row in rows
    ]
    png = (tmp_path / "close.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 5000
    bad = subprocess.run(
        [sys.executable, "-m", "torchsym.cli", "learn", "left_of"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "invalid choice" in bad.stderr.strip().splitlines()[-1]


@pytest.mark.parametrize("existing", ["x.pt", "x.queries.jsonl", "x.png"])
def test_cli_learn_never_replaces_an_output_without_force(tmp_path, capsys, existing):
    (tmp_path / existing).write_text("keep me\n")
    code = main(["learn", "close", *TINY, "-o", str(tmp_path / "x.pt")])
    err = capsys.readouterr().err
    assert code == 2 and err.strip().splitlines() == [
        "torchsym learn: loading torch and the models ...",  # the first line, before torch
        f"torchsym learn: error: {tmp_path / existing} exists (--force replaces it)",
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == [existing]
    assert (tmp_path / existing).read_text() == "keep me\n"


def test_cli_learn_force_replaces_and_an_interrupted_run_keeps_its_queries(
    tmp_path, capsys, monkeypatch
):
    """``--force`` writes afresh; Ctrl-C after the first question leaves its lines and picture.

    The queries run on one torch thread, and the caller's thread count comes back after them.
    """
    import torch

    from torchsym.active import Learner

    out = tmp_path / "close"  # without .pt: close, close.queries.jsonl, close.png
    (tmp_path / "close.queries.jsonl").write_text("old\n")
    step = Learner.step
    threads = []

    def interrupted(self, teacher):
        threads.append(torch.get_num_threads())
        if len(threads) == 2:
            raise KeyboardInterrupt
        return step(self, teacher)

    monkeypatch.setattr(Learner, "step", interrupted)
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        code = main(["learn", "close", *TINY[:1], "3", *TINY[2:], "-o", str(out), "--force"])
        seen = capsys.readouterr()
        assert code == 130 and "torchsym learn: interrupted" in seen.err
        assert torch.get_num_threads() == 2 and threads == [1, 1]
    finally:
        torch.set_num_threads(before)
    rows = _jsonl(tmp_path / "close.queries.jsonl")
    assert [row["asked"]["number"] for row in rows] == [0, 1]
    assert Symbol.load(out).classifier.train_X.shape == (2, 18)
    assert (tmp_path / "close.png").read_bytes().startswith(b"\x89PNG")
    assert len([x for x in seen.out.splitlines() if x.startswith("query")]) == 2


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
    captured = capsys.readouterr()
    legend, *lines = captured.out.splitlines()
    assert "the scene the robot built" in legend and "b box, s ball" in legend
    assert len(lines) == 3 and "(initial example, on the table)" in lines[0]
    assert all("built in 3 operations (1 failed" in x for x in lines[1:])
    assert (
        "sampling close situations: 50 for the test set" in captured.err
        and "query 2: choosing" in captured.err
    )
    assert Symbol.load(out).classifier.train_X.shape == (3, 18)
    rows = _jsonl(tmp_path / "close.queries.jsonl")
    assert [row["asked"].get("operations") for row in rows] == [None, 3, 3]
    assert all(row["asked"]["failed_operations"] == 1 for row in rows[1:])
    assert (tmp_path / "close.png").exists()


def test_cli_learn_with_a_noisy_teacher_marks_the_flips_and_tells_the_model(tmp_path, capsys):
    """--teacher-noise flips the oracle's answers (seeded); the model assumes that rate."""
    out = tmp_path / "u.pt"
    args = ["learn", "upright", *SMALL, "--queries", "8", "--teacher-noise", "0.4", "-o", str(out)]
    assert main(args) == 0
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("query")]
    rows = _jsonl(tmp_path / "u.queries.jsonl")
    flipped = [row["asked"]["flipped"] for row in rows]
    assert any(flipped[1:]) and not all(flipped[1:])
    assert [("(flipped)" in line) for line in lines[1:]] == flipped[1:]
    # the answer is the oracle's (`torchsym state`) unless it was flipped
    assert main(["state", str(tmp_path / "u.queries.jsonl"), "--json"]) == 0
    states = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    pairs = zip(rows, states, strict=True)
    assert [(row["asked"]["atom"] in st) != row["asked"]["label"] for row, st in pairs] == flipped
    assert Symbol.load(out).classifier.label_noise == 0.4
    assert main([*args, "--force", "--label-noise", "0"]) == 0
    assert Symbol.load(out).classifier.label_noise == 0.0
    assert main([*args, "--force", "--label-noise", "learn"]) == 0
    assert "learned label noise" in capsys.readouterr().err.strip().splitlines()[-1]
    assert 0 <= float(Symbol.load(out).classifier.label_noise) < 0.5


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--teacher-noise", "0.7"], "argument --teacher-noise: must be a flip rate in [0, 0.5)"),
        (["--teacher-noise", "learn"], "argument --teacher-noise: must be a flip rate"),
        (["--label-noise", "-1"], "argument --label-noise: must be a flip rate in [0, 0.5) or"),
        (["--label-noise", "often"], "got 'often'"),
    ],
)
def test_cli_learn_bad_noise_is_one_line_naming_the_argument(tmp_path, capsys, extra, needle):
    with pytest.raises(SystemExit) as e:
        main(["learn", "upright", *TINY, *extra, "-o", str(tmp_path / "x.pt")])
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and needle in err[-1] and "Traceback" not in "".join(err)
    assert list(tmp_path.iterdir()) == []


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


def test_cli_learn_says_something_before_torch_is_imported():
    """The first line comes before torch loads (seconds): ``import torchsym`` is lazy."""
    import subprocess
    import sys

    code = (
        "import sys, torchsym.cli\n"
        "assert 'torch' not in sys.modules, 'torch imported before the first line'\n"
        "import torchsym\n"
        "assert 'torch' not in sys.modules\n"
        "print(torchsym.Learner.__name__, torchsym.models.__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["Learner", "torchsym.models"]


@pytest.mark.parametrize(
    "command", ["learn close", "experiment -o out", "teach close", "cleanup -o out"]
)
@pytest.mark.parametrize(("extra", "want"), [([], 1), (["--threads", "2"], 2)])
def test_each_command_runs_on_its_threads_and_restores_the_count(command, extra, want, monkeypatch):
    """One thread by default; experiment 1 one per idle core (3 here, made up)."""
    import torch

    import torchsym.cli as cli

    monkeypatch.setattr(cli.threads, "idle_cores", lambda: 3)
    if command.startswith("experiment") and not extra:
        want = 3
    seen = []
    name = command.split()[0]
    monkeypatch.setitem(cli._COMMANDS, name, lambda a: seen.append(torch.get_num_threads()) or 0)
    before = torch.get_num_threads()
    assert main([*command.split(), *extra]) == 0
    assert seen == [want]
    assert torch.get_num_threads() == before


def test_experiment_with_the_robot_takes_one_thread(monkeypatch):
    import torch

    import torchsym.cli as cli

    monkeypatch.setattr(cli.threads, "idle_cores", lambda: 3)
    seen = []
    record = lambda a: seen.append(torch.get_num_threads()) or 0  # noqa: E731
    monkeypatch.setitem(cli._COMMANDS, "experiment", record)
    assert main(["experiment", "--robot", "-o", "out"]) == 0
    assert seen == [1]


def test_idle_cores_lies_between_one_and_the_core_count(monkeypatch):
    from torchsym import threads

    monkeypatch.setattr(threads.os, "cpu_count", lambda: 4)
    for load, want in ((0.0, 4), (1.2, 3), (3.6, 1), (9.0, 1)):
        monkeypatch.setattr(threads.os, "getloadavg", lambda load=load: (load, load, load))
        assert threads.idle_cores() == want


def test_threads_must_be_positive(capsys):
    with pytest.raises(SystemExit):
        main(["learn", "close", "--threads", "0"])
    assert "--threads" in capsys.readouterr().err


# ------------------------------------------------- nothing destroyed: issue 17's probes
def test_learn_never_writes_over_a_taught_symbol(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "close.pt").write_bytes(b"a person taught this")  # teach's default name
    assert main(["learn", "close", *SMALL]) == 0
    assert (tmp_path / "close.pt").read_bytes() == b"a person taught this"
    assert Symbol.load(tmp_path / "close.learned.pt").name == "close"
    assert (tmp_path / "close.learned.queries.jsonl").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_learn_refuses_an_unwritable_output_before_any_work(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["learn", "close", *SMALL, "-o", str(ro / "x.pt")]) == 2
    finally:
        ro.chmod(0o700)
    err = capsys.readouterr().err
    assert "cannot write in" in err and "sampling" not in err


def test_learn_refuses_an_output_under_a_file_before_any_work(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    assert main(["learn", "close", *SMALL, "-o", str(tmp_path / "f" / "x.pt")]) == 2
    err = capsys.readouterr().err
    assert "cannot write in" in err.strip().splitlines()[-1] and "sampling" not in err


def test_an_experiment_folder_with_results_is_kept_unless_overwrite(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "curves.csv").write_text("a finished run\n")
    (out / "config.json").write_text('{"finished": true}\n')
    args = ["experiment", "-o", str(out), "--symbols", "close", "--strategies", "random"]
    small = [
        "--runs",
        "2",
        "--queries",
        "2",
        "--test",
        "100",
        "--bank",
        "100",
        "--candidates",
        "20",
    ]
    assert main(args + small) == 2
    assert "holds an earlier run; pass --overwrite" in capsys.readouterr().err
    assert (out / "curves.csv").read_text() == "a finished run\n"
    assert main(args + small + ["--overwrite"]) == 0
    assert json.loads((out / "config.json").read_text())["finished"] is True


def test_a_killed_experiment_leaves_a_folder_that_says_it_is_unfinished(tmp_path, monkeypatch):
    import torchsym.experiments.simulated as simulated

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(simulated, "batched_runs", killed)
    out = tmp_path / "out"
    args = ["experiment", "-o", str(out), "--symbols", "close", "--runs", "2", "--queries", "2"]
    assert main([*args, "--test", "100", "--bank", "100", "--candidates", "20"]) == 130
    assert json.loads((out / "config.json").read_text())["finished"] is False


def test_ctrl_c_in_an_experiment_is_one_line(tmp_path):
    out = tmp_path / "out"
    p = subprocess.Popen(
        [sys.executable, "-m", "torchsym.cli", "experiment", "-o", str(out), "--symbols", "close"],
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (out / "config.json").exists():
        time.sleep(0.2)
    p.send_signal(signal.SIGINT)
    err = p.communicate(timeout=120)[1]
    assert p.returncode == 130 and "Traceback" not in err, err
    assert f"kept in {out}" in err.strip().splitlines()[-1]
    assert json.loads((out / "config.json").read_text())["finished"] is False


def test_learn_stops_when_no_question_is_worth_asking(tmp_path, capsys):
    out = tmp_path / "c.pt"
    assert main(["learn", "close", *SMALL, "-o", str(out), "--stop-when-gain-below", "0"]) == 0
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("query")]
    assert len(lines) == 4 and all("gain 0." in x and "estimated rate 0." in x for x in lines[1:])
    rows = _jsonl(tmp_path / "c.queries.jsonl")
    assert all(0.5 <= r["asked"]["estimated_rate"] <= 1.0 for r in rows[1:])
    out2 = tmp_path / "d.pt"
    assert main(["learn", "close", *SMALL, "-o", str(out2), "--stop-when-gain-below", "5"]) == 0
    printed = capsys.readouterr().out
    assert "stopped: no question would gain 5 nats or more" in printed
    assert [x for x in printed.splitlines() if x.startswith("query")][-1].startswith("query  0/")


@pytest.mark.parametrize("bad", ["-1", "nan", "inf", "lots"])
def test_learn_refuses_a_bad_gain_threshold_naming_it(bad):
    r = subprocess.run(
        [sys.executable, "-m", "torchsym.cli", "learn", "close", "--stop-when-gain-below", bad],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and "argument --stop-when-gain-below" in r.stderr.splitlines()[-1]
