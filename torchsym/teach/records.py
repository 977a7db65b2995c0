"""Teaching-session files: every answer a person gives, durably, one JSON line each.

A session file is JSON lines. The first line is the header, the learner's settings::

    {"format": "torchsym.TeachingSession/1", "symbol": "on", "features": "binary",
     "strategy": "global", "seed": 0, "pool": 500, "candidates": 100, "reference": 100,
     "test": 1000, "demo": true, "robot": false, "created": 1718000000.0}

Then one line per answer, in the order given::

    {"question": 3, "phase": "query", "index": 417, "situation": {scene JSON, with "query"},
     "args": ["s1", "b1"], "features": [18 floats], "answer": "yes", "asked": 1718000012.5,
     "answered": 1718000015.1, "belief": 0.43, "gain": 0.021}

``answer`` is ``"yes"``, ``"no"`` or ``"skip"``; ``phase`` is ``"initial"`` while the learner
still looks for a first situation where the symbol holds (without an oracle), else
``"query"``; ``belief`` (the model's probability before the answer) and ``gain`` (the
acquisition value: for the ``global`` strategy, the expected reduction of the integrated
entropy) are ``null`` in the initial phase. Times are Unix seconds. The scene is the form of
:meth:`scenegen.scene.Scene.to_dict`, so any scene tool reads it.

In a robot session (``"robot": true``) the robot built each queried situation: ``situation``
is the *built* scene (what the teacher labelled), ``features`` the features of what the robot
*sensed* (what the learner learned from), ``index`` the chosen re-arrangement among the
question's fresh candidates, and a ``build`` object adds the rest (:class:`BuildRecord`)::

    "build": {"planned": {scene JSON}, "sensed": {scene JSON}, "operations": 4,
              "failed_operations": 1, "seconds": 6.2, "feature_error": 0.08,
              "rng_state": {numpy's bit generator state after the build}}

``build`` is absent (or ``null``) where the robot did not build the situation.

An answer taken back is never edited in place: an undo line is appended instead, naming the
question it takes back (always the last answer standing)::

    {"undo": 3, "at": 1718000020.2}

The question is then asked again, and its new answer follows with the same number.
:func:`read_session` gives the answers standing (:attr:`SessionFile.records`) and counts the
undone ones (:attr:`SessionFile.undone`).

:class:`SessionWriter` appends each record with ``write``, ``flush`` and ``os.fsync`` before
returning: a killed process loses at most the question on screen. :func:`read_session`
reports a corrupt last line (a crash in the middle of a write) with its file and line number
and skips it; a corrupt line before the last is refused, and so is a header for another
symbol or feature map.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any, Literal, cast, get_args

from torchsym.errors import TorchsymError

__all__ = [
    "ANSWERS",
    "PHASES",
    "SESSION_FORMAT",
    "Answer",
    "AnswerRecord",
    "BuildRecord",
    "Phase",
    "SessionError",
    "SessionFile",
    "SessionHeader",
    "SessionWriter",
    "read_session",
]

logger = logging.getLogger(__name__)

SESSION_FORMAT = "torchsym.TeachingSession/1"
"""The ``format`` of a session file's header."""

Answer = Literal["yes", "no", "skip"]
"""An answer a teacher can give."""

ANSWERS: tuple[Answer, ...] = get_args(Answer)
"""The answers a teacher can give."""

Phase = Literal["initial", "query"]
"""``"initial"`` (looking for a first positive, no learner question yet) or ``"query"``."""

PHASES: tuple[Phase, ...] = get_args(Phase)
"""The phases of a session."""


class SessionError(TorchsymError, ValueError):
    """A session file that cannot be used: malformed, or made for another learner."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class SessionHeader:
    """The first line of a session file: what the learner was built from.

    Attributes:
        symbol: The symbol taught, e.g. ``"on"``.
        features: Its feature map's name, e.g. ``"binary"``.
        strategy: ``"random"``, ``"local"`` or ``"global"``.
        seed: Seeds the bank, the test set, the references and the candidate draws.
        pool: Situations in the bank.
        candidates: Fresh candidates scored per question.
        reference: Reference situations (``global``).
        test: Test situations for the classification rate (0 without an oracle).
        demo: Whether the oracle chose the initial example and scores the test set.
        robot: Whether the robot built the situations.
        created: When the session began (Unix seconds).
    """

    symbol: str
    features: str
    strategy: str
    seed: int
    pool: int
    candidates: int
    reference: int
    test: int
    demo: bool
    robot: bool = False
    created: float = dataclasses.field(default_factory=time.time)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form, with ``format`` first."""
        return {"format": SESSION_FORMAT, **dataclasses.asdict(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "header") -> SessionHeader:
        """Parse a header line.

        Raises:
            SessionError: If it is not a session header or a field is missing or mistyped.
        """
        if not isinstance(d, Mapping) or d.get("format") != SESSION_FORMAT:
            got = d.get("format") if isinstance(d, Mapping) else type(d).__name__
            raise SessionError(f"{where}: not a teaching session (format {got!r})")
        kinds = {
            "symbol": str,
            "features": str,
            "strategy": str,
            "seed": int,
            "pool": int,
            "candidates": int,
            "reference": int,
            "test": int,
            "demo": bool,
            "robot": bool,
            "created": (int, float),
        }
        values: dict[str, Any] = {}
        for key, kind in kinds.items():
            if key not in d:
                raise SessionError(f"{where}: missing field {key!r}")
            v = d[key]
            if not isinstance(v, kind) or (kind is int and isinstance(v, bool)):
                raise SessionError(f"{where}: field {key!r} has the wrong type ({v!r})")
            values[key] = v
        return cls(**values)

    def check(self, symbol: str, features: str, path: str | os.PathLike[str]) -> None:
        """Refuse a session made for another symbol or feature map.

        Raises:
            SessionError: Naming the file, what it holds and what was asked for.
        """
        if (self.symbol, self.features) != (symbol, features):
            raise SessionError(
                f"{os.fspath(path)} is a session for {self.symbol!r} (feature map "
                f"{self.features!r}), not for {symbol!r} (feature map {features!r})"
            )


@dataclasses.dataclass(frozen=True, kw_only=True)
class BuildRecord:
    """How the robot built a question's situation (robot sessions).

    Attributes:
        planned: The situation the criterion chose, in
            :meth:`scenegen.scene.Scene.to_dict` form.
        sensed: What the robot perceived of the built scene (same form); the record's
            ``features`` are its features.
        operations: Pick-and-place operations the build took.
        failed_operations: Operations that failed (planning or grasp).
        seconds: Time of the build (planning and simulated execution).
        feature_error: Distance between the planned and the sensed features.
        rng_state: The noise generator's state after the build
            (``numpy.random.Generator.bit_generator.state``): resuming replays the build from
            the record without the robot.
    """

    planned: dict[str, Any]
    sensed: dict[str, Any]
    operations: int
    failed_operations: int
    seconds: float
    feature_error: float
    rng_state: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """The JSON form."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "build") -> BuildRecord:
        """Parse a record's ``build`` object.

        Raises:
            SessionError: For a missing or mistyped field, naming it.
        """
        if not isinstance(d, Mapping):
            raise SessionError(f"{where}: must be a JSON object, got {type(d).__name__}")
        return cls(
            planned=_typed(d, "planned", dict, where),
            sensed=_typed(d, "sensed", dict, where),
            operations=_typed(d, "operations", int, where),
            failed_operations=_typed(d, "failed_operations", int, where),
            seconds=float(_typed(d, "seconds", (int, float), where)),
            feature_error=float(_typed(d, "feature_error", (int, float), where)),
            rng_state=_typed(d, "rng_state", dict, where),
        )


@dataclasses.dataclass(frozen=True, kw_only=True)
class AnswerRecord:
    """One answer of a session file.

    Attributes:
        question: 1-based number of the question in the session.
        phase: ``"initial"`` (looking for a first positive) or ``"query"``.
        index: Index of the situation in the bank (a robot build: of the chosen
            re-arrangement among the question's candidates).
        situation: The scene, in :meth:`scenegen.scene.Scene.to_dict` form (a robot build:
            the built scene).
        args: The argument object names.
        features: The situation's (standardised) features, ``d`` floats (a robot build: of
            the sensed scene).
        answer: ``"yes"``, ``"no"`` or ``"skip"``.
        asked: When the question was shown (Unix seconds).
        answered: When the answer came (Unix seconds).
        belief: The model's probability before the answer, ``None`` in the initial phase.
        gain: The acquisition value (expected information gain), ``None`` in the initial
            phase.
        build: How the robot built the situation, ``None`` where it did not.
    """

    question: int
    phase: Phase
    index: int
    situation: dict[str, Any]
    args: tuple[str, ...]
    features: tuple[float, ...]
    answer: Answer
    asked: float
    answered: float
    belief: float | None = None
    gain: float | None = None
    build: BuildRecord | None = None

    def __post_init__(self) -> None:
        if self.answer not in ANSWERS:
            raise ValueError(f"answer must be one of {ANSWERS}, got {self.answer!r}")
        if self.phase not in PHASES:
            raise ValueError(f"phase must be one of {PHASES}, got {self.phase!r}")

    @property
    def label(self) -> bool | None:
        """``True`` for yes, ``False`` for no, ``None`` for a skip."""
        return None if self.answer == "skip" else self.answer == "yes"

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (non-finite beliefs and gains become ``null``)."""
        d = dataclasses.asdict(self)
        if self.build is None:
            del d["build"]  # the lines of a session without the robot stay as they were
        d["args"] = list(self.args)
        d["features"] = list(self.features)
        for k in ("belief", "gain"):
            if d[k] is not None and not math.isfinite(d[k]):
                d[k] = None
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "record") -> AnswerRecord:
        """Parse an answer line.

        Raises:
            SessionError: For a missing or mistyped field, naming it.
        """
        if not isinstance(d, Mapping):
            raise SessionError(f"{where}: must be a JSON object, got {type(d).__name__}")
        answer = _typed(d, "answer", str, where)
        if answer not in ANSWERS:
            raise SessionError(f"{where}: answer must be one of {ANSWERS}, got {answer!r}")
        phase = _typed(d, "phase", str, where)
        if phase not in PHASES:
            raise SessionError(f"{where}: phase must be one of {PHASES}, got {phase!r}")
        features = _typed(d, "features", list, where)
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in features):
            raise SessionError(f"{where}: field 'features' must be a list of numbers")
        args = _typed(d, "args", list, where)
        if not all(isinstance(v, str) for v in args):
            raise SessionError(f"{where}: field 'args' must be a list of object names")
        return cls(
            question=_typed(d, "question", int, where),
            phase=cast(Phase, phase),
            index=_typed(d, "index", int, where),
            situation=_typed(d, "situation", dict, where),
            args=tuple(args),
            features=tuple(float(v) for v in features),
            answer=cast(Answer, answer),
            asked=float(_typed(d, "asked", (int, float), where)),
            answered=float(_typed(d, "answered", (int, float), where)),
            belief=_optional_float(d, "belief", where),
            gain=_optional_float(d, "gain", where),
            build=None
            if d.get("build") is None
            else BuildRecord.from_dict(d["build"], f"{where}, build"),
        )


def _typed(d: Mapping[str, Any], key: str, kind: Any, where: str) -> Any:
    if key not in d:
        raise SessionError(f"{where}: missing field {key!r}")
    v = d[key]
    if not isinstance(v, kind) or (kind is int and isinstance(v, bool)):
        raise SessionError(f"{where}: field {key!r} has the wrong type ({type(v).__name__})")
    return v


def _optional_float(d: Mapping[str, Any], key: str, where: str) -> float | None:
    v = d.get(key)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SessionError(f"{where}: field {key!r} must be a number or null")
    return float(v)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SessionFile:
    """What :func:`read_session` found in a session file.

    Attributes:
        path: The file.
        header: Its header.
        records: The answers, in order.
        valid_bytes: Length of the part of the file that parsed (appending starts here).
        corrupt_line: 1-based number of a corrupt last line that was skipped, or ``None``.
        lines: The 1-based line number of each record.
        undone: How many answers undo lines took back (they are not in ``records``).
    """

    path: Path
    header: SessionHeader
    records: tuple[AnswerRecord, ...]
    valid_bytes: int
    corrupt_line: int | None = None
    lines: tuple[int, ...] = ()
    undone: int = 0


def read_session(
    path: str | os.PathLike[str],
    symbol: str | None = None,
    features: str | None = None,
) -> SessionFile:
    """Read a session file.

    A corrupt last line (cut off by a crash mid-write, or otherwise unreadable) is reported
    (a ``logging`` warning naming file and line) and skipped; :attr:`SessionFile.corrupt_line`
    says which. Anything else that does not parse is refused.

    Args:
        path: The file.
        symbol: If given, refuse a session for another symbol.
        features: If given (with ``symbol``), refuse a session for another feature map.

    Returns:
        The header and the answers.

    Raises:
        FileNotFoundError: If there is no such file.
        SessionError: For an empty file, a bad header, a corrupt line before the last, or a
            session for another symbol or feature map; naming the file and the line.
    """
    path = Path(path)
    data = path.read_bytes()
    name = os.fspath(path)
    lines = data.split(b"\n")
    # offsets[i] = byte offset where line i starts
    offsets = [0]
    for line in lines:
        offsets.append(offsets[-1] + len(line) + 1)
    complete = lines[:-1]  # every line ended by a newline
    tail = lines[-1]  # bytes after the last newline: a cut-off write, or nothing
    entries = [(i + 1, ln) for i, ln in enumerate(complete)]
    if tail.strip():
        entries.append((len(complete) + 1, tail))
    entries = [(no, ln) for no, ln in entries if ln.strip()]
    if not entries:
        raise SessionError(f"{name}: empty session file (no header)")
    last_no = entries[-1][0]
    first_no, first = entries[0]
    try:
        header = SessionHeader.from_dict(_json(first, name, first_no), f"{name}, line {first_no}")
    except SessionError as e:
        raise SessionError(f"{e}; a session file starts with its header") from None
    if symbol is not None:
        header.check(symbol, header.features if features is None else features, path)
    records: list[AnswerRecord] = []
    numbers: list[int] = []
    valid = offsets[first_no]
    corrupt: int | None = None
    undone = 0
    for no, raw in entries[1:]:
        where = f"{name}, line {no}"
        try:
            d = _json(raw, name, no)
            if isinstance(d, Mapping) and "undo" in d:
                _check_undo(d, records, where)
                records.pop()
                numbers.pop()
                undone += 1
                valid = offsets[no]
                continue
            rec = AnswerRecord.from_dict(d, where)
            if rec.question != len(records) + 1:
                raise SessionError(
                    f"{where}: question {rec.question} out of order (expected {len(records) + 1})"
                )
        except SessionError as e:
            if no != last_no:
                raise
            corrupt = no
            logger.warning("corrupt last line skipped (an interrupted write?): %s", e)
            break
        records.append(rec)
        numbers.append(no)
        valid = offsets[no]
    return SessionFile(
        path=path,
        header=header,
        records=tuple(records),
        valid_bytes=min(valid, len(data)),
        corrupt_line=corrupt,
        lines=tuple(numbers),
        undone=undone,
    )


def _check_undo(d: Mapping[str, Any], records: list[AnswerRecord], where: str) -> None:
    """Refuse an undo line that does not take back the last answer standing."""
    n = d["undo"]
    if isinstance(n, bool) or not isinstance(n, int):
        raise SessionError(f"{where}: field 'undo' must be a question number, got {n!r}")
    if not records or records[-1].question != n:
        last = records[-1].question if records else None
        raise SessionError(
            f"{where}: undo of question {n}, but the last answer standing is question {last}"
        )


def _json(raw: bytes, name: str, no: int) -> Any:
    try:
        return json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise SessionError(f"{name}, line {no}: corrupt line ({_short(e)})") from None
    except RecursionError:
        raise SessionError(f"{name}, line {no}: corrupt line (JSON nested too deeply)") from None


def _short(e: Exception) -> str:
    s = str(e)
    return s if len(s) < 120 else s[:117] + "..."


class SessionWriter:
    """Append records to a session file, each durably (``flush`` and ``fsync``).

    Args:
        path: The file.
        header: Written first when the file is new.
        resume: Append to an existing session instead: the file is cut back to
            ``resume.valid_bytes`` first (the bytes of a corrupt last line are kept in
            ``PATH.corrupt``).

    Raises:
        FileExistsError: For a new session where the file already exists (never
            overwritten).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        header: SessionHeader | None = None,
        resume: SessionFile | None = None,
    ) -> None:
        self.path = Path(path)
        self._f: IO[str]
        if resume is None:
            if header is None:
                raise ValueError("SessionWriter: a new session needs a header")
            self._f = open(self.path, "x", encoding="utf-8")  # noqa: SIM115 - closed in close()
            self._write(header.to_dict())
            _fsync_dir(self.path)
        else:
            size = self.path.stat().st_size
            if size > resume.valid_bytes:
                with open(self.path, "rb") as f:
                    f.seek(resume.valid_bytes)
                    cut = f.read()
                keep = self.path.with_name(self.path.name + ".corrupt")
                with open(keep, "ab") as g:
                    g.write(cut + b"\n")
                    g.flush()
                    os.fsync(g.fileno())
                logger.warning(
                    "%s: cut %d bytes of a corrupt last line (kept in %s)",
                    self.path,
                    len(cut),
                    keep,
                )
                with open(self.path, "r+b") as f:
                    f.truncate(resume.valid_bytes)
                    f.flush()
                    os.fsync(f.fileno())
            self._f = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - closed in close()

    def _write(self, d: Mapping[str, Any]) -> None:
        self._f.write(json.dumps(d, separators=(", ", ": "), allow_nan=False) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def append(self, record: AnswerRecord) -> None:
        """Write one answer; it is on disk when this returns."""
        self._write(record.to_dict())

    def append_undo(self, question: int, at: float) -> None:
        """Write that the answer to ``question`` (the last one) is taken back, durably."""
        self._write({"undo": question, "at": at})

    def close(self) -> None:
        """Close the file."""
        if not self._f.closed:
            self._f.close()

    def __enter__(self) -> SessionWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _fsync_dir(path: Path) -> None:
    """Make a new file's directory entry durable too (where the OS allows)."""
    try:
        fd = os.open(path.parent, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. Windows
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)
