"""The terminal teacher: the robot's questions as text, answered at a ``[y/n/s]`` prompt.

Works over ssh with no display: each question is a text description of the scene (every
object's readable name, position, size and tilt; the arguments marked ``*``), the path of a
rendered picture from each of the two viewpoints (to open, or copy, if you like), what the
robot believes and expects to learn, in a robot session how the robot built the scene
(operations, failed ones), and a prompt ending in ``[y/n/s]``. ``u`` takes back the last
answer (:meth:`~torchsym.teach.session.TeachingSession.undo`) and asks its question again. End
of input (Ctrl-D) or Ctrl-C stops; every answer given is already in the session file.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from typing import TextIO

from torchsym.teach.questions import Question, describe_situation
from torchsym.teach.records import SessionFile
from torchsym.teach.session import (
    GAIN_MEANING,
    StaleQuestionError,
    TeachingConfig,
    TeachingSession,
    prepare,
)

__all__ = ["PROMPT", "ask", "parse_answer", "run_terminal"]

PROMPT = "Your answer [y/n/s]: "
"""The prompt (yes / no / skip)."""

_WORDS = {"y": "yes", "yes": "yes", "n": "no", "no": "no", "s": "skip", "skip": "skip"}
_UNDO = ("u", "undo")


def parse_answer(text: str) -> str | None:
    """``"yes"``, ``"no"`` or ``"skip"`` for what was typed (``y``, ``No``, ...), else ``None``.

    Example:
        >>> parse_answer(" Y "), parse_answer("skip"), parse_answer("maybe")
        ('yes', 'skip', None)
    """
    return _WORDS.get(text.strip().lower())


def ask(
    session: TeachingSession,
    q: Question,
    read: Callable[[str], str] = input,
    out: TextIO = sys.stdout,
    pictures: bool = True,
) -> str:
    """Show one question and read the answer (asking again until it is y, n or s).

    Args:
        session: The session.
        q: Its question on screen.
        read: Reads one answer after showing the prompt.
        out: Where the question is written.
        pictures: Render the two pictures and print their paths.

    Returns:
        ``"yes"``, ``"no"``, ``"skip"``, or ``"undo"`` (take back the last answer).

    Raises:
        EOFError: At the end of input.
    """
    c = session.config
    print(f"\nQuestion {q.number} ({session.labels_given} of {c.queries} labels so far)", file=out)
    if q.phase == "initial":
        print(f"  (first, a situation where {c.symbol} holds is needed)", file=out)
    print(f"  {q.text}", file=out)
    for line in describe_situation(q.situation):
        print(f"    {line}", file=out)
    if q.belief is not None and q.gain is not None:
        print(
            f"  the robot's probability that it holds: {q.belief:.2f}; expected gain "
            f"{q.gain:.4f} ({GAIN_MEANING[c.strategy]})",
            file=out,
        )
    if q.build_text is not None:
        print(f"  {q.build_text}", file=out)
    estimate = session.estimated_rate()
    if estimate is not None:
        print(f"  the robot's estimate of its own test rate: {estimate:.3f}", file=out)
    if session.rates:
        print(f"  test classification rate so far: {session.rates[-1][1]:.3f}", file=out)
    if pictures:
        paths = ", ".join(os.fspath(p.resolve()) for p in session.pictures(q))
        print(f"  pictures: {paths}", file=out)
    if session.records:
        print("  (u takes back your last answer)", file=out)
    out.flush()
    while True:
        typed = read(PROMPT)
        if typed.strip().lower() in _UNDO and session.records:
            return "undo"
        answer = parse_answer(typed)
        if answer is not None:
            return answer
        print("  please answer y (yes), n (no) or s (skip)", file=out, flush=True)


def run_terminal(
    config: TeachingConfig,
    path: str | os.PathLike[str],
    previous: SessionFile | None,
    symbol_path: str | os.PathLike[str] | None,
    read: Callable[[str], str] = input,
    out: TextIO = sys.stdout,
    pictures: bool = True,
) -> int:
    """Run a teaching session in the terminal.

    Args:
        config: The settings (:func:`~torchsym.teach.session.open_session`'s).
        path: The session file.
        previous: Its contents when resuming, else ``None``.
        symbol_path: Where the symbol is saved after every label.
        read: Reads one answer after showing the prompt (default :func:`input`).
        out: Where questions are written.
        pictures: Render each question's pictures (and print their paths).

    Returns:
        The exit status, 0.
    """
    print(f"preparing the session (sampling {config.pool} situations)...", file=out, flush=True)
    if config.robot:
        print("the robot builds each question's situation (seconds each)...", file=out, flush=True)
    session = TeachingSession(prepare(config), config, path, previous, symbol_path)
    try:
        if previous is not None:
            print(f"resumed {path}: {len(previous.records)} answers replayed", file=out)
        q = session.current_question()
        while q is not None:
            answer = ask(session, q, read, out, pictures)
            if answer != "undo":
                q = session.answer(q.id, answer).next
                continue
            try:
                q = session.undo()
                print("  taken back: that question again", file=out)
            except StaleQuestionError as e:
                print(f"  {e}", file=out)
    except (EOFError, KeyboardInterrupt):
        n = len(session.records)
        print(f"\nstopped; {n} answers are in {path} (resume with --resume)", file=out)
        return 0
    finally:
        session.close()
    s = session.summary()
    rate = "" if s["test_rate"] is None else f"; test classification rate {s['test_rate']:.3f}"
    print(
        f"\n{s['finished']}: {s['answers']['yes']} yes, {s['answers']['no']} no, "
        f"{s['answers']['skip']} skipped{rate}\nsaved {s['symbol_file']}\n"
        f"session file {s['session_file']}",
        file=out,
        flush=True,
    )
    return 0
