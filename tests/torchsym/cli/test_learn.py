"""``torchsym learn`` with several questions per build (:mod:`torchsym.cli.learn`).

The option is parsed by :mod:`torchsym.cli`; these tests give :func:`run_learn` the parsed
namespace with ``questions_per_build`` set, as the option would.
"""

import argparse
import json

import pytest

from torchsym.cli import _parser
from torchsym.cli.learn import questions_per_build, run_learn

SMALL = ["--queries", "2", "--pool", "60", "--test", "60", "--reference", "20", "--candidates", "6"]


def _args(tmp_path, q):
    a = _parser().parse_args(["learn", "close", *SMALL, "-o", str(tmp_path / "c.pt")])
    a.questions_per_build = q
    return a


def test_each_build_asks_up_to_q_questions_about_one_scene(tmp_path, capsys):
    assert run_learn(_args(tmp_path, 3)) == 0
    rows = [json.loads(x) for x in (tmp_path / "c.queries.jsonl").read_text().splitlines()]
    builds = [r["asked"].get("build") for r in rows[1:]]
    assert builds and set(builds) <= {1, 2} and all(builds.count(b) <= 3 for b in (1, 2))
    for b in (1, 2):
        scenes = {r["asked"]["scene"] for r in rows[1:] if r["asked"]["build"] == b}
        atoms = [r["asked"]["atom"] for r in rows[1:] if r["asked"]["build"] == b]
        assert len(scenes) == 1 and len(set(atoms)) == len(atoms)  # one scene, no repeats
        assert all(r["asked"]["gain"] >= 0 for r in rows[1:])
    assert "build 1:" in capsys.readouterr().out
    assert (tmp_path / "c.pt").exists()


def test_all_asks_every_grounding_of_the_chosen_scene(tmp_path):
    assert run_learn(_args(tmp_path, "all")) == 0
    rows = [json.loads(x) for x in (tmp_path / "c.queries.jsonl").read_text().splitlines()]
    first = [r for r in rows[1:] if r["asked"]["build"] == 1]
    n = len(first[0]["objects"])
    assert len(first) == n * (n - 1)  # every ordered pair of distinct objects (close: all)


@pytest.mark.parametrize("text, want", [("1", 1), ("4", 4), ("all", "all")])
def test_the_option_type(text, want):
    assert questions_per_build(text) == want


@pytest.mark.parametrize("bad", ["0", "-2", "some", "1.5"])
def test_the_option_type_refuses_with_one_line(bad):
    with pytest.raises(argparse.ArgumentTypeError, match="integer >= 1 or 'all'"):
        questions_per_build(bad)
