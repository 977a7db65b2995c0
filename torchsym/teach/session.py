"""A person teaches a symbol: the teaching session, independent of how questions are shown.

The paper (sec. 1, 4.3) has a human teacher answer the robot's questions: "is the symbol true
in this situation?". :class:`TeachingSession` holds an :class:`~torchsym.active.learner.ActiveLearner`
and turns its loop inside out, because a person answers in their own time:
:meth:`~TeachingSession.current_question` is the question on screen (with an id),
:meth:`~TeachingSession.answer` takes ``yes``, ``no`` or ``skip`` for that id. Every answer is
appended to the session file (:mod:`torchsym.teach.records`), flushed and fsynced, *before* the
learner moves on, so a killed process loses at most the question on screen; the symbol is
saved after every label. The web page (:mod:`torchsym.teach.web`) and the terminal
(:mod:`torchsym.teach.terminal`) are two faces of the same session.

Answers are counted once: a repeated answer to the question just answered (a second browser
tab, a retried request) is acknowledged without being counted again; an answer to a question
that is not on screen (any other id) is refused with :class:`StaleQuestionError`.

Resuming replays the recorded answers into a fresh learner built from the header's settings:
the learner proposes question by question exactly as it did (the same seed gives the same
candidate draws), each proposal is checked against the recorded situation and features, and
the recorded answer is told to it. The model is therefore the same, fit for fit, and so is the
next question.

Demo mode (an oracle exists for the symbol) is the paper's setup: the oracle picks the
initial situation where the symbol holds, and scores a test set after every answer (the test
classification rate of Fig. 3). Without demo mode nothing asks the oracle: the session first
shows situations in a seeded random order until the teacher says yes to one (the ``initial``
phase; its no's and skips are kept too), then the learner asks.

With the robot (``robot=True``, :class:`~torchsym.active.robot.RobotLearner`), each question is
a scene the robot *built*: it samples re-arrangements of the objects on the table, scores them,
builds the best (planning and noisy execution, :func:`kinematics.execution.build`), and asks
about what was built; the learner adds the *sensed* features with the answer. A skipped build
still leaves the table as built. The record of a build keeps the planned, built and sensed
scenes, the build's figures and the noise generator's state after it, so resuming replays a
robot session without the robot: the candidates are drawn and scored again (which checks the
model, fit for fit), the recorded build is taken instead of planning, and the replayed sensed
features are checked against the recorded ones. The planner's own randomness is seeded per
call, so nothing else depends on the skipped build, and the result is exact.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import re
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from scenegen.scene import Scene
from torchsym.symbols.data import SYMBOL_FEATURES, LearningSetup, learning_setup
from torchsym.symbols.features import Situation
from torchsym.active.learner import STRATEGIES, ActiveLearner, Proposal, classification_rate
from torchsym.active.robot import PendingBuild, RobotLearner, robot_references
from torchsym.teach.records import (
    ANSWERS,
    AnswerRecord,
    BuildRecord,
    SessionError,
    SessionFile,
    SessionHeader,
    SessionWriter,
    read_session,
)

__all__ = [
    "ROBOT_CANDIDATES",
    "VIEWS",
    "AnswerOutcome",
    "Question",
    "StaleQuestionError",
    "TeachingConfig",
    "TeachingSession",
    "TeachingSetup",
    "describe_situation",
    "has_oracle",
    "object_labels",
    "open_session",
    "prepare",
    "render_question",
]

logger = logging.getLogger(__name__)

VIEWS: tuple[tuple[str, float, float], ...] = (("front", 25.0, -60.0), ("above", 62.0, 35.0))
"""The two viewpoints of a question's pictures: ``(name, elevation, azimuth)`` in degrees."""

GAIN_MEANING = {
    "global": "expected reduction of the integrated entropy (eq. 2-3)",
    "local": "predictive entropy (eq. 4)",
    "random": "a random score (the baseline strategy)",
}
"""What a question's ``gain`` is, per strategy."""

ROBOT_CANDIDATES = 30
"""At most this many re-arrangements are scored per robot question (as ``torchsym learn
--robot`` does)."""


class StaleQuestionError(ValueError):
    """An answer for a question that is not the one on screen."""


def has_oracle(symbol: str) -> bool:
    """Whether the simulated teacher (a geometric oracle) knows the symbol."""
    from scenegen.oracles import ORACLES

    return symbol in ORACLES


# ------------------------------------------------------------------------------ settings
@dataclasses.dataclass(frozen=True)
class TeachingConfig:
    """What a teaching session is built from.

    Attributes:
        symbol: The symbol to teach (one of :data:`~torchsym.symbols.data.SYMBOL_FEATURES`).
        strategy: ``"global"``, ``"local"`` or ``"random"``.
        queries: Labels (yes or no) to ask for after the initial example.
        seed: Seeds the bank, the test set, the references and the candidate draws.
        pool: Situations in the bank.
        candidates: Fresh candidates scored per question.
        reference: Reference situations for ``"global"``.
        test: Test situations for the classification rate (demo mode).
        demo: Use the oracle for the initial example and the test rate.
        robot: The robot builds each queried situation (at most :data:`ROBOT_CANDIDATES`
            candidate re-arrangements of the objects on the table per question); the teacher
            labels the built scene.
    """

    symbol: str
    strategy: str = "global"
    queries: int = 20
    seed: int = 0
    pool: int = 500
    candidates: int = 100
    reference: int = 100
    test: int = 1000
    demo: bool = True
    robot: bool = False

    def __post_init__(self) -> None:
        if self.symbol not in SYMBOL_FEATURES:
            raise ValueError(
                f"no feature map for symbol {self.symbol!r}; known: {sorted(SYMBOL_FEATURES)}"
            )
        if self.strategy not in STRATEGIES:
            raise ValueError(f"unknown strategy {self.strategy!r}; expected one of {STRATEGIES}")
        for name in ("queries", "pool", "candidates", "reference", "test"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.demo and not has_oracle(self.symbol):
            raise ValueError(
                f"symbol {self.symbol!r} has no oracle, and demo mode needs one (for the "
                "initial example and the test rate); pass --no-demo to teach it from scratch"
            )

    @property
    def features(self) -> str:
        """The symbol's feature map name."""
        return SYMBOL_FEATURES[self.symbol]

    def header(self) -> SessionHeader:
        """The session-file header of these settings."""
        return SessionHeader(
            self.symbol,
            self.features,
            self.strategy,
            self.seed,
            self.pool,
            self.candidates,
            self.reference,
            self.test,
            self.demo,
            self.robot,
        )

    @classmethod
    def from_header(cls, header: SessionHeader, queries: int) -> TeachingConfig:
        """The settings a session file was made with (``queries`` is the new target)."""
        return cls(
            header.symbol,
            header.strategy,
            queries,
            header.seed,
            header.pool,
            header.candidates,
            header.reference,
            header.test,
            header.demo,
            header.robot,
        )


def open_session(
    path: str | os.PathLike[str], config: TeachingConfig, resume: bool
) -> tuple[TeachingConfig, SessionFile | None]:
    """Check a session file before any work: new and absent, or existing and for this symbol.

    Args:
        path: The session file.
        config: The settings asked for; on resume only ``symbol`` and ``queries`` are used,
            the rest comes from the file's header.
        resume: Continue an existing session.

    Returns:
        The settings to build the session from, and the file's contents when resuming.

    Raises:
        SessionError: For a new session whose file exists (never overwritten), a missing
            file to resume, or a file for another symbol or feature map.
    """
    p = Path(path)
    if not resume:
        if p.exists():
            raise SessionError(
                f"session file {p} exists; pass --resume to continue it, or choose another "
                "--session (a session file is never overwritten)"
            )
        return config, None
    if not p.exists():
        raise SessionError(f"--resume: no session file {p} to resume")
    found = read_session(p, config.symbol, config.features)  # warns of a corrupt last line
    return TeachingConfig.from_header(found.header, config.queries), found


TeachingSetup = LearningSetup
"""The bank, the symbol, the references and (in demo mode) the test set of a session
(:class:`~torchsym.symbols.data.LearningSetup`)."""


def prepare(config: TeachingConfig) -> LearningSetup:
    """Sample the bank (and the test set) as ``torchsym learn`` does, for the same seed.

    The setup is :func:`~torchsym.symbols.data.learning_setup`'s (the test set only in demo mode). With
    the robot, the references (``"global"``) are those ``torchsym learn --robot`` uses
    (:func:`~torchsym.active.robot.robot_references`), and the bank only serves the initial
    phase without demo mode.

    Args:
        config: The settings.

    Returns:
        The setup.
    """
    c = config
    setup = learning_setup(
        c.symbol, c.pool, c.test if c.demo else None, c.strategy, c.reference, c.seed
    )
    if c.robot and setup.reference is not None:
        setup.reference = robot_references(c.symbol, c.reference, c.seed)
    return setup


# ------------------------------------------------------------------------------ questions
def object_labels(scene: Scene) -> dict[str, str]:
    """Readable names of a scene's objects: kind and number, ``{"s1": "ball 1", ...}``.

    The number is the one the scene name ends with (``c2`` is ``cylinder 2``) where those
    are distinct within the kind; otherwise objects are numbered per kind in scene order.

    Example:
        >>> from scenegen.samplers import sample_scenes
        >>> scene = next(sample_scenes("on", 1, seed=0))
        >>> sorted(object_labels(scene).items())[:2]
        [('b1', 'box 1'), ('c1', 'cylinder 1')]
    """
    by_kind: dict[str, list[str]] = {}
    for o in scene.objects:
        by_kind.setdefault(o.kind, []).append(o.name)
    out = {}
    for kind, names in by_kind.items():
        numbers = [re.search(r"(\d+)$", n) for n in names]
        digits = [m.group(1).lstrip("0") or "0" for m in numbers if m is not None]
        ordinal = len(digits) < len(names) or len(set(digits)) < len(digits)
        for i, n in enumerate(names):
            out[n] = f"{kind} {i + 1 if ordinal else digits[i]}"
    return {o.name: out[o.name] for o in scene.objects}


def _readable_scene(scene: Scene) -> Scene:
    """The scene with its objects (and query) renamed to their readable names."""
    labels = object_labels(scene)
    objs = tuple(dataclasses.replace(o, name=labels[o.name]) for o in scene.objects)
    query = scene.query
    if query is not None:
        query = dataclasses.replace(query, args=tuple(labels[a] for a in query.args))
    return dataclasses.replace(scene, objects=objs, query=query)


@dataclasses.dataclass(frozen=True)
class Question:
    """The question on screen.

    Attributes:
        id: Identifies the question in answers (its number and bank index).
        number: 1-based number of the question in the session.
        phase: ``"initial"`` (looking for a first positive) or ``"query"``.
        index: Index of the situation in the bank.
        situation: The situation asked about.
        symbol: The symbol's name.
        belief: The model's probability that the symbol holds here (``None`` in the
            initial phase).
        gain: The acquisition value, how much the learner expects to learn (``None`` in the
            initial phase).
        asked: When it was first shown (Unix seconds).
        build: How the robot built ``situation`` (robot sessions; ``index`` is then the
            chosen re-arrangement among the question's candidates), else ``None``.
    """

    id: str
    number: int
    phase: str
    index: int
    situation: Situation
    symbol: str
    belief: float | None
    gain: float | None
    asked: float
    build: PendingBuild | None = None

    @property
    def names(self) -> tuple[str, ...]:
        """Readable names of the arguments, e.g. ``("ball 1", "box 1")``."""
        labels = object_labels(self.situation.scene)
        return tuple(labels[a] for a in self.situation.args)

    @property
    def text(self) -> str:
        """The question in words: ``"Is on(ball 1, box 1) true here?"``."""
        return f"Is {self.symbol}({', '.join(self.names)}) true here?"

    @property
    def build_text(self) -> str | None:
        """How the robot built the situation, in words (``None`` if it did not)."""
        b = self.build
        if b is None:
            return None
        return (
            f"the robot built this in {b.operations} operations ({b.failed_operations} "
            f"failed, {b.seconds:.1f} s); what it sensed is {b.feature_error:.3f} (feature "
            "distance) from what it planned"
        )


def describe_situation(situation: Situation) -> list[str]:
    """A text description of a situation, one line per object (for the terminal).

    Each line names the object (readable name and scene name), its position in cm, its size
    and its tilt; the situation's arguments are marked with ``*``.
    """
    labels = object_labels(situation.scene)
    lines = []
    for o in situation.scene.objects:
        x, y, z = (100.0 * float(v) for v in o.position)
        size = 200.0 * float(max(o.shape.half_extents()))
        tilt = o.tilt()
        mark = "*" if o.name in situation.args else " "
        color = f" {o.color}" if o.color else ""
        where = f"at x {x:+6.1f} y {y:+6.1f} z {z:5.1f} cm, size {size:4.1f} cm"
        lean = "" if tilt is None else f", tilted {math.degrees(tilt):4.1f} deg"
        lines.append(f"{mark} {labels[o.name]:<11} ({o.name}{color}) {where}{lean}")
    return lines


def render_question(question: Question, folder: str | os.PathLike[str]) -> list[Path]:
    """Draw a question's situation from the two :data:`VIEWS` into PNG files.

    The objects carry their readable names; the arguments are outlined and in bold.

    Args:
        question: The question.
        folder: Where to write (created if needed); files are ``q0003-front.png`` etc.

    Returns:
        The PNG paths, one per view.
    """
    from scenegen.render import render_scene

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    scene = _readable_scene(question.situation.scene)
    out = []
    for name, elev, azim in VIEWS:
        path = folder / f"q{question.number:04d}-{name}.png"
        if not path.exists():
            tmp = path.with_name(path.name + ".tmp")
            render_scene(
                scene,
                tmp,
                elev=elev,
                azim=azim,
                size=(5.2, 4.0),
                dpi=90,
                title=f"{question.text}  ({name})",
                highlight=question.names,
            )
            os.replace(tmp, path)  # never a half-written picture on a page
        out.append(path)
    return out


@dataclasses.dataclass(frozen=True)
class AnswerOutcome:
    """What :meth:`TeachingSession.answer` did.

    Attributes:
        counted: ``False`` for a repeat of the answer just recorded (counted once).
        record: The recorded answer.
        next: The next question, or ``None`` when the session is finished.
    """

    counted: bool
    record: AnswerRecord
    next: Question | None


class _HumanTeacher:
    """Placeholder teacher: a person answers through :meth:`TeachingSession.answer`."""

    def label(self, situation: Situation) -> bool:
        raise RuntimeError("a teaching session's answers come through TeachingSession.answer()")


class _SaidYes(_HumanTeacher):
    """The person's yes to the robot's start situation (asked once, by the constructor)."""

    def __init__(self) -> None:
        self.asked = False

    def label(self, situation: Situation) -> bool:
        if self.asked:
            return super().label(situation)
        self.asked = True
        return True


# ------------------------------------------------------------------------------ the session
class TeachingSession:
    """A learner, a person answering its questions, and the session file that keeps them.

    Args:
        setup: The bank, symbol and test set (:func:`prepare` of ``config``).
        config: The settings (those of the header when resuming).
        path: The session file.
        previous: The file's contents when resuming (:func:`open_session`); ``None`` starts a
            new session file (which must not exist).
        symbol_path: Where to save the symbol after every label (``None``: not saved).
        pictures: Folder for the question pictures (default: next to the session file,
            ``NAME.pictures``).
        clock: Time source (Unix seconds), for tests.
        robot: The robot of a robot session (default ``kinematics.Robot.default()``).
        builder: Builds a robot question: ``build(robot, scene, target_scene, noise=,
            rng=) -> BuildResult`` (default :func:`kinematics.execution.build`; tests pass a
            fake). Not called when resuming: recorded builds are replayed.

    Raises:
        SessionError: When resuming a file that does not replay (another seed, bank or
            version: the learner proposes a different situation), naming file and question.
        FileExistsError: For a new session whose file exists.
    """

    def __init__(
        self,
        setup: TeachingSetup,
        config: TeachingConfig,
        path: str | os.PathLike[str],
        previous: SessionFile | None = None,
        symbol_path: str | os.PathLike[str] | None = None,
        pictures: str | os.PathLike[str] | None = None,
        clock: Callable[[], float] = time.time,
        robot: Any = None,
        builder: Callable[..., Any] | None = None,
    ) -> None:
        self.setup, self.config, self.path = setup, config, Path(path)
        self.robot, self.builder = robot, builder
        self.symbol = setup.symbol
        self.symbol_path = None if symbol_path is None else Path(symbol_path)
        self.pictures_dir = (
            Path(pictures)
            if pictures is not None
            else self.path.with_name(self.path.name + ".pictures")
        )
        self.clock = clock
        self._lock = threading.RLock()
        self._picture_lock = threading.Lock()
        self.X_pool = self.symbol.features(setup.pool)  # N x d
        self.records: list[AnswerRecord] = []
        self.rates: list[tuple[int, float]] = []  # (labels given, test rate)
        self.finished_reason: str | None = None
        self.learner: ActiveLearner | RobotLearner | None = None
        self._order: list[int] = []
        self._order_pos = 0
        self._initial_no: list[int] = []
        self._initial_skip: list[int] = []
        if config.demo:
            from torchsym.active.teachers import OracleTeacher

            self.learner = self._learner(OracleTeacher(config.symbol), None)
            self._rate()
        else:
            g = torch.Generator().manual_seed(config.seed)
            self._order = torch.randperm(len(setup.pool), generator=g).tolist()
        self._current: Question | None = None
        if previous is not None:
            lines = previous.lines or tuple(r.question + 1 for r in previous.records)
            for rec, line in zip(previous.records, lines, strict=True):
                self._replay(rec, line)
        if previous is not None:
            self._writer = SessionWriter(self.path, resume=previous)
        else:
            self._writer = SessionWriter(self.path, header=config.header())
        self._advance()
        self._save_symbol()

    # ----------------------------------------------------------------- learner plumbing
    def _learner(self, teacher: Any, initial: int | None) -> ActiveLearner | RobotLearner:
        s = self.setup
        c = self.config
        if c.robot:
            start = None if initial is None else s.pool[initial].scene
            return RobotLearner(
                s.symbol,
                c.strategy,
                teacher,
                start,
                self.robot,
                min(c.candidates, ROBOT_CANDIDATES),
                s.reference,
                seed=c.seed,
                builder=self.builder,
            )
        return ActiveLearner(
            s.symbol, c.strategy, s.pool, teacher, s.reference, c.candidates, initial, c.seed
        )

    def _rate(self) -> None:
        if self.learner is None or self.setup.X_test is None or self.setup.y_test is None:
            return
        rate = float(classification_rate(self.learner.model, self.setup.X_test, self.setup.y_test))
        self.rates.append((len(self.learner.y), rate))

    @property
    def labels_given(self) -> int:
        """Yes/no answers in the query phase (the target is ``config.queries``)."""
        return sum(1 for r in self.records if r.phase == "query" and r.answer != "skip")

    @property
    def finished(self) -> bool:
        """Whether no more questions will be asked."""
        return self.finished_reason is not None

    def _propose(self, replay: PendingBuild | None = None) -> Question | None:
        """The next question (drawing candidates, and building: call once per question).

        Args:
            replay: A recorded robot build to replay instead of building
                (:meth:`RobotLearner.propose`).
        """
        number = len(self.records) + 1
        if self.labels_given >= self.config.queries:
            self.finished_reason = f"all {self.config.queries} questions answered"
            return None
        if self.learner is None:
            if self._order_pos < len(self._order):
                index = self._order[self._order_pos]
                return self._question(number, "initial", index, None, None)
            self.finished_reason = "no situation of the bank was said to be a yes"
            return None
        if isinstance(self.learner, RobotLearner):
            b = self.learner.propose(replay)
            return self._question(number, "query", b.index, b.belief, b.score, b)
        try:
            p: Proposal = self.learner.propose()
        except RuntimeError:
            self.finished_reason = "every situation of the bank has been asked about"
            return None
        return self._question(number, "query", p.index, p.belief, p.score)

    def _question(
        self,
        number: int,
        phase: str,
        index: int,
        belief: float | None,
        gain: float | None,
        build: PendingBuild | None = None,
    ) -> Question:
        return Question(
            f"q{number}-{index}",
            number,
            phase,
            index,
            self.setup.pool[index] if build is None else build.built,
            self.config.symbol,
            belief,
            gain,
            self.clock(),
            build,
        )

    def _apply(self, q: Question, answer: str) -> None:
        """Give an answer to the learner (the record is already on disk)."""
        if q.phase == "initial":
            self._order_pos += 1
            if answer == "no":
                self._initial_no.append(q.index)
            elif answer == "skip":
                self._initial_skip.append(q.index)
            elif self.config.robot:  # the yes is the scene on the table; no bank to skip from
                learner = self._learner(_SaidYes(), q.index)
                assert isinstance(learner, RobotLearner)
                for i in self._initial_no:
                    learner.add(self.setup.pool[i], False)
                self.learner = learner
                self._rate()
            else:
                active = self._learner(_HumanTeacher(), q.index)
                assert isinstance(active, ActiveLearner)
                for i in self._initial_skip:
                    active.skip(i)
                for i in self._initial_no:
                    active.tell(i, False)
                self.learner = active
                self._rate()
            return
        assert self.learner is not None
        if isinstance(self.learner, RobotLearner):
            assert q.build is not None
            if answer == "skip":
                self.learner.skip(q.build)  # the table is what was built all the same
            else:
                self.learner.tell(q.build, answer == "yes")
                self._rate()
            return
        if answer == "skip":
            self.learner.skip(q.index)
            return
        self.learner.tell(q.index, answer == "yes", _nan(q.gain), _nan(q.belief))
        self._rate()

    def _record(self, q: Question, answer: str, answered: float) -> AnswerRecord:
        b = q.build
        x = self.X_pool[q.index] if b is None else b.features
        build = None
        if b is not None:
            build = BuildRecord(
                b.planned.scene.to_dict(),
                b.sensed.scene.to_dict(),
                b.operations,
                b.failed_operations,
                b.seconds,
                b.feature_error,
                b.rng_state,
            )
        return AnswerRecord(
            q.number,
            q.phase,
            q.index,
            q.situation.scene.to_dict(),
            tuple(q.situation.args),
            tuple(float(v) for v in x.tolist()),
            answer,
            q.asked,
            answered,
            q.belief,
            q.gain,
            build,
        )

    def _recorded_build(self, rec: AnswerRecord, where: str) -> PendingBuild:
        """The robot build of a record, to replay."""
        from scenegen.scene import SceneFormatError

        b = rec.build
        if b is None:
            raise SessionError(
                f"{where}: a robot session's question has no 'build' (how the robot built it)"
            )
        try:
            planned, built, sensed = (
                Scene.from_dict(d) for d in (b.planned, rec.situation, b.sensed)
            )
        except SceneFormatError as e:
            raise SessionError(f"{where}: a recorded scene does not parse: {e}") from None
        args = tuple(rec.args)
        return PendingBuild(
            -1,
            rec.index,
            Situation(planned, args),
            Situation(built, args),
            Situation(sensed, args),
            torch.tensor(rec.features, dtype=torch.float64),
            _nan(rec.gain),
            _nan(rec.belief),
            b.feature_error,
            b.operations,
            b.failed_operations,
            b.seconds,
            b.rng_state,
        )

    def _replay(self, rec: AnswerRecord, line: int) -> None:
        where = f"{self.path}, line {line}, question {rec.question}"
        replay = None
        if isinstance(self.learner, RobotLearner) and rec.phase == "query":
            replay = self._recorded_build(rec, where)
        try:
            q = self._propose(replay)
        except ValueError as e:  # the robot learner chose another re-arrangement
            raise SessionError(
                f"{where}: {e}; the file was made with another seed or version and cannot be "
                "replayed"
            ) from None
        if q is None:
            raise SessionError(
                f"{where}: the session has more answers than this learner asks questions "
                f"({self.finished_reason}); pass a larger --queries"
            )
        if (q.index, q.phase) != (rec.index, rec.phase) or q.situation.args != rec.args:
            raise SessionError(
                f"{where}: the learner asks about situation {q.index} ({q.phase}) but the "
                f"session recorded {rec.index} ({rec.phase}): the file was made with another "
                "seed, bank or version and cannot be replayed"
            )
        x = torch.tensor(rec.features, dtype=self.X_pool.dtype)
        want = self.X_pool[q.index] if q.build is None else q.build.features
        if x.shape != want.shape or not torch.allclose(x, want, rtol=1e-9, atol=1e-9):
            what = "the bank's" if q.build is None else "the replayed build's sensed features"
            raise SessionError(
                f"{where}: the recorded features differ from {what} for situation "
                f"{rec.index}: the scenes were made differently (another version?)"
            )
        self._apply(q, rec.answer)
        self.records.append(rec)

    def _advance(self) -> None:
        self._current = self._propose()

    def _save_symbol(self) -> None:
        if self.symbol_path is not None and self.learner is not None:
            tmp = self.symbol_path.with_name(self.symbol_path.name + ".tmp")
            self.symbol.save(tmp)
            os.replace(tmp, self.symbol_path)  # an interrupted save keeps the previous one

    # ----------------------------------------------------------------- the public face
    def current_question(self) -> Question | None:
        """The question on screen, or ``None`` when the session is finished."""
        with self._lock:
            return self._current

    def answer(self, question_id: str, answer: str) -> AnswerOutcome:
        """Answer the question on screen.

        The answer is on disk (written, flushed, fsynced) before the learner moves on.

        Args:
            question_id: The :attr:`Question.id` the teacher saw.
            answer: ``"yes"``, ``"no"`` or ``"skip"``.

        Returns:
            What happened: counted, or a repeat of the last answer (counted once).

        Raises:
            ValueError: For an answer other than yes, no or skip.
            StaleQuestionError: For a question that is not on screen (already answered
                differently, or never asked).
        """
        if answer not in ANSWERS:
            raise ValueError(f"answer must be one of {ANSWERS}, got {answer!r}")
        with self._lock:
            q = self._current
            if q is None or q.id != question_id:
                last = self.records[-1] if self.records else None
                if (
                    last is not None
                    and f"q{last.question}-{last.index}" == question_id
                    and last.answer == answer
                ):
                    return AnswerOutcome(False, last, q)
                now = "the session is finished" if q is None else f"on screen: {q.id}"
                raise StaleQuestionError(
                    f"question {question_id} is not the one on screen ({now}); not counted"
                )
            rec = self._record(q, answer, self.clock())
            self._writer.append(rec)  # durable before anything else happens
            self.records.append(rec)
            self._apply(q, answer)
            if answer != "skip":
                self._save_symbol()
            self._current = None  # answered: never counted twice, whatever happens next
            try:
                self._advance()
            except Exception as e:  # the robot's build: the answer is safe, resume retries
                if not self.config.robot:
                    raise
                logger.exception("the robot could not build the next situation")
                self.finished_reason = (
                    f"the robot could not build the next situation ({type(e).__name__}: {e}); "
                    "every answer is saved: resume with --resume to try again"
                )
            logger.info("question %d (%s): %s", rec.question, q.text, answer)
            return AnswerOutcome(True, rec, self._current)

    def pictures(self, question: Question) -> list[Path]:
        """The question's pictures from the two :data:`VIEWS` (rendered once)."""
        with self._picture_lock:
            return render_question(question, self.pictures_dir)

    def summary(self) -> dict[str, Any]:
        """Counts, the last test rate and the files, as a JSON-able dict."""
        with self._lock:
            counts = {a: sum(1 for r in self.records if r.answer == a) for a in ANSWERS}
            return {
                "symbol": self.config.symbol,
                "questions": len(self.records),
                "answers": counts,
                "labels": self.labels_given,
                "target": self.config.queries,
                "test_rate": self.rates[-1][1] if self.rates else None,
                "robot": self.config.robot,
                "finished": self.finished_reason,
                "session_file": os.fspath(self.path),
                "symbol_file": None if self.symbol_path is None else os.fspath(self.symbol_path),
            }

    def close(self) -> None:
        """Close the session file (every answer is already on disk)."""
        self._writer.close()


def _nan(v: float | None) -> float:
    return float("nan") if v is None else v
