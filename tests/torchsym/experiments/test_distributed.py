"""Experiments 1-3 on Ray write the very bytes of the local executor; a killed run resumes.

The Ray tests start one local instance (``ray.init(num_cpus=2)``) and skip where the extra is
not installed (``pip install torchsym[ray]``; CI installs it).
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.torchsym.experiments.ray_support import needs_ray
from torchsym.cli import main
from torchsym.experiments.units import JOURNAL

EXP1 = ["experiment", "--symbols", "upright,close", "--runs", "4", "--block-runs", "2",
        "--queries", "3", "--bank", "300", "--test", "300", "--candidates", "30"]  # fmt: skip
EXP2 = ["experiment", "--robot", "--symbols", "upright", "--strategies", "random,global",
        "--runs", "2", "--queries", "1", "--candidates", "3", "--test", "200"]  # fmt: skip
EXP3 = ["cleanup", "--runs", "2", "--actions", "2", "--queries", "2", "--transitions", "16",
        "--episode", "8", "--pool", "30", "--candidates", "10", "--samples", "64",
        "--horizon", "2"]  # fmt: skip


def _same_outputs(a, b, names):
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


@needs_ray
@pytest.mark.usefixtures("ray_instance")
def test_experiment1_on_ray_writes_the_bytes_of_the_local_executor(tmp_path):
    assert main([*EXP1, "-o", str(tmp_path / "local")]) == 0
    assert main([*EXP1, "-o", str(tmp_path / "ray"), "--executor", "ray"]) == 0
    _same_outputs(tmp_path / "local", tmp_path / "ray", ["curves.csv"])
    config = json.loads((tmp_path / "ray" / "config.json").read_text())
    assert config["executor"] == "ray" and config["units"] == {"total": 12, "done": 12, "failed": 0}
    workers = {r["worker"] for r in _journal(tmp_path / "ray" / JOURNAL)}
    assert str(os.getpid()) not in {w.rsplit(":", 1)[1] for w in workers}  # not in this process


@needs_ray
@pytest.mark.slow
@pytest.mark.usefixtures("ray_instance")
def test_experiments_2_and_3_on_ray_write_the_bytes_of_the_local_executor(tmp_path):
    for name, args, files in (
        ("exp2", EXP2, ["builds.csv", "built.jsonl", "curves.csv"]),
        ("exp3", EXP3, ["rewards.csv", "runs.csv", "settings.csv"]),
    ):
        assert main([*args, "-o", str(tmp_path / f"{name}-local")]) == 0
        assert main([*args, "-o", str(tmp_path / f"{name}-ray"), "--executor", "ray"]) == 0
        _same_outputs(tmp_path / f"{name}-local", tmp_path / f"{name}-ray", files)
    rules = sorted(p.name for p in (tmp_path / "exp3-ray" / "rules").iterdir())
    assert rules and rules == sorted(p.name for p in (tmp_path / "exp3-local" / "rules").iterdir())


def _journal(path):
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def test_a_run_killed_with_sigkill_resumes_without_recomputing_a_finished_unit(tmp_path):
    args = [*EXP1, "--runs", "6", "--block-runs", "1", "--threads", "1"]  # 2 x 3 x 6 units
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert main([*args, "-o", str(whole)]) == 0
    cmd = [sys.executable, "-m", "torchsym.cli", *args, "-o", str(cut)]
    proc = subprocess.Popen(cmd, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while len(_journal(cut / JOURNAL)) < 3 and proc.poll() is None:
        assert time.monotonic() < deadline, "no unit finished in time"
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = _journal(cut / JOURNAL)
    assert 3 <= len(before) < 36, "the kill came after the run had ended"
    assert json.loads((cut / "config.json").read_text())["finished"] is False
    assert main([*args, "-o", str(cut), "--resume"]) == 0
    after = _journal(cut / JOURNAL)
    assert after[: len(before)] == before  # kept as they were
    assert sorted(r["key"] for r in after) == sorted(r["key"] for r in _journal(whole / JOURNAL))
    assert {r["worker"] for r in after[len(before) :]} == {f"{os.uname().nodename}:{os.getpid()}"}
    _same_outputs(whole, cut, ["curves.csv"])
    assert json.loads((cut / "config.json").read_text())["finished"] is True


def test_resume_refuses_a_folder_of_another_configuration(tmp_path, capsys):
    out = str(tmp_path / "run")
    assert main([*EXP1, "--symbols", "upright", "--strategies", "random", "-o", out]) == 0
    capsys.readouterr()
    code = main([*EXP1, "--symbols", "upright", "--strategies", "random", "--seed", "3",
                 "-o", out, "--resume"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and "--resume" in err[-1] and "differs in seed (was 0, now 3)" in err[-1]


def _ray_workers_running_a_unit():
    """The pids of Ray worker processes executing a unit now (their title is the task's)."""
    pids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/cmdline", "rb") as f:
                    if f.read().startswith(b"ray::run_unit"):
                        pids.append(int(d))
            except OSError:
                continue
    return pids


@needs_ray
@pytest.mark.skipif(not os.path.isdir("/proc"), reason="finds Ray's workers in /proc")
@pytest.mark.usefixtures("ray_instance")
def test_a_ray_worker_killed_mid_unit_leaves_the_outputs_of_an_uninterrupted_run(tmp_path):
    import threading

    killed = []

    def kill_one():
        deadline = time.monotonic() + 120
        while not killed and time.monotonic() < deadline:
            for pid in _ray_workers_running_a_unit():
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                break
            time.sleep(0.02)

    killer = threading.Thread(target=kill_one)
    killer.start()
    assert main([*EXP1, "-o", str(tmp_path / "ray"), "--executor", "ray"]) == 0
    killer.join()
    assert killed, "no Ray worker was seen running a unit"
    assert main([*EXP1, "-o", str(tmp_path / "local")]) == 0
    _same_outputs(tmp_path / "local", tmp_path / "ray", ["curves.csv"])
    keys = [r["key"] for r in _journal(tmp_path / "ray" / JOURNAL)]
    assert len(keys) == len(set(keys)) == 12
