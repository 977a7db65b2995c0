"""Who may talk to the teaching server: the request checks, and the probes that found them.

Each probe below is one a reviewer ran against the server before it had these checks: a
cross-origin ``text/plain`` POST recorded as a counted answer, a foreign ``Host`` (DNS
rebinding) reading the state, a deeply nested body killing the request, stalled connections
holding a thread each, and an oversized body on a keep-alive connection parsed as a second
request.
"""

import json
import socket
import threading
import time
import urllib.error
import urllib.request
from http import HTTPStatus

import pytest

import torchsym.teach.web as web
from torchsym.teach.guard import (
    MAX_BODY,
    MAX_DEPTH,
    TOKEN_HEADER,
    RequestRefusedError,
    check_host,
    check_post,
    json_depth,
    parse_body,
    served_hosts,
)
from torchsym.teach.records import read_session
from torchsym.teach.web import TeachingServer, page_html

HOSTS = served_hosts("127.0.0.1", 8765)
GOOD = {
    "Host": "127.0.0.1:8765",
    "Origin": "http://127.0.0.1:8765",
    "Content-Type": "application/json",
    TOKEN_HEADER: "secret",
    "Content-Length": "40",
}


def _refused(status, fn, *args):
    with pytest.raises(RequestRefusedError) as e:
        fn(*args)
    assert e.value.status == status and "\n" not in e.value.reason
    return e.value.reason


# ------------------------------------------------------------------------------- the checks
def test_served_hosts_name_the_loopback_and_the_bound_address():
    assert {"127.0.0.1:8765", "localhost:8765", "[::1]:8765"} == HOSTS
    assert "[::1]:80" in served_hosts("::1", 80) and "box.lan:9" in served_hosts("box.lan", 9)


def test_check_host():
    check_host({"Host": "localhost:8765"}, HOSTS)
    check_host({"Host": "LOCALHOST:8765"}, HOSTS)
    assert "evil.example" in _refused(403, check_host, {"Host": "evil.example"}, HOSTS)
    _refused(403, check_host, {"Host": "127.0.0.1:8766"}, HOSTS)  # another port
    assert "no Host" in _refused(403, check_host, {}, HOSTS)


def test_check_post_takes_the_page_and_nothing_else():
    assert check_post(GOOD, HOSTS, "secret") == 40
    referer = {**GOOD, "Referer": "http://localhost:8765/"}
    del referer["Origin"]
    assert check_post(referer, HOSTS, "secret") == 40  # no Origin: the Referer counts
    for change, status, needle in (
        ({"Origin": "http://evil.example"}, 403, "Origin"),
        ({"Origin": "https://127.0.0.1:8765"}, 403, "Origin"),
        ({"Origin": "null"}, 403, "Origin"),
        ({"Content-Type": "text/plain"}, 415, "application/json"),
        ({TOKEN_HEADER: "guess"}, 403, TOKEN_HEADER),
        ({"Content-Length": "x"}, 400, "Content-Length"),
        ({"Content-Length": "-1"}, 400, "Content-Length"),
        ({"Content-Length": str(MAX_BODY + 1)}, 413, str(MAX_BODY)),
    ):
        assert needle in _refused(status, check_post, {**GOOD, **change}, HOSTS, "secret")
    for gone, status in (("Origin", 403), (TOKEN_HEADER, 403), ("Content-Length", 411)):
        headers = {k: v for k, v in GOOD.items() if k != gone}
        _refused(status, check_post, headers, HOSTS, "secret")


def test_json_depth_counts_brackets_outside_strings():
    assert json_depth(b'"x"') == 0 and json_depth(b"{}") == 1
    assert json_depth(b'{"a": [1, {"b": 2}]}') == 3
    assert json_depth(b'{"a": "[[[[{{{{"}') == 1  # inside a string
    assert json_depth(b'{"a": "\\"[[[["}') == 1  # an escaped quote does not end the string
    assert json_depth(b"[" * 5000) == 5000


def test_parse_body():
    assert parse_body(b'{"question": "q1-0", "answer": "yes"}')["answer"] == "yes"
    assert parse_body(b"") == {}
    assert str(MAX_DEPTH) in _refused(400, parse_body, b"[" * (MAX_DEPTH + 1) + b"]")
    assert "not JSON" in _refused(400, parse_body, b"{nope")


def test_the_page_carries_the_token_its_script_sends():
    page = page_html("tok-123").decode()
    assert '<meta name="torchsym-token" content="tok-123">' in page
    assert TOKEN_HEADER in page and "__TORCHSYM_TOKEN__" not in page


# ------------------------------------------------------------------------------- the probes
def _request(server, method, path, body=b"", headers=None):
    """One request on a fresh connection: ``(status, JSON reply)``."""
    host, port = server.server_address[:2]
    req = urllib.request.Request(f"http://{host}:{port}{path}", body or None, method=method)
    for k, v in (headers or {}).items():
        req.add_header(k, v)
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def test_a_cross_origin_text_plain_post_is_not_an_answer(served):
    server, session = served
    q = session.current_question()
    body = json.dumps({"question": q.id, "answer": "yes"}).encode()
    # what another page's fetch(..., {mode: "no-cors"}) sends: no preflight, no token
    status, reply = _request(
        server,
        "POST",
        "/api/answer",
        body,
        {"Content-Type": "text/plain", "Origin": "http://evil.example"},
    )
    assert status == HTTPStatus.FORBIDDEN and "Origin" in reply["error"]
    assert session.current_question().id == q.id  # still on screen
    assert read_session(session.path).records == ()


def test_a_foreign_host_reads_nothing(served):
    server, _ = served
    status, reply = _request(server, "GET", "/api/state", headers={"Host": "evil.example"})
    assert status == HTTPStatus.FORBIDDEN and "evil.example" in reply["error"]
    assert "question" not in reply
    status, reply = _request(server, "GET", "/api/state")
    assert status == HTTPStatus.OK and reply["ready"]


def _raw_post(server, body: bytes, length: int | None = None, extra: bytes = b"") -> bytes:
    """A POST as the page sends it, on a raw socket; everything the server sends back."""
    host, port = server.server_address[:2]
    head = (
        f"POST /api/answer HTTP/1.1\r\nHost: {host}:{port}\r\nOrigin: http://{host}:{port}\r\n"
        f"Content-Type: application/json\r\n{TOKEN_HEADER}: {server.token}\r\n"
        f"Content-Length: {len(body) if length is None else length}\r\n\r\n"
    ).encode()
    with socket.create_connection((host, port), timeout=10) as s:
        s.sendall(head + body + extra)
        s.shutdown(socket.SHUT_WR)  # the server drains a refused body: this cannot race
        out = b""
        while chunk := s.recv(65536):
            out += chunk
    return out


def test_a_deeply_nested_body_gets_an_answer_not_a_dead_request(served):
    server, session = served
    reply = _raw_post(server, b"[" * 5000 + b"]" * 5000)
    assert reply.startswith(b"HTTP/1.1 400") and b"nested deeper" in reply
    assert _request(server, "GET", "/api/state")[0] == HTTPStatus.OK
    assert read_session(session.path).records == ()


def test_an_oversized_body_on_a_keep_alive_connection_is_not_a_second_request(served):
    server, _ = served
    host, port = server.server_address[:2]
    smuggled = f"GET /api/state HTTP/1.1\r\nHost: {host}:{port}\r\n\r\n".encode()
    body = smuggled + b" " * (MAX_BODY + 1 - len(smuggled))
    reply = _raw_post(server, body)
    assert reply.startswith(b"HTTP/1.1 413") and b"Connection: close" in reply
    assert reply.count(b"HTTP/1.1 ") == 1  # the body was not parsed as a request


def test_a_good_answer_on_a_raw_connection_is_taken(served):
    server, session = served
    q = session.current_question()
    reply = _raw_post(server, json.dumps({"question": q.id, "answer": "no"}).encode())
    assert reply.startswith(b"HTTP/1.1 200")
    assert [r.answer for r in read_session(session.path).records] == ["no"]


def test_stalled_connections_hold_neither_threads_nor_the_server(monkeypatch):
    monkeypatch.setattr(web._Handler, "timeout", 0.5)
    server = TeachingServer("127.0.0.1", 0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    before = threading.active_count()
    stalled = []
    try:
        for _ in range(3 * web.MAX_CONNECTIONS):  # connect, send nothing
            stalled.append(socket.create_connection(server.server_address[:2], timeout=10))
        time.sleep(0.2)
        assert threading.active_count() - before <= web.MAX_CONNECTIONS
        # every stalled connection is closed: beyond the limit at once, the others on timeout
        for s in stalled:
            assert s.recv(1) == b""
        status, reply = _request(server, "GET", "/api/state")
        assert status == HTTPStatus.OK and not reply["ready"]  # no session attached yet
    finally:
        for s in stalled:
            s.close()
        server.shutdown()
        server.server_close()


def test_a_failing_handler_prints_no_traceback(served, monkeypatch, capfd):
    server, _ = served

    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(web, "session_state", broken)
    host, port = server.server_address[:2]
    with socket.create_connection((host, port), timeout=10) as s:
        s.sendall(f"GET /api/state HTTP/1.1\r\nHost: {host}:{port}\r\n\r\n".encode())
        assert s.recv(100) == b""  # the connection is dropped
    monkeypatch.undo()
    assert _request(server, "GET", "/api/state")[0] == HTTPStatus.OK  # and the server lives
    err = capfd.readouterr().err
    assert "Traceback" not in err and "boom" not in err
