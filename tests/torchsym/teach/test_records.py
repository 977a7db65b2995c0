"""Session files: durable appends, a corrupt last line skipped and reported, refusals."""

import dataclasses
import json
import logging
import os
import re

import pytest

from torchsym.errors import TorchsymError
from torchsym.teach.records import (
    AnswerRecord,
    BuildRecord,
    SessionError,
    SessionHeader,
    SessionWriter,
    read_session,
)


def _header(symbol="on", features="binary"):
    return SessionHeader(
        symbol=symbol, features=features, strategy="global", seed=0, pool=200, candidates=50,
        reference=50, test=200, demo=True, robot=False, created=1.0,
    )  # fmt: skip


def _record(n, answer="yes"):
    return AnswerRecord(
        question=n,
        phase="query",
        index=10 + n,
        situation={"objects": []},
        args=("s1", "b1"),
        features=(0.5, -1.25, 3.0),
        answer=answer,
        asked=100.0 + n,
        answered=101.0 + n,
        belief=0.25,
        gain=0.01,
    )


def _write(path, n):
    with SessionWriter(path, header=_header()) as w:
        for i in range(1, n + 1):
            w.append(_record(i, ("yes", "no", "skip")[i % 3]))


def test_round_trip_and_every_append_is_fsynced(tmp_path, monkeypatch):
    synced = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real(fd))[1])
    path = tmp_path / "s.jsonl"
    with SessionWriter(path, header=_header()) as w:
        base = len(synced)
        for i in range(1, 4):
            w.append(_record(i, ("yes", "no", "skip")[i % 3]))
            # on disk (and fsynced) when append returns
            assert len(synced) == base + i
            assert len(path.read_text().splitlines()) == 1 + i
    s = read_session(path, "on", "binary")
    assert s.header == _header() and s.corrupt_line is None
    assert [r.answer for r in s.records] == ["no", "skip", "yes"]
    assert s.records[0] == _record(1, "no")
    assert [r.label for r in s.records] == [False, None, True]
    assert s.valid_bytes == path.stat().st_size
    first = json.loads(path.read_text().splitlines()[0])
    assert first["format"] == "torchsym.TeachingSession/1" and first["symbol"] == "on"


def test_a_new_session_never_overwrites(tmp_path):
    path = tmp_path / "s.jsonl"
    path.write_text("precious\n")
    with pytest.raises(FileExistsError):
        SessionWriter(path, header=_header())
    assert path.read_text() == "precious\n"


def test_corrupt_last_line_is_reported_skipped_and_cut_on_resume(tmp_path, caplog):
    path = tmp_path / "s.jsonl"
    _write(path, 3)
    good = path.read_bytes()
    with open(path, "ab") as f:
        f.write(b'{"question": 4, "phase": "que')  # a crash in the middle of a write
    with caplog.at_level(logging.WARNING, logger="torchsym.teach.records"):
        s = read_session(path, "on")
    assert s.corrupt_line == 5 and len(s.records) == 3 and s.valid_bytes == len(good)
    assert f"{path}, line 5" in caplog.text and "corrupt" in caplog.text
    with caplog.at_level(logging.WARNING, logger="torchsym.teach.records"):
        w = SessionWriter(path, resume=s)
    w.append(_record(4))
    w.close()
    assert path.read_bytes().startswith(good)
    again = read_session(path)
    assert again.corrupt_line is None and [r.question for r in again.records] == [1, 2, 3, 4]
    kept = path.with_name(path.name + ".corrupt").read_bytes()
    assert kept.startswith(b'{"question": 4, "phase": "que')


def test_a_complete_but_invalid_last_line_is_skipped_too(tmp_path):
    path = tmp_path / "s.jsonl"
    _write(path, 2)
    with open(path, "a") as f:
        f.write('{"question": 3}\n')
    s = read_session(path)
    assert s.corrupt_line == 4 and len(s.records) == 2


def test_a_corrupt_middle_line_is_refused_with_file_and_line(tmp_path):
    path = tmp_path / "s.jsonl"
    _write(path, 3)
    lines = path.read_text().splitlines(keepends=True)
    lines[2] = lines[2][:20] + "\n"
    path.write_text("".join(lines))
    with pytest.raises(SessionError, match=rf"{path}, line 3: corrupt line"):
        read_session(path)


@pytest.mark.parametrize(
    ("symbol", "features", "needle"),
    [
        ("close", "binary", "is a session for 'on' (feature map 'binary'), not for 'close'"),
        ("on", "unary", "not for 'on' (feature map 'unary')"),
    ],
)
def test_a_session_for_another_symbol_or_feature_map_is_refused(tmp_path, symbol, features, needle):
    path = tmp_path / "s.jsonl"
    _write(path, 1)
    with pytest.raises(SessionError, match=re.escape(needle)):
        read_session(path, symbol, features)


def test_not_a_session(tmp_path):
    empty = tmp_path / "empty.jsonl"
    empty.write_text("\n")
    with pytest.raises(SessionError, match="empty session file"):
        read_session(empty)
    scenes = tmp_path / "scenes.jsonl"
    scenes.write_text('{"objects": []}\n')
    with pytest.raises(SessionError, match=r"line 1: not a teaching session"):
        read_session(scenes)
    bad = tmp_path / "bad.jsonl"
    bad.write_text(json.dumps({**_header().to_dict(), "seed": "zero"}) + "\n")
    with pytest.raises(SessionError, match="field 'seed' has the wrong type"):
        read_session(bad)


def test_out_of_order_records_are_refused(tmp_path):
    path = tmp_path / "s.jsonl"
    with SessionWriter(path, header=_header()) as w:
        w.append(_record(1))
        w.append(_record(3))
        w.append(_record(4))
    with pytest.raises(SessionError, match="line 3: question 3 out of order"):
        read_session(path)


def test_non_finite_beliefs_are_written_as_null(tmp_path):
    rec = AnswerRecord(
        question=1, phase="initial", index=0, situation={}, args=("s1",), features=(0.0,),
        answer="no", asked=1.0, answered=2.0, belief=float("nan"), gain=None,
    )  # fmt: skip
    d = rec.to_dict()
    assert d["belief"] is None and d["gain"] is None
    assert AnswerRecord.from_dict(json.loads(json.dumps(d))).belief is None


def test_records_are_keyword_only_and_session_errors_are_the_packages():
    with pytest.raises(TypeError):
        SessionHeader("on", "binary", "global", 0, 200, 50, 50, 200, True)  # type: ignore[misc]
    with pytest.raises(TypeError):
        AnswerRecord(1, "query", 0, {}, ("s1",), (0.0,), "no", 1.0, 2.0)  # type: ignore[misc]
    assert issubclass(SessionError, TorchsymError) and issubclass(SessionError, ValueError)
    with pytest.raises(ValueError, match="answer must be one of"):
        dataclasses.replace(_record(1), answer="maybe")
    with pytest.raises(ValueError, match="phase must be one of"):
        dataclasses.replace(_record(1), phase="later")


def test_a_build_record_round_trips_and_is_checked(tmp_path):
    build = BuildRecord(
        planned={"objects": [], "query": None},
        sensed={"objects": []},
        operations=4,
        failed_operations=1,
        seconds=6.25,
        feature_error=0.08,
        rng_state={"bit_generator": "PCG64", "state": {"state": 7, "inc": 3}},
    )
    rec = dataclasses.replace(_record(1), build=build)
    d = json.loads(json.dumps(rec.to_dict()))
    assert d["build"]["operations"] == 4 and "build" not in _record(1).to_dict()
    assert AnswerRecord.from_dict(d) == rec
    path = tmp_path / "s.jsonl"
    with SessionWriter(path, header=_header()) as w:
        w.append(rec)
        w.append(_record(2))
    back = read_session(path).records
    assert back[0].build == build and back[1].build is None
    del d["build"]["rng_state"]
    with pytest.raises(SessionError, match="build: missing field 'rng_state'"):
        AnswerRecord.from_dict(d, "line 2")
