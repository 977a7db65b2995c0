"""The terminal teacher, driven through its ``[y/n/s]`` prompt in a pseudo-terminal."""

import io
import os
import re
import sys

import pytest

from torchsym.symbols import Symbol
from torchsym.teach.records import read_session
from torchsym.teach.session import TeachingConfig, open_session
from torchsym.teach.terminal import parse_answer, run_terminal

pexpect = pytest.importorskip("pexpect", reason="needs pexpect (test extra)")

SMALL = ["--pool", "150", "--candidates", "30", "--reference", "30", "--test", "150"]
PROMPT = r"\[y/n/s\]: "


def _spawn(tmp_path, *extra):
    args = ["-m", "torchsym.cli", "teach", "on", "--teacher", "terminal", "--queries", "2"]
    args += ["--session", "s.jsonl", "-o", "on.pt", *SMALL, *extra]
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}  # as over ssh
    return pexpect.spawn(
        sys.executable, args, cwd=str(tmp_path), env=env, encoding="utf-8", timeout=90
    )


def test_parse_answer():
    assert [parse_answer(t) for t in ("y", "YES", " n ", "No", "s", "skip")] == [
        "yes",
        "yes",
        "no",
        "no",
        "skip",
        "skip",
    ]
    assert parse_answer("") is None and parse_answer("yep") is None


def test_the_terminal_teacher_through_its_prompt(tmp_path):
    child = _spawn(tmp_path)
    child.expect(r"Question 1 \(0 of 2 labels so far\)")
    child.expect(r"Is on\(([a-z]+ \d+), ([a-z]+ \d+)\) true here\?")
    first = child.match.group(1)
    child.expect(rf"\* {first} ")  # the arguments are marked in the description
    child.expect(r"the robot's probability that it holds: 0\.\d\d; expected gain")
    child.expect(r"pictures: (\S+front\.png), (\S+above\.png)")
    assert os.path.isfile(child.match.group(1)) and os.path.isfile(child.match.group(2))
    child.expect(PROMPT)
    child.sendline("perhaps")
    child.expect("please answer y")
    child.expect(PROMPT)
    child.sendline("y")
    child.expect(r"Question 2 \(1 of 2 labels so far\)")
    child.expect(PROMPT)
    child.sendline("s")
    child.expect(r"Question 3 \(1 of 2 labels so far\)")
    child.expect(r"test classification rate so far: \d\.\d\d\d")
    child.expect(PROMPT)
    child.sendline("n")
    child.expect(r"all 2 questions answered: 1 yes, 1 no, 1 skipped; test classification rate")
    child.expect("saved on.pt")
    child.expect("session file s.jsonl")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0
    recs = read_session(tmp_path / "s.jsonl", "on").records
    assert [r.answer for r in recs] == ["yes", "skip", "no"]
    assert Symbol.load(tmp_path / "on.pt").classifier.fitted


def test_end_of_input_stops_and_resume_continues(tmp_path):
    config = TeachingConfig(symbol="on", queries=2, pool=100, candidates=20, reference=20, test=100)
    path = tmp_path / "s.jsonl"
    typed = iter(["y"])

    def read(prompt):
        assert prompt.endswith("[y/n/s]: ")
        try:
            return next(typed)
        except StopIteration:
            raise EOFError from None

    out = io.StringIO()
    config, prev = open_session(path, config, resume=False)
    assert run_terminal(config, path, prev, tmp_path / "on.pt", read, out, False) == 0
    assert "stopped; 1 answers are in" in out.getvalue()
    asked = re.findall(r"Question 2 .*\n  (Is on.*)", out.getvalue())
    typed = iter(["n"])
    out = io.StringIO()
    config, prev = open_session(path, config, resume=True)
    assert run_terminal(config, path, prev, tmp_path / "on.pt", read, out, False) == 0
    text = out.getvalue()
    assert "resumed" in text and "all 2 questions answered: 1 yes, 1 no" in text
    assert re.search(r"Question 2 .*\n  (Is on.*)", text).group(1) == asked[0]
    assert [r.answer for r in read_session(path).records] == ["yes", "no"]


def test_u_takes_back_the_last_answer(tmp_path):
    config = TeachingConfig(symbol="on", queries=2, pool=100, candidates=20, reference=20, test=100)
    path = tmp_path / "s.jsonl"
    typed = iter(["u", "y", "u", "n", "y"])  # u before any answer is no answer
    out = io.StringIO()
    config, prev = open_session(path, config, resume=False)
    assert run_terminal(config, path, prev, None, lambda _: next(typed), out, False) == 0
    text = out.getvalue()
    assert "please answer y" in text and "taken back: that question again" in text
    assert text.count("Question 1 (0 of 2 labels so far)") == 2
    f = read_session(path)
    assert [r.answer for r in f.records] == ["no", "yes"] and f.undone == 1
