"""The web teacher: the JSON API in-process, one-line errors, and the page in headless Chromium.

The end-to-end test starts ``torchsym teach on --teacher web`` as a subprocess, answers by
clicking Yes / No in Debian's chromium (driven by Playwright), kills a second run with SIGKILL
after two answers and resumes it. It skips only when playwright or /usr/bin/chromium is
missing (``.ci/run`` installs both).
"""

import dataclasses
import json
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from torchsym.cli import main
from torchsym.symbols import SYMBOLS, Symbol
from torchsym.teach.guard import TOKEN_HEADER
from torchsym.teach.records import read_session
from torchsym.teach.session import TeachingConfig
from torchsym.teach.web import TeachingServer

SMALL = ["--pool", "150", "--candidates", "30", "--reference", "30", "--test", "150"]
CHROMIUM = "/usr/bin/chromium"
SCREENSHOT = Path(__file__).resolve().parents[3] / "docs" / "images" / "teach_web.png"
"""The page's picture in the docs: rewritten only with ``TORCHSYM_UPDATE_DOCS=1`` (a test run
leaves the tracked tree as it was)."""


def _get(url):
    with urllib.request.urlopen(url, timeout=30) as r:
        return r.status, r.headers.get("Content-Type"), r.read()


def _page_token(base):
    """The token the page's script sends, read from the page as a browser would."""
    page = _get(base)[2].decode()
    return re.search(r'<meta name="torchsym-token" content="([^"]+)">', page).group(1)


def _post(url, body, headers=None):
    """POST as the page does (its Origin, JSON, its token), with ``headers`` changed."""
    base = url.split("/api/", 1)[0] + "/"
    data = body if isinstance(body, bytes) else json.dumps(body).encode()
    sent = {
        "Content-Type": "application/json",
        "Origin": base.rstrip("/"),
        TOKEN_HEADER: _page_token(base),
    }
    sent.update(headers or {})
    req = urllib.request.Request(url, data, {k: v for k, v in sent.items() if v}, method="POST")
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def test_the_api_serves_the_page_the_question_and_takes_answers(served):
    server, session = served
    url = server.url
    assert url.startswith("http://127.0.0.1:")
    status, ctype, page = _get(url)
    assert status == 200 and ctype.startswith("text/html")
    for needle in (b'id="yes"', b">Yes</button>", b">No</button>", b">Skip</button>"):
        assert needle in page
    assert b"http://" not in page and b"https://" not in page  # nothing from the internet
    state = json.loads(_get(url + "api/state")[2])
    q = state["question"]
    assert state["ready"] and state["demo"] and q["number"] == 1
    assert re.fullmatch(r"Is on\([a-z]+ \d+, [a-z]+ \d+\) true here\?", q["text"])
    assert 0.0 < q["belief"] < 1.0 and len(state["rates"]) == 1
    assert 0.5 <= state["estimated_rate"] <= 1.0  # the learner's own estimate, shown beside
    status, ctype, png = _get(url + q["pictures"][0]["url"][1:])
    assert status == 200 and ctype == "image/png" and png.startswith(b"\x89PNG")
    status, body = _post(url + "api/answer", {"question": q["id"], "answer": "yes"})
    assert status == 200 and body["counted"] and body["state"]["question"]["number"] == 2
    status, body = _post(url + "api/answer", {"question": q["id"], "answer": "yes"})
    assert status == 200 and not body["counted"]  # a second tab: counted once
    status, body = _post(url + "api/answer", {"question": q["id"], "answer": "no"})
    assert status == 409 and "not the one on screen" in body["error"]
    assert _post(url + "api/answer", b"{not json")[0] == 400
    assert _post(url + "api/answer", {"question": "x", "answer": "yes"})[0] == 409
    q2 = body["state"]["question"]
    assert _post(url + "api/answer", {"question": q2["id"], "answer": "maybe"})[0] == 400
    assert len(read_session(session.path).records) == 1
    status, body = _post(url + "api/undo", {"question": "q9-9"})
    assert status == 409 and "not the last one answered" in body["error"]
    last = body["state"]["last_answer"]
    assert last == {"id": q["id"], "answer": "yes"}
    status, body = _post(url + "api/undo", {"question": last["id"]})
    assert status == 200 and body["state"]["question"]["id"] == q["id"]  # asked again
    assert body["state"]["labels"] == 0 and body["state"]["last_answer"] is None
    assert read_session(session.path).records == () and read_session(session.path).undone == 1
    assert _post(url + "api/undo", {"question": last["id"]})[0] == 409  # once only
    assert _post(url + "api/answer", {"question": q["id"], "answer": "yes"})[0] == 200
    assert _post(url + "api/answer", {"question": q2["id"], "answer": "no"})[0] == 200
    state = json.loads(_get(url + "api/state")[2])
    assert state["done"] and state["question"] is None and state["summary"]["labels"] == 2
    assert server.done.is_set()


def test_a_port_in_use_is_a_one_line_error(tmp_path, capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        code = main(["teach", "on", "--port", str(port), "--session", str(tmp_path / "s.jsonl")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert f"torchsym teach: error: port {port} on 127.0.0.1 is in use" in err
    assert not (tmp_path / "s.jsonl").exists()


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--resume"], "--resume: no session file"),
        (["--no-resume-but-exists"], "exists; pass --resume to continue it"),
        (["--other-symbol"], "is a session for 'close' (feature map 'binary'), not for 'on'"),
        (["--no-oracle"], "symbol 'on' has no oracle, and demo mode needs one"),
        (["--port", "70000"], "--port: must be at most 65535"),
    ],
)
def test_bad_input_is_a_one_line_error(tmp_path, capsys, monkeypatch, argv, needle):
    path = tmp_path / "s.jsonl"
    if argv[0] in ("--no-resume-but-exists", "--other-symbol"):
        from torchsym.teach.records import SessionWriter

        cfg = TeachingConfig(symbol="close" if argv[0] == "--other-symbol" else "on")
        SessionWriter(path, header=cfg.header()).close()
        argv = ["--resume"] if argv[0] == "--other-symbol" else []
    if argv and argv[0] == "--no-oracle":
        # adapted: the registry's spec without an oracle (was: scenegen's ORACLES without it)
        monkeypatch.setitem(SYMBOLS, "on", dataclasses.replace(SYMBOLS["on"], oracle=None))
        argv = []
    before = path.read_bytes() if path.exists() else None
    code = main(["teach", "on", "--session", str(path), "--port", "0", *argv])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith("torchsym teach: error: ") and needle in err, err
    assert (path.read_bytes() if path.exists() else None) == before


# ------------------------------------------------------------------------ end to end
class _Teach:
    """``torchsym teach on --teacher web`` as a subprocess, its stderr read by a thread."""

    def __init__(self, session, symbol, *extra):
        cmd = [sys.executable, "-m", "torchsym.cli", "teach", "on", "--teacher", "web"]
        cmd += ["--queries", "3", "--session", str(session), "-o", str(symbol), "--port", "0"]
        self.proc = subprocess.Popen(
            [*cmd, *SMALL, *extra],
            stderr=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            text=True,
            encoding="utf-8",
            errors="replace",  # a stray byte must not end the reader thread silently
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.url = self.wait_for(r"ready: open (http://\S+) ").group(1)

    def _read(self):
        assert self.proc.stderr is not None
        try:
            for line in self.proc.stderr:
                self.lines.put(line)
        except Exception as e:  # reported by wait_for instead of dying unseen
            self.lines.put(f"<reader failed: {e!r}>\n")

    def wait_for(self, pattern, timeout=90.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                # exited, and its last lines read (the reader ends at end of file)
                reader_done = self.proc.poll() is not None and not self._reader.is_alive()
                if reader_done and self.lines.empty():
                    break
                continue
            self.seen.append(line)
            m = re.search(pattern, line)
            if m:
                return m
        raise AssertionError(
            f"no line matching {pattern!r} (exit status {self.proc.poll()}); got:\n"
            + "".join(self.seen)
        )

    def stop(self):
        """Ctrl-C: the server stops cleanly."""
        self.proc.send_signal(signal.SIGINT)
        self.wait_for(r"stopped; \d+ answers are in")
        assert self.proc.wait(timeout=30) == 0
        self._close()

    def kill(self):
        self.proc.kill()
        self.proc.wait(timeout=30)
        self._close()

    def _close(self):
        """The reader has seen the end of stderr; close the pipe."""
        self._reader.join(timeout=30)
        if self.proc.stderr is not None:
            self.proc.stderr.close()


def _browser():
    sync_api = pytest.importorskip("playwright.sync_api", reason="needs playwright (test extra)")
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"needs Debian's chromium at {CHROMIUM} (.ci/run installs it)")
    return sync_api


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    sync_api = _browser()
    profile = tmp_path_factory.mktemp("chromium-profile")
    with sync_api.sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            str(profile),
            executable_path=CHROMIUM,
            headless=True,
            viewport={"width": 1280, "height": 860},
            args=[
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
            ],
        )
        ctx.set_default_timeout(60_000)
        sync_api.expect.set_options(timeout=60_000)  # a loaded CI machine is slow
        yield ctx.new_page()
        ctx.close()


def _click(page, name, labels_after):
    expect = pytest.importorskip("playwright.sync_api").expect
    button = page.get_by_role("button", name=name, exact=True)
    expect(button).to_be_enabled()
    button.click()
    expect(page.locator("#count")).to_contain_text(f"{labels_after} of 3 labels")


def _state(url):
    return json.loads(_get(url + "api/state")[2])


def test_teaching_in_the_browser_end_to_end(page, tmp_path):
    expect = pytest.importorskip("playwright.sync_api").expect
    # a whole session: Yes, No, then the keyboard shortcut y
    s1, pt1 = tmp_path / "s1.jsonl", tmp_path / "on1.pt"
    teach = _Teach(s1, pt1)
    try:
        page.goto(teach.url)
        expect(page.locator("#question")).to_contain_text(re.compile(r"Is on\(.+\) true here\?"))
        _click(page, "Yes", 1)
        _click(page, "No", 2)
        expect(page.locator("#rateplot circle")).to_have_count(3)
        expect(page.locator("#pictures img")).to_have_count(2)
        page.wait_for_function(
            "Array.from(document.querySelectorAll('#pictures img'))"
            ".every(i => i.complete && i.naturalWidth > 0)"
        )
        update = os.environ.get("TORCHSYM_UPDATE_DOCS") == "1"
        shot = SCREENSHOT if update else tmp_path / "page.png"
        page.screenshot(path=str(shot), full_page=True)
        assert shot.stat().st_size > 10_000  # the page with its pictures, not a blank
        page.keyboard.press("y")
        expect(page.locator("#summary")).to_be_visible()
        expect(page.locator("#sessionfile")).to_have_text(str(s1))
        expect(page.locator("#symbolfile")).to_have_text(str(pt1))
        teach.wait_for(r"all 3 questions answered")
        teach.stop()
    finally:
        if teach.proc.poll() is None:
            teach.kill()
    recs = read_session(s1, "on", "binary").records
    assert [r.answer for r in recs] == ["yes", "no", "yes"]
    assert Symbol.load(pt1).classifier.fitted

    # killed after the second answer, then resumed: the third question, nothing lost
    s2, pt2 = tmp_path / "s2.jsonl", tmp_path / "on2.pt"
    teach = _Teach(s2, pt2)
    try:
        page.goto(teach.url)
        _click(page, "No", 1)
        second = _state(teach.url)["question"]
        _click(page, "No", 2)
        page.keyboard.press("u")  # take the second answer back: the same question again
        expect(page.locator("#count")).to_contain_text("1 of 3 labels")
        expect(page.locator("#question")).to_have_text(second["text"])
        assert _state(teach.url)["question"]["id"] == second["id"]
        _click(page, "Yes", 2)
        third = _state(teach.url)["question"]
        assert third["number"] == 3
    finally:
        teach.kill()  # SIGKILL: no chance to clean up
    before = s2.read_bytes()
    assert b'"undo": 2' in before  # appended, never an edit in place
    assert [r.answer for r in read_session(s2).records] == ["no", "yes"]
    teach = _Teach(s2, pt2, "--resume")
    try:
        assert _state(teach.url)["question"]["id"] == third["id"]
        page.goto(teach.url)
        expect(page.locator("#question")).to_have_text(third["text"])
        _click(page, "No", 3)
        expect(page.locator("#summary")).to_be_visible()
        teach.stop()
    finally:
        if teach.proc.poll() is None:
            teach.kill()
    assert s2.read_bytes().startswith(before)
    recs = read_session(s2, "on").records
    assert [r.answer for r in recs] == ["no", "yes", "no"]
    assert recs[2].index == int(third["id"].split("-")[1])
    assert Symbol.load(pt2).classifier.fitted


def test_the_server_waits_at_exit_for_a_request_still_being_handled():
    server = TeachingServer("127.0.0.1", 0)
    try:
        started, release = threading.Event(), threading.Event()

        def handling():
            with server.busy():
                started.set()
                release.wait(10)

        worker = threading.Thread(target=handling)
        worker.start()
        started.wait(10)
        assert not server.wait_idle(0.05)  # an answer being written: not idle
        release.set()
        assert server.wait_idle(10)
        worker.join(10)
    finally:
        server.server_close()
