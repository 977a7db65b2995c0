"""Shared fixtures of the teaching tests."""

import threading

import pytest

from torchsym.teach.session import TeachingConfig, TeachingSession, prepare
from torchsym.teach.web import TeachingServer


@pytest.fixture
def served(tmp_path):
    """A teaching server on a free port of 127.0.0.1 with a small demo session of ``on``."""
    config = TeachingConfig(symbol="on", queries=2, pool=120, candidates=20, reference=20, test=100)
    server = TeachingServer("127.0.0.1", 0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    session = TeachingSession(prepare(config), config, tmp_path / "s.jsonl")
    server.attach(session)
    yield server, session
    server.shutdown()
    server.server_close()
    session.close()
