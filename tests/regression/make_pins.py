"""Write the numbers the re-cut must keep (run once, before moving code; kept for the record).

    python tests/regression/make_pins.py tests/regression/data

Each output is produced through the command line or a public entry point with fixed seeds:
``torchsym learn`` (stdout), ``torchsym experiment --robot`` with a seeded noisy fake builder
(builds.csv without the seconds column, curves.csv), ``torchsym cleanup`` (rewards.csv,
runs.csv), and two teaching sessions (bank and robot, demo mode) answered by the oracle
(the session files and the test rates).
"""

import csv
import json
import subprocess
import sys
from pathlib import Path

OUT = Path(sys.argv[1]).resolve()
OUT.mkdir(parents=True, exist_ok=True)
WORK = OUT / "_work"
WORK.mkdir(exist_ok=True)


def sh(*args: str) -> str:
    return subprocess.run(args, check=True, capture_output=True, text=True, cwd=WORK).stdout


pins: dict = {}
LEARN = [
    ["close", "--strategy", "global"],
    ["on", "--strategy", "local"],
    ["upright", "--strategy", "random"],
]
for args in LEARN:
    out = sh(
        "torchsym",
        "learn",
        *args,
        "--queries",
        "4",
        "--pool",
        "200",
        "--candidates",
        "30",
        "--reference",
        "30",
        "--test",
        "200",
        "-o",
        f"{args[0]}.pt",
    )
    lines = [ln for ln in out.splitlines() if ln.startswith("query")]
    pins["learn " + " ".join(args)] = lines
sh(
    "torchsym",
    "cleanup",
    "--runs",
    "2",
    "--queries",
    "4",
    "--actions",
    "3",
    "--transitions",
    "20",
    "--pool",
    "200",
    "--candidates",
    "20",
    "--samples",
    "50",
    "-o",
    "cl",
)
for name in ("rewards.csv", "runs.csv"):
    pins["cleanup " + name] = (WORK / "cl" / name).read_text().splitlines()

# experiment 2 with the tests' noisy fake builder, in-process
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from tests.torchsym.test_robot_learning import noisy  # noqa: E402
from torchsym.experiments import run_robot_experiment  # noqa: E402

run_robot_experiment(
    WORK / "rob",
    symbols=("close", "on"),
    runs=2,
    queries=3,
    test=200,
    candidates=8,
    seed=3,
    robot=object(),
    builder=noisy,
)
with open(WORK / "rob" / "builds.csv") as f:
    pins["robot builds.csv"] = [
        {k: v for k, v in r.items() if k != "seconds"} for r in csv.DictReader(f)
    ]
pins["robot curves.csv"] = (WORK / "rob" / "curves.csv").read_text().splitlines()

# teaching sessions in demo mode, answered by the oracle
from torchsym.teaching import TeachingConfig, TeachingSession, open_session, prepare  # noqa: E402

from scenegen.oracles import ORACLES  # noqa: E402

for robot in (False, True):
    config = TeachingConfig(
        "close", queries=4, pool=150, candidates=20, reference=20, test=150, seed=2, robot=robot
    )
    path = WORK / f"session-{'robot' if robot else 'bank'}.jsonl"
    path.unlink(missing_ok=True)
    config, prev = open_session(path, config, resume=False)
    kw = {"robot": object(), "builder": noisy} if robot else {}
    s = TeachingSession(prepare(config), config, path, prev, clock=lambda: 0.0, **kw)
    answers = []
    while (q := s.current_question()) is not None:
        a = "yes" if ORACLES["close"](q.situation.scene, *q.situation.args) else "no"
        if len(answers) == 1:
            a = "skip"
        answers.append(a)
        s.answer(q.id, a)
    s.close()
    key = "session robot" if robot else "session bank"
    pins[key] = {"answers": answers, "rates": s.rates, "records": path.read_text().splitlines()}
    (OUT / path.name).write_text(path.read_text())

(OUT / "pins.json").write_text(json.dumps(pins, indent=1) + "\n")
print("wrote", OUT / "pins.json")
