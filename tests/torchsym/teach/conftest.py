"""Shared fixtures of the teaching tests."""

import contextlib
import threading

import pytest

from torchsym.teach.session import TeachingConfig, TeachingSession, prepare
from torchsym.teach.web import TeachingServer


@contextlib.contextmanager
def serving():
    """A teaching server on a free port of 127.0.0.1, serving in a thread until the end."""
    server = TeachingServer("127.0.0.1", 0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        yield server
    finally:
        server.shutdown()
        server.server_close()


@pytest.fixture
def served(tmp_path):
    """A teaching server on a free port of 127.0.0.1 with a small demo session of ``on``."""
    config = TeachingConfig(symbol="on", queries=2, pool=120, candidates=20, reference=20, test=100)
    with serving() as server:
        session = TeachingSession(prepare(config), config, tmp_path / "s.jsonl")
        server.attach(session)
        yield server, session
    session.close()


@pytest.fixture(scope="module")
def bare_server():
    """A server without a session (as while one is being prepared), shared by a module."""
    with serving() as server:
        yield server
