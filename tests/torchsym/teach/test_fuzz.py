"""Fuzzing what the teaching code reads: session files, and requests to the teaching server.

A session file loads, or ``read_session`` raises :class:`SessionError` naming the file and the
line; the server answers any bytes with an HTTP status line (or closes the connection), stays
up, and prints no traceback.
"""

import json
import socket
from http import HTTPStatus

import pytest
from hypothesis import given
from hypothesis import strategies as st

from tests.fuzzing import FUZZ, damaged_bytes, damaged_json
from torchsym.teach.records import (
    AnswerRecord,
    BuildRecord,
    SessionError,
    SessionHeader,
    SessionWriter,
    read_session,
)

HEADER = SessionHeader(
    symbol="on", features="binary", strategy="global", seed=0, pool=200, candidates=50,
    reference=50, test=200, demo=True, robot=True, created=1.0,
)  # fmt: skip
RECORD = AnswerRecord(
    question=1,
    phase="query",
    index=11,
    situation={
        "objects": [{"name": "s1", "shape": "ball", "radius": 0.03, "position": [0, 0, 0.03]}]
    },
    args=("s1", "b1"),
    features=(0.5, -1.25, 3.0),
    answer="yes",
    asked=100.0,
    answered=101.0,
    belief=0.25,
    gain=0.01,
    build=BuildRecord(
        planned={"objects": []},
        sensed={"objects": []},
        operations=2,
        failed_operations=0,
        seconds=1.5,
        feature_error=0.1,
        rng_state={"state": 1},
    ),
)


def _valid(tmp_path) -> bytes:
    path = tmp_path / "valid.jsonl"
    with SessionWriter(path, header=HEADER) as w:
        w.append(RECORD)
        w.append(AnswerRecord(**{**RECORD.__dict__, "question": 2, "answer": "no"}))
    return path.read_bytes()


def _reads_or_names_the_line(path) -> None:
    try:
        read_session(path)
    except SessionError as e:
        assert str(path) in str(e) and ("line " in str(e) or "empty" in str(e)), str(e)


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    return _valid(tmp_path_factory.mktemp("valid"))


@FUZZ
@given(data=st.data())
def test_damaged_session_files_read_or_name_file_and_line(tmp_path_factory, valid, data):
    path = tmp_path_factory.mktemp("s") / "s.jsonl"
    lines = valid.decode().splitlines()
    which = data.draw(st.integers(0, len(lines) - 1))
    lines[which] = data.draw(damaged_json(json.loads(lines[which])))
    path.write_text("\n".join(lines) + "\n")
    _reads_or_names_the_line(path)


@FUZZ
@given(data=st.data())
def test_damaged_session_bytes_read_or_name_file_and_line(tmp_path_factory, valid, data):
    path = tmp_path_factory.mktemp("b") / "s.jsonl"
    path.write_bytes(data.draw(damaged_bytes(valid)))
    _reads_or_names_the_line(path)


def _exchange(srv, raw: bytes) -> bytes:
    with socket.create_connection(srv.server_address[:2], timeout=10) as s:
        s.sendall(raw)
        s.shutdown(socket.SHUT_WR)
        out = b""
        try:
            while chunk := s.recv(65536):
                out += chunk
        except ConnectionResetError:  # the server closed with unread input: also fine
            pass
    return out


def _request(srv, method: str, path: str, headers: dict, body: bytes) -> bytes:
    host, port = srv.server_address[:2]
    lines = [f"{method} {path} HTTP/1.1", f"Host: {host}:{port}"]
    lines += [f"{k}: {v}" for k, v in headers.items()]
    return ("\r\n".join(lines) + "\r\n\r\n").encode("latin-1", "replace") + body


PATHS = ["/", "/api/state", "/api/answer", "/api/undo", "/api/picture/q1-1/front", "/x"]
ANSWER = {"question": "q1-1", "answer": "yes"}
HEADER_NAMES = st.sampled_from(
    ["Origin", "Referer", "Content-Type", "Content-Length", "X-Torchsym-Token", "Host", "Expect"]
)
HEADER_VALUES = st.one_of(
    st.sampled_from(["application/json", "http://evil.example", "-1", "99999999", "0", ""]),
    st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), max_size=30),
)


@FUZZ
@given(
    method=st.sampled_from(["GET", "POST", "PUT", "HEAD", "BREW"]),
    path=st.sampled_from(
        ["/", "/api/state", "/api/answer", "/api/undo", "/api/picture/q1-1/front", "/x"]
    ),
    headers=st.dictionaries(HEADER_NAMES, HEADER_VALUES, max_size=4),
    body=st.one_of(
        st.binary(max_size=200), damaged_json({"question": "q1-1", "answer": "yes"}).map(str.encode)
    ),
)
def test_any_request_gets_a_status_line_and_the_server_stays_up(
    bare_server, capfd, method, path, headers, body
):
    server = bare_server
    reply = _exchange(server, _request(server, method, path, headers, body))
    assert reply == b"" or reply.startswith(b"HTTP/1."), reply[:80]
    ok = _exchange(server, _request(server, "GET", "/api/state", {}, b""))
    assert ok.startswith(b"HTTP/1.1 %d" % HTTPStatus.OK)
    assert "Traceback" not in capfd.readouterr().err


@FUZZ
@given(raw=st.binary(max_size=300))
def test_random_bytes_get_a_status_line_or_a_close(bare_server, capfd, raw):
    reply = _exchange(bare_server, raw)
    assert reply == b"" or reply.startswith(b"HTTP/"), reply[:80]
    assert "Traceback" not in capfd.readouterr().err
