"""The re-cut of torchsym into subpackages kept behaviour: today's outputs equal the pinned ones.

``data/pins.json`` was written by ``make_pins.py`` with the code as it was before the re-cut
(the flat ``torchsym`` modules, ``ActiveLearner`` and ``RobotLearner``, commit ee6e3bc), for
fixed seeds; ``data/pins-nodemo.json`` and ``data/session-nodemo-*.jsonl`` the same way for
sessions without demo mode. Each
test reruns the same command or entry point and compares exactly (floats as printed).

The pins were written when every classifier was fitted by Adam; the Newton fit (issue 14) is
the default now, so these tests run with the ``adam_fit`` fixture (``conftest.py``), and
``test_experiment_1_small_curves_with_the_newton_fit_are_pinned`` pins the new default.

Experiment 1 is the one deliberate change: its ``R`` runs shared one random generator, so a
batched run could not equal ``R`` single learners; now run ``r`` has its own generator seeded
``seed + r``. Its curves are therefore compared statistically with the old ones.
"""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
from pathlib import Path

import pytest

from tests.torchsym.fakes import noisy_builder
from torchsym.cli import main

DATA = Path(__file__).parent / "data"
PINS = json.loads((DATA / "pins.json").read_text())


@pytest.fixture()
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.usefixtures("adam_fit")
@pytest.mark.parametrize(
    "args",
    [
        ["close", "--strategy", "global"],
        ["on", "--strategy", "local"],
        ["upright", "--strategy", "random"],
    ],
)
def test_learn_prints_the_pinned_queries(args, in_tmp, capsys):
    main(["learn", *args, "--queries", "4", "--pool", "200", "--candidates", "30",
          "--reference", "30", "--test", "200", "-o", f"{args[0]}.pt"])  # fmt: skip
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("query")]
    # the pins predate the scene index that each question now names ("in scene 44"): the
    # atoms, their order and the rates are what is pinned
    assert [re.sub(r" in scene \d+", "", ln) for ln in lines] == PINS["learn " + " ".join(args)]
    assert all(re.search(r" in scene \d+", ln) for ln in lines)


@pytest.mark.usefixtures("adam_fit")
def test_cleanup_writes_the_pinned_rewards_and_runs(in_tmp):
    main(["cleanup", "--runs", "2", "--queries", "4", "--actions", "3", "--transitions", "20",
          "--pool", "200", "--candidates", "20", "--samples", "50", "-o", "cl"])  # fmt: skip
    for name in ("rewards.csv", "runs.csv"):
        assert (in_tmp / "cl" / name).read_text().splitlines() == PINS["cleanup " + name]


@pytest.mark.usefixtures("adam_fit")
def test_robot_experiment_with_the_noisy_builder_is_pinned(in_tmp):
    from torchsym.experiments import run_robot_experiment

    out = run_robot_experiment(in_tmp / "rob", symbols=("close", "on"), runs=2, queries=3,
                               test=200, candidates=8, seed=3, robot=object(),
                               builder=noisy_builder)  # fmt: skip
    with open(out / "builds.csv") as f:
        rows = list(csv.DictReader(f))
    # the pinned columns are unchanged; regrasps, left_out and failures came later (issue 13)
    pinned = set(PINS["robot builds.csv"][0])
    assert [{k: r[k] for k in pinned} for r in rows] == PINS["robot builds.csv"]
    assert {"regrasps", "left_out", "failures"} <= set(rows[0])
    assert (out / "curves.csv").read_text().splitlines() == PINS["robot curves.csv"]


PINS.update(json.loads((DATA / "pins-nodemo.json").read_text()))

SESSIONS = {
    # demo mode: the oracle finds the first positive and scores the test set
    "bank": {"queries": 4, "seed": 2, "demo": True, "robot": False},
    "robot": {"queries": 4, "seed": 2, "demo": True, "robot": True},
    # without demo mode a person answers from the start (no's and a skip before the first yes)
    "nodemo bank": {"queries": 3, "seed": 5, "demo": False, "robot": False},
    "nodemo robot": {"queries": 3, "seed": 5, "demo": False, "robot": True},
}


def _session(path: Path, kind: str, resume: bool):
    from torchsym.teach import TeachingConfig, TeachingSession, open_session, prepare

    settings = SESSIONS[kind]
    config = TeachingConfig(symbol="close", pool=150, candidates=20, reference=20, test=150,
                            **settings)  # fmt: skip
    config, prev = open_session(path, config, resume=resume)
    kw = {"robot": object(), "builder": noisy_builder} if settings["robot"] else {}
    return TeachingSession(prepare(config), config, path, prev, clock=lambda: 0.0, **kw)


@pytest.mark.usefixtures("adam_fit")
@pytest.mark.parametrize("kind", list(SESSIONS))
def test_a_pinned_session_file_replays_and_a_new_one_writes_the_same_lines(kind, in_tmp):
    pinned = PINS[f"session {kind}"]
    name = f"session-{kind.replace(' ', '-')}.jsonl"
    # the file written before the re-cut resumes: every question replays, same rates
    shutil.copy(DATA / name, in_tmp / name)
    with _session(in_tmp / name, kind, resume=True) as old:
        assert old.finished
        assert [list(r) for r in old.rates] == pinned["rates"]
    # a new session answered the same way writes the same answer lines
    with _session(in_tmp / "new.jsonl", kind, resume=False) as new:
        for answer in pinned["answers"]:
            q = new.current_question()
            assert q is not None
            new.answer(q.id, answer)
        assert new.finished
        assert [list(r) for r in new.rates] == pinned["rates"]
    got = (in_tmp / "new.jsonl").read_text().splitlines()[1:]
    assert [_timeless(line) for line in got] == [_timeless(r) for r in pinned["records"][1:]]


def _timeless(line: str) -> dict:
    """An answer line without the build's wall-clock seconds (the one field that varies)."""
    d = json.loads(line)
    if d.get("build"):
        del d["build"]["seconds"]
    return d


@pytest.mark.usefixtures("adam_fit")
def test_experiment_1_small_curves_are_pinned(in_tmp):
    """The new behaviour (run ``r`` seeded ``seed + r``), pinned after the re-cut."""
    main(["experiment", "--symbols", "close,upright", "--runs", "3", "--queries", "4",
          "--test", "200", "--bank", "300", "--candidates", "20", "--references", "20",
          "-o", "e1"])  # fmt: skip
    want = (DATA / "experiment1-small-curves.csv").read_text()
    assert (in_tmp / "e1" / "curves.csv").read_text() == want


def test_experiment_1_small_curves_with_the_newton_fit_are_pinned(in_tmp):
    """The same experiment with the default fit (Newton steps, issue 14), pinned when it came.

    Against the Adam pins above, 22 of the 24 curve points are the same; the other two
    (``upright``, local, queries 1 and 4) differ by one test situation in one run: the two fits
    differ by Adam's convergence error, about ``1e-5`` of the ELBO.
    """
    main(["experiment", "--symbols", "close,upright", "--runs", "3", "--queries", "4",
          "--test", "200", "--bank", "300", "--candidates", "20", "--references", "20",
          "-o", "e1"])  # fmt: skip
    want = (DATA / "experiment1-small-curves-newton.csv").read_text()
    assert (in_tmp / "e1" / "curves.csv").read_text() == want


@pytest.mark.slow
def test_experiment_1_curves_agree_with_the_old_ones_within_noise(in_tmp):
    """200 runs per curve: mean rates over queries 1-8 within 3 standard errors of the old."""
    main(["experiment", "--symbols", "on,close", "--runs", "200", "--queries", "8",
          "--bank", "1000", "--test", "1000", "--candidates", "50", "--references", "50",
          "-o", "e1"])  # fmt: skip

    def table(path: Path) -> dict[tuple[str, str], list[tuple[float, float]]]:
        out: dict[tuple[str, str], list[tuple[float, float]]] = {}
        with open(path) as f:
            for r in csv.DictReader(f):
                if int(r["query"]) > 0:
                    key = (r["symbol"], r["strategy"])
                    out.setdefault(key, []).append((float(r["mean"]), float(r["std"])))
        return out

    old = table(DATA / "experiment1-old-curves.csv")
    new = table(in_tmp / "e1" / "curves.csv")
    assert old.keys() == new.keys()
    for key in old:
        m_old = sum(m for m, _ in old[key]) / len(old[key])
        m_new = sum(m for m, _ in new[key]) / len(new[key])
        se = math.sqrt(sum(s**2 for _, s in old[key] + new[key]) / len(old[key]) / 200)
        assert abs(m_new - m_old) < 3 * se, (key, m_old, m_new, se)
