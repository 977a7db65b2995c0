"""The web teacher: a local page that shows the robot's question and takes the answer.

A standard-library server (:class:`http.server.ThreadingHTTPServer`) serves one hand-written
page (``torchsym/teach/static/teach.html``, shipped with the package with the three.js it
loads: nothing is loaded from the internet) and a small JSON API over a
:class:`~torchsym.teach.session.TeachingSession`:

- ``GET /`` the page; ``GET /api/state`` the question on screen, what the learner believes
  and why it asks, how the robot built it (robot sessions), the test rate so far (demo
  mode), and at the end the summary;
- ``GET /api/picture/QUESTION_ID/VIEW`` a PNG of the question's situation from one of the two
  :data:`~torchsym.teach.session.VIEWS` (rendered by :mod:`scenegen.render`);
- ``GET /api/model/QUESTION_ID.glb`` the situation of the question on screen in 3-D, a GLB
  (binary glTF) file: one node per object named by its scene name, the arguments glowing
  (:func:`~torchsym.teach.assets.question_glb`); 404 for a question no longer on screen;
- ``GET /static/vendor/three/...`` the files of three.js shipped with the package, which
  the page draws the model with (:func:`~torchsym.teach.assets.static_file`: shipped files
  only, by exact name; JavaScript as ``text/javascript``);
- ``POST /api/answer`` with ``{"question": ID, "answer": "yes" | "no" | "skip"}``: 200 with the
  new state, or 409 for a question that is not on screen (not counted);
- ``POST /api/undo`` with ``{"question": ID}`` (``last_answer.id`` of the state): takes that
  answer back (:meth:`~torchsym.teach.session.TeachingSession.undo`), 200 with the state
  (the question asked again), or 409 when it is not the last answer.

It binds 127.0.0.1 unless told otherwise, and answers only requests that name it in their
``Host`` header; an answer must also come from the page itself (its ``Origin``, JSON, and the
token in the page's HTML): :mod:`torchsym.teach.guard`. Everything else is refused with 403
(or 400, 411, 413, 415) and a one-line reason. At most :data:`MAX_CONNECTIONS` connections are
served at once, each timing out after :data:`CONNECTION_TIMEOUT` seconds without traffic. The
server is the standard library's (a :class:`~http.server.ThreadingHTTPServer` subclass): one
page, its static files and five endpoints on this machine need nothing more, and no
dependency is added. Every ``GET`` (the page, the state, the pictures, the model and the
static files) passes the same ``Host`` check.

The port is bound before the (slower) session is
built, so a port in use is reported at once; until the session is ready the page says so.
In a robot session an answer returns once the robot has built the next situation (seconds of
planning); the page says that it is building.
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import os
import re
import secrets
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterator
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any

from scenegen.scene import Scene
from torchsym.teach.assets import STATIC_PREFIX, question_glb, static_file
from torchsym.teach.guard import (
    RequestRefusedError,
    check_host,
    check_post,
    parse_body,
    served_hosts,
)
from torchsym.teach.questions import VIEWS, object_labels
from torchsym.teach.records import SessionFile
from torchsym.teach.session import (
    GAIN_MEANING,
    StaleQuestionError,
    TeachingConfig,
    TeachingSession,
    prepare,
)

__all__ = [
    "CONNECTION_TIMEOUT",
    "GLB_TYPE",
    "MAX_CONNECTIONS",
    "SHUTDOWN_WAIT",
    "TeachingServer",
    "page_html",
    "serve",
    "session_state",
]

logger = logging.getLogger(__name__)

_PICTURE = re.compile(r"^/api/picture/(q\d+-\d+)/([a-z]+)$")
_MODEL = re.compile(r"^/api/model/(q\d+-\d+)\.glb$")
GLB_TYPE = "model/gltf-binary"
"""Content type of ``/api/model/QUESTION_ID.glb`` (the glTF binary's registered type)."""
_TOKEN_SLOT = b"__TORCHSYM_TOKEN__"
"""Where the page's HTML holds the server's token (a ``<meta>`` tag its script reads)."""

CONNECTION_TIMEOUT = 20.0
"""Seconds a connection may stay silent (a stalled client, an idle keep-alive) before it is
closed."""

MAX_CONNECTIONS = 32
"""Connections served at once; more are closed as they arrive."""

_LINGER = 2.0
_LINGER_BYTES = 1 << 20
"""How long and how much a refused request's unread body is drained before the close."""

SHUTDOWN_WAIT = 10.0
"""Seconds the server waits at exit for requests still being handled."""


def page_html(token: str = "") -> bytes:
    """The teaching page (HTML with its script and style inline).

    Args:
        token: The server's token, written into the page for its script to send back
            (:data:`~torchsym.teach.guard.TOKEN_HEADER`).

    Returns:
        The page, UTF-8.
    """
    page = resources.files("torchsym.teach").joinpath("static/teach.html").read_bytes()
    return page.replace(_TOKEN_SLOT, token.encode())


def session_state(session: TeachingSession | None, status: str = "") -> dict[str, Any]:
    """The JSON the page draws: the question on screen, beliefs, rates, the summary.

    Args:
        session: The session, or ``None`` while it is being prepared.
        status: What to say while there is no session.

    Returns:
        A JSON-able dict (``ready`` is false without a session).
    """
    if session is None:
        return {"ready": False, "status": status or "preparing the session..."}
    q = session.current_question()
    c = session.config
    summary = session.summary()
    question = None
    if q is not None:
        question = {
            "id": q.id,
            "number": q.number,
            "phase": q.phase,
            "text": q.text,
            "names": list(q.names),
            "args": list(q.situation.args),
            "belief": q.belief,
            "gain": q.gain,
            "build": None
            if q.build is None
            else {
                "operations": q.build.operations,
                "failed_operations": q.build.failed_operations,
                "seconds": q.build.seconds,
                "feature_error": q.build.feature_error,
                "text": q.build_text,
            },
            "pictures": [
                {"view": name, "url": f"/api/picture/{q.id}/{name}"} for name, _, _ in VIEWS
            ],
            "model": f"/api/model/{q.id}.glb",
        }
    last = session.records[-1] if session.records else None
    recent = []
    for r in session.records[-5:]:
        labels = object_labels(Scene.from_dict(r.situation))
        names = [labels.get(a, a) for a in r.args]
        recent.append({"number": r.question, "answer": r.answer, "names": names})
    return {
        "ready": True,
        "symbol": c.symbol,
        "strategy": c.strategy,
        "gain_meaning": GAIN_MEANING[c.strategy],
        "demo": c.demo,
        "robot": c.robot,
        "queries": c.queries,
        "labels": session.labels_given,
        "asked": len(session.records),
        "question": question,
        "rates": [[n, r] for n, r in session.rates],
        "estimated_rate": session.estimated_rate(),
        "recent": recent,
        "last_answer": None
        if last is None
        else {"id": f"q{last.question}-{last.index}", "answer": last.answer},
        "done": session.finished,
        "summary": summary,
    }


class _Handler(BaseHTTPRequestHandler):
    server: TeachingServer
    protocol_version = "HTTP/1.1"
    default_request_version = "HTTP/1.1"  # even a garbled request line gets a status line
    timeout = CONNECTION_TIMEOUT

    def log_message(self, format: str, *args: Any) -> None:
        logger.debug("%s - %s", self.address_string(), format % args)

    def _send(
        self, status: int, body: bytes, ctype: str, cache: bool = False, close: bool = False
    ) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "max-age=3600" if cache else "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        if close:  # e.g. a body left unread: it must not be taken for the next request
            self.send_header("Connection", "close")
            self.close_connection = True
        self.end_headers()
        self.wfile.write(body)

    def _json(self, status: int, data: dict[str, Any], close: bool = False) -> None:
        self._send(status, json.dumps(data).encode(), "application/json", close=close)

    def _refuse(self, e: RequestRefusedError, close: bool) -> None:
        logger.info("refused %s %s from %s: %s", self.command, self.path, self.client_address[0], e)
        self._json(e.status, {"error": e.reason}, close=close)
        if close:
            self._linger()

    def _linger(self) -> None:
        """Close after a refusal so that the client still reads it (a "lingering close").

        Closing a socket with unread input resets the connection, and the reset can destroy
        the reply in flight. So: stop writing, then read and drop what the client still
        sends, for at most :data:`_LINGER` seconds and :data:`_LINGER_BYTES` bytes.
        """
        deadline, left = time.monotonic() + _LINGER, _LINGER_BYTES
        try:
            self.connection.shutdown(socket.SHUT_WR)
            self.connection.settimeout(_LINGER)
            while left > 0 and time.monotonic() < deadline:
                chunk = self.connection.recv(min(left, 65536))
                if not chunk:
                    break
                left -= len(chunk)
        except OSError:  # the client is gone, or silent: nothing more to do
            pass

    def do_GET(self) -> None:
        with self.server.busy():
            try:
                check_host(self.headers, self.server.hosts)
            except RequestRefusedError as e:
                self._refuse(e, close=False)
                return
            self._get()

    def do_POST(self) -> None:
        with self.server.busy():
            try:
                check_host(self.headers, self.server.hosts)
                n = check_post(self.headers, self.server.hosts, self.server.token)
            except RequestRefusedError as e:
                self._refuse(e, close=True)  # its body is not read
                return
            self._post(n)

    def _get(self) -> None:
        path = self.path.split("?", 1)[0]
        session = self.server.session
        if path in ("/", "/index.html"):
            self._send(HTTPStatus.OK, page_html(self.server.token), "text/html; charset=utf-8")
        elif path == "/api/state":
            self._json(HTTPStatus.OK, session_state(session, self.server.status))
        elif (m := _PICTURE.match(path)) is not None and session is not None:
            self._picture(session, m.group(1), m.group(2))
        elif (m := _MODEL.match(path)) is not None and session is not None:
            self._model(session, m.group(1))
        elif path.startswith(STATIC_PREFIX) and (found := static_file(path)) is not None:
            self._send(HTTPStatus.OK, found[0], found[1], cache=True)
        else:
            self._json(HTTPStatus.NOT_FOUND, {"error": f"no such page: {path}"})

    def _picture(self, session: TeachingSession, qid: str, view: str) -> None:
        views = [name for name, _, _ in VIEWS]
        q = session.current_question()
        if view not in views:
            self._json(HTTPStatus.NOT_FOUND, {"error": f"no view {view!r}; views: {views}"})
            return
        if q is not None and q.id == qid:
            path = session.pictures(q)[views.index(view)]
        else:  # an earlier question: its picture if it was drawn
            number = int(qid[1:].split("-")[0])
            path = session.pictures_dir / f"q{number:04d}-{view}.png"
            if not path.exists():
                self._json(HTTPStatus.NOT_FOUND, {"error": f"no picture of {qid}"})
                return
        self._send(HTTPStatus.OK, path.read_bytes(), "image/png", cache=True)

    def _model(self, session: TeachingSession, qid: str) -> None:
        q = session.current_question()
        if q is None or q.id != qid:
            self._json(HTTPStatus.NOT_FOUND, {"error": f"question {qid} is not on screen"})
            return
        self._send(HTTPStatus.OK, self.server.model(q.id, lambda: question_glb(q)), GLB_TYPE)

    def _post(self, n: int) -> None:
        session = self.server.session
        raw = self.rfile.read(n)
        if self.path not in ("/api/answer", "/api/undo"):
            self._json(HTTPStatus.NOT_FOUND, {"error": f"no such endpoint: {self.path}"})
            return
        undo = self.path == "/api/undo"
        try:
            body = parse_body(raw)
        except RequestRefusedError as e:
            self._refuse(e, close=False)
            return
        try:
            qid, answer = body["question"], "undo" if undo else body["answer"]
            if not isinstance(qid, str) or not isinstance(answer, str):
                raise TypeError("question and answer must be strings")
        except (KeyError, TypeError) as e:
            want = "{question}" if undo else "{question, answer}"
            self._json(HTTPStatus.BAD_REQUEST, {"error": f"expected {want}: {e}"})
            return
        if session is None:
            self._json(HTTPStatus.SERVICE_UNAVAILABLE, {"error": "the session is not ready"})
            return
        if undo:
            try:
                session.undo(qid)
            except StaleQuestionError as e:
                self._json(HTTPStatus.CONFLICT, {"error": str(e), "state": session_state(session)})
                return
            self.server.done.clear()
            self._json(HTTPStatus.OK, {"state": session_state(session)})
            return
        try:
            outcome = session.answer(qid, answer)
        except StaleQuestionError as e:
            self._json(HTTPStatus.CONFLICT, {"error": str(e), "state": session_state(session)})
            return
        except ValueError as e:
            self._json(HTTPStatus.BAD_REQUEST, {"error": str(e)})
            return
        self.server.answered(session, outcome.counted)
        self._json(HTTPStatus.OK, {"counted": outcome.counted, "state": session_state(session)})


class TeachingServer(ThreadingHTTPServer):
    """The teaching page's server; bind first, attach the session when it is ready.

    Args:
        host: Address to bind (default ``127.0.0.1``: this machine only).
        port: Port (0 picks a free one; see :attr:`url`).

    Raises:
        OSError: If the port is in use or the address cannot be bound, with a one-line
            message naming them.
    """

    daemon_threads = True
    allow_reuse_address = False  # a port held by another session is an error, not shared

    def __init__(self, host: str = "127.0.0.1", port: int = 8765) -> None:
        self.session: TeachingSession | None = None
        self.status = "preparing the session (sampling situations)..."
        self.done = threading.Event()
        self.token = secrets.token_urlsafe(32)
        self._requests = 0  # being handled now
        self._idle = threading.Condition()
        self._slots = threading.BoundedSemaphore(MAX_CONNECTIONS)
        self._model: tuple[str, bytes] | None = None  # the GLB of the question on screen
        self._model_lock = threading.Lock()
        if ":" in host:  # an IPv6 address
            self.address_family = socket.AF_INET6
        try:
            super().__init__((host, port), _Handler)
        except OSError as e:
            if e.errno == errno.EADDRINUSE:
                raise OSError(
                    f"port {port} on {host} is in use; choose another with --port"
                ) from None
            raise OSError(f"cannot listen on {host}:{port}: {e.strerror or e}") from None
        self.hosts = served_hosts(host, int(self.server_address[1]))

    def process_request(self, request: Any, client_address: Any) -> None:
        """Serve a connection in a thread, or close it when :data:`MAX_CONNECTIONS` are open."""
        if not self._slots.acquire(blocking=False):
            logger.debug("%d connections open: closed a new one", MAX_CONNECTIONS)
            self.shutdown_request(request)
            return
        try:
            super().process_request(request, client_address)
        except BaseException:
            self._slots.release()
            raise

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        """Serve one connection (in its thread), then free its slot."""
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._slots.release()

    def handle_error(self, request: Any, client_address: Any) -> None:
        """A connection that failed (a client gone mid-reply): one log line, no traceback."""
        logger.debug("connection from %s failed", client_address, exc_info=True)

    @property
    def url(self) -> str:
        """The page's address."""
        host, port = self.server_address[:2]
        shown = f"[{host}]" if ":" in str(host) else host
        return f"http://{shown}:{port}/"

    @contextlib.contextmanager
    def busy(self) -> Iterator[None]:
        """Count a request as in flight while it is handled (see :meth:`wait_idle`)."""
        with self._idle:
            self._requests += 1
        try:
            yield
        finally:
            with self._idle:
                self._requests -= 1
                self._idle.notify_all()

    def wait_idle(self, timeout: float) -> bool:
        """Wait until no request is being handled (an answer being written, a picture drawn).

        The handler threads are daemons, so an idle keep-alive connection never holds up the
        exit; but one still at work when the process exits could be cut in the middle.

        Returns:
            Whether the server went idle within ``timeout`` seconds.
        """
        with self._idle:
            return self._idle.wait_for(lambda: self._requests == 0, timeout)

    def model(self, qid: str, make: Callable[[], bytes]) -> bytes:
        """The GLB of question ``qid``: made by ``make`` once, kept for the question on screen."""
        with self._model_lock:
            if self._model is None or self._model[0] != qid:
                self._model = (qid, make())
            return self._model[1]

    def attach(self, session: TeachingSession) -> None:
        """Serve this session from now on."""
        self.session = session
        if session.finished:
            self.done.set()

    def answered(self, session: TeachingSession, counted: bool) -> None:
        """Called after each answer (sets :attr:`done` when the session finished)."""
        if session.finished:
            self.done.set()


def serve(
    config: TeachingConfig,
    path: str | os.PathLike[str],
    previous: SessionFile | None,
    symbol_path: str | os.PathLike[str] | None,
    host: str = "127.0.0.1",
    port: int = 8765,
    say: Callable[[str], None] = logger.info,
) -> int:
    """Run a teaching session in the browser until Ctrl-C.

    Binds the port first (a port in use fails at once), serves a "preparing" page while the
    bank is sampled, then the questions; after the last answer it keeps serving the summary
    until interrupted.

    Args:
        config: The settings (:func:`~torchsym.teach.session.open_session`'s).
        path: The session file.
        previous: Its contents when resuming, else ``None``.
        symbol_path: Where the symbol is saved after every label.
        host: Address to bind.
        port: Port to bind (0: any free one).
        say: Where progress messages go (the command prints them).

    Returns:
        The exit status, 0.

    Raises:
        OSError: If the port cannot be bound.
    """
    server = TeachingServer(host, port)
    thread = threading.Thread(target=server.serve_forever, name="torchsym-web", daemon=True)
    thread.start()
    session: TeachingSession | None = None
    restore = _stop_on_signals()
    try:
        say(f"teaching page: {server.url} (Ctrl-C stops)")
        setup = prepare(config)
        session = TeachingSession(setup, config, path, previous, symbol_path)
        server.attach(session)
        if previous is not None:
            q = session.current_question()
            nxt = "finished" if q is None else f"question {q.number} next"
            say(f"resumed {path}: {len(previous.records)} answers replayed; {nxt}")
        say(f"ready: open {server.url} in a browser")
        while not server.done.is_set():
            time.sleep(0.2)
        s = session.summary()
        rate = "" if s["test_rate"] is None else f"; test rate {s['test_rate']:.3f}"
        say(
            f"{s['finished']}: {s['answers']['yes']} yes, {s['answers']['no']} no, "
            f"{s['answers']['skip']} skipped{rate}; saved {s['symbol_file']}; session file "
            f"{s['session_file']}. The page shows the summary; Ctrl-C stops the server."
        )
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        n = 0 if session is None else len(session.records)
        say(f"stopped; {n} answers are in {path}" + (" (resume with --resume)" if n else ""))
        return 0
    finally:
        restore()
        server.shutdown()
        if not server.wait_idle(SHUTDOWN_WAIT):
            logger.warning("a request was still being handled after %.0f s", SHUTDOWN_WAIT)
        server.server_close()
        if session is not None:
            session.close()


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _stop_on_signals() -> Callable[[], None]:
    """Make Ctrl-C (SIGINT) and SIGTERM stop the server cleanly; returns the undo.

    A process started in the background by a non-interactive shell inherits SIGINT *ignored*,
    and Python then installs no KeyboardInterrupt handler: the server would not stop on
    SIGINT. Only the main thread can set handlers; elsewhere this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    old = {sig: signal.signal(sig, _interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}

    def restore() -> None:
        for sig, handler in old.items():
            signal.signal(sig, handler)

    return restore
