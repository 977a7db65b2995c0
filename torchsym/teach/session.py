"""A person teaches a symbol: the teaching session, independent of how questions are shown.

The paper (sec. 1, 4.3) has a human teacher answer the robot's questions: "is the symbol true
in this situation?". :class:`TeachingSession` drives one :class:`~torchsym.active.Learner`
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

With the robot (``robot=True``, a :class:`~torchsym.active.RobotSource`), each question is
a scene the robot *built*: it samples re-arrangements of the objects on the table, scores them,
builds the best (planning and noisy execution, :func:`kinematics.build.build`), and asks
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
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from scenegen.errors import SceneFormatError
from scenegen.scene import Scene
from torchsym.acquisition import Strategy, check_strategy
from torchsym.active import (
    Build,
    Learner,
    LearningSetup,
    Offer,
    OracleTeacher,
    Proposal,
    RobotSource,
    SituationBank,
    classification_rate,
    first_positive,
    learning_setup,
    robot_references,
)
from torchsym.active.robot import ROBOT_CANDIDATES, Builder, ReplayMismatchError
from torchsym.errors import InputDataError, PoolExhaustedError, TorchsymError
from torchsym.symbols.features import Situation
from torchsym.symbols.registry import SYMBOLS, symbol_spec
from torchsym.teach.questions import Question, render_question
from torchsym.teach.records import (
    ANSWERS,
    Answer,
    AnswerRecord,
    BuildRecord,
    Phase,
    SessionError,
    SessionFile,
    SessionHeader,
    SessionWriter,
    read_session,
)

if TYPE_CHECKING:
    from kinematics import Robot

__all__ = [
    "GAIN_MEANING",
    "AnswerOutcome",
    "StaleQuestionError",
    "TeachingConfig",
    "TeachingSession",
    "has_oracle",
    "open_session",
    "prepare",
]

logger = logging.getLogger(__name__)

GAIN_MEANING = {
    "global": "expected reduction of the integrated entropy (eq. 2-3)",
    "local": "predictive entropy (eq. 4)",
    "random": "a random score (the baseline strategy)",
}
"""What a question's ``gain`` is, per strategy."""


class StaleQuestionError(TorchsymError, ValueError):
    """An answer for a question that is not the one on screen."""


def has_oracle(symbol: str) -> bool:
    """Whether the simulated teacher (a geometric oracle) knows the symbol."""
    spec = SYMBOLS.get(symbol)
    return spec is not None and spec.has_oracle


# ------------------------------------------------------------------------------ settings
@dataclasses.dataclass(frozen=True, kw_only=True)
class TeachingConfig:
    """What a teaching session is built from.

    Attributes:
        symbol: The symbol to teach (registered in :data:`~torchsym.symbols.SYMBOLS`).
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
    strategy: Strategy = "global"
    queries: int = 20
    seed: int = 0
    pool: int = 500
    candidates: int = 100
    reference: int = 100
    test: int = 1000
    demo: bool = True
    robot: bool = False

    def __post_init__(self) -> None:
        symbol_spec(self.symbol)
        check_strategy(self.strategy)
        for name in ("queries", "pool", "candidates", "reference", "test"):
            if getattr(self, name) < 1:
                raise InputDataError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.demo and not has_oracle(self.symbol):
            raise InputDataError(
                f"symbol {self.symbol!r} has no oracle, and demo mode needs one (for the "
                "initial example and the test rate); pass --no-demo to teach it from scratch"
            )

    @property
    def features(self) -> str:
        """The symbol's feature map name."""
        return symbol_spec(self.symbol).features

    def header(self) -> SessionHeader:
        """The session-file header of these settings."""
        return SessionHeader(
            symbol=self.symbol,
            features=self.features,
            strategy=self.strategy,
            seed=self.seed,
            pool=self.pool,
            candidates=self.candidates,
            reference=self.reference,
            test=self.test,
            demo=self.demo,
            robot=self.robot,
        )

    @classmethod
    def from_header(cls, header: SessionHeader, queries: int) -> TeachingConfig:
        """The settings a session file was made with (``queries`` is the new target)."""
        return cls(
            symbol=header.symbol,
            strategy=check_strategy(header.strategy),
            queries=queries,
            seed=header.seed,
            pool=header.pool,
            candidates=header.candidates,
            reference=header.reference,
            test=header.test,
            demo=header.demo,
            robot=header.robot,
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


def prepare(config: TeachingConfig) -> LearningSetup:
    """Sample the bank (and the test set) as ``torchsym learn`` does, for the same seed.

    The setup is :func:`~torchsym.active.learning_setup`'s (the test set only in demo mode).
    With the robot, the references (``"global"``) are those ``torchsym learn --robot`` uses
    (:func:`~torchsym.active.robot_references`), and the bank only serves the initial phase
    without demo mode.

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
        setup = dataclasses.replace(
            setup, reference=robot_references(c.symbol, c.reference, c.seed)
        )
    return setup


@dataclasses.dataclass(frozen=True, kw_only=True)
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
            rng=) -> BuildResult`` (default :func:`kinematics.build.build`; tests pass a
            fake). Not called when resuming: recorded builds are replayed.

    Raises:
        SessionError: When resuming a file that does not replay (another seed, bank or
            version: the learner proposes a different situation), naming file and question.
        FileExistsError: For a new session whose file exists.
    """

    def __init__(
        self,
        setup: LearningSetup,
        config: TeachingConfig,
        path: str | os.PathLike[str],
        previous: SessionFile | None = None,
        symbol_path: str | os.PathLike[str] | None = None,
        pictures: str | os.PathLike[str] | None = None,
        clock: Callable[[], float] = time.time,
        robot: Robot | None = None,
        builder: Builder | None = None,
    ) -> None:
        self.setup, self.config, self.path = setup, config, Path(path)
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
        self._robot, self._builder = robot, builder
        self._start()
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

    def _start(self) -> None:
        """A new learner over a new source, before any answer (again for :meth:`undo`)."""
        setup, c = self.setup, self.config
        self.records: list[AnswerRecord] = []
        self.rates: list[tuple[int, float]] = []  # (labels given, test rate)
        self.finished_reason: str | None = None
        # the one choice between the bank and the robot: the candidate source
        self.robot_source: RobotSource | None = None
        if c.robot:
            self.robot_source = RobotSource(
                c.symbol,
                self.symbol.features,
                robot=self._robot,
                candidates=min(c.candidates, ROBOT_CANDIDATES),
                reference=setup.reference,
                seed=c.seed,
                builder=self._builder,
            )
            source: RobotSource | SituationBank = self.robot_source
            robot_offer = self.robot_source.offer
            self._shown: Callable[[int], Offer] = lambda i: robot_offer(setup.pool[i])
        else:
            bank = SituationBank(
                self.symbol.features(setup.pool), setup.pool, candidates=c.candidates
            )
            source, self._shown = bank, bank.offer
        reference = None if c.robot else setup.reference  # the robot's are its source's
        self.learner = Learner(self.symbol, c.strategy, source, seed=c.seed, reference=reference)
        # without demo mode the session shows bank situations in a seeded order until a yes
        self._order: list[int] = []
        self._order_pos = 0
        self._initial_no: list[int] = []
        self._initial_skip: list[int] = []
        self._started = False
        if c.demo:
            first_positive(self.learner, OracleTeacher(c.symbol))
            self._started = True
            self._rate()
        else:
            g = torch.Generator().manual_seed(c.seed)
            self._order = torch.randperm(len(setup.pool), generator=g).tolist()
        self._current: Question | None = None

    # ----------------------------------------------------------------- learner plumbing
    def _rate(self) -> None:
        if not self.learner.labels or self.setup.X_test is None or self.setup.y_test is None:
            return
        rate = float(classification_rate(self.learner.model, self.setup.X_test, self.setup.y_test))
        self.rates.append((self.learner.labels, rate))

    @property
    def labels_given(self) -> int:
        """Yes/no answers in the query phase (the target is ``config.queries``)."""
        return sum(1 for r in self.records if r.phase == "query" and r.answer != "skip")

    @property
    def finished(self) -> bool:
        """Whether no more questions will be asked."""
        return self.finished_reason is not None

    def _propose(self) -> Question | None:
        """The next question (drawing candidates, and building: call once per question)."""
        number = len(self.records) + 1
        if self.labels_given >= self.config.queries:
            self.finished_reason = f"all {self.config.queries} questions answered"
            return None
        if not self._started:
            if self._order_pos < len(self._order):
                index = self._order[self._order_pos]
                return self._question(number, "initial", self._shown(index), index)
            self.finished_reason = "no situation of the bank was said to be a yes"
            return None
        try:
            p = self.learner.ask()
        except PoolExhaustedError:
            self.finished_reason = "every situation of the bank has been asked about"
            return None
        return self._question(
            number, "query", p.offer, int(p.index), float(p.belief), float(p.score), p
        )

    def _question(
        self,
        number: int,
        phase: Phase,
        offer: Offer,
        index: int,
        belief: float | None = None,
        gain: float | None = None,
        proposal: Proposal | None = None,
    ) -> Question:
        if offer.situation is None:
            raise TorchsymError("a teaching session's source must give situations")
        return Question(
            id=f"q{number}-{index}",
            number=number,
            phase=phase,
            index=index,
            situation=offer.situation,
            symbol=self.config.symbol,
            belief=belief,
            gain=gain,
            asked=self.clock(),
            offer=offer,
            proposal=proposal,
        )

    def _apply(self, q: Question, answer: Answer) -> None:
        """Give an answer to the learner (the record is already on disk)."""
        learner = self.learner
        if q.phase == "initial":
            self._order_pos += 1
            if answer == "no":
                self._initial_no.append(q.index)
            elif answer == "skip":
                self._initial_skip.append(q.index)
            else:  # the first yes; then what was said before it, in order
                learner.tell(learner.show(q.offer), True)
                for i in self._initial_skip:  # a bank takes them out; the robot's table stays
                    learner.skip(learner.show(self._shown(i)))
                for i in self._initial_no:
                    learner.tell(learner.show(self._shown(i)), False)
                self._started = True
                self._rate()
            return
        if q.proposal is None:
            raise TorchsymError(f"question {q.id} has no proposal")
        if answer == "skip":
            learner.skip(q.proposal)  # a robot's table is what was built all the same
            return
        learner.tell(q.proposal, answer == "yes")
        self._rate()

    def _record(self, q: Question, answer: Answer, answered: float) -> AnswerRecord:
        b = q.build
        build = None
        if b is not None:
            build = BuildRecord(
                planned=b.planned.scene.to_dict(),
                sensed=b.sensed.scene.to_dict(),
                operations=b.operations,
                failed_operations=b.failed_operations,
                seconds=b.seconds,
                feature_error=b.feature_error,
                rng_state=b.rng_state,
            )
        return AnswerRecord(
            question=q.number,
            phase=q.phase,
            index=q.index,
            situation=q.situation.scene.to_dict(),
            args=tuple(q.situation.args),
            features=tuple(float(v) for v in q.offer.features.tolist()),
            answer=answer,
            asked=q.asked,
            answered=answered,
            belief=q.belief,
            gain=q.gain,
            build=build,
        )

    def _recorded_build(self, rec: AnswerRecord, where: str) -> Build:
        """The robot build of a record, to replay."""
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
        return Build(
            planned=Situation(planned, args),
            built=Situation(built, args),
            sensed=Situation(sensed, args),
            feature_error=b.feature_error,
            operations=b.operations,
            failed_operations=b.failed_operations,
            seconds=b.seconds,
            rng_state=b.rng_state,
        )

    def _replay(self, rec: AnswerRecord, line: int) -> None:
        where = f"{self.path}, line {line}, question {rec.question}"
        if self.robot_source is not None and self._started and rec.phase == "query":
            self.robot_source.replay(self._recorded_build(rec, where), rec.index)
        try:
            q = self._propose()
        except ReplayMismatchError as e:  # the robot chose another re-arrangement
            raise SessionError(f"{where}: {e}: the file cannot be replayed") from None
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
        want = q.offer.features
        x = torch.tensor(rec.features, dtype=want.dtype)
        if x.shape != want.shape or not bool(torch.isclose(x, want, rtol=1e-9, atol=1e-9).all()):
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
            raise InputDataError(f"answer must be one of {ANSWERS}, got {answer!r}")
        with self._lock:
            q = self._current
            if q is None or q.id != question_id:
                last = self.records[-1] if self.records else None
                if (
                    last is not None
                    and f"q{last.question}-{last.index}" == question_id
                    and last.answer == answer
                ):
                    return AnswerOutcome(counted=False, record=last, next=q)
                now = "the session is finished" if q is None else f"on screen: {q.id}"
                raise StaleQuestionError(
                    f"question {question_id} is not the one on screen ({now}); not counted"
                )
            rec = self._record(q, answer, self.clock())
            self._writer.append(rec)  # durable before anything else happens
            self.records.append(rec)
            self._current = None  # answered: never counted twice, whatever happens next
            try:
                self._apply(q, answer)
                if answer != "skip":
                    self._save_symbol()
                self._advance()
            except Exception as e:  # e.g. the robot's build: the answer is safe, resume retries
                logger.exception("the session could not go on after question %d", rec.question)
                what = "build" if self.config.robot else "choose"
                self.finished_reason = (
                    f"the learner could not take the answer or {what} the next situation "
                    f"({type(e).__name__}: {e}); every answer is saved: resume with --resume "
                    "to try again"
                )
            logger.info("question %d (%s): %s", rec.question, q.text, answer)
            return AnswerOutcome(counted=True, record=rec, next=self._current)

    def undo(self, question_id: str | None = None) -> Question | None:
        """Take back the last answer; its question is asked again.

        An undo line is appended to the session file first (never an edit in place); then
        the learner is rebuilt from the answers still standing, so it is as if the answer
        had never been given (a robot session keeps the scene it built for the question).

        Args:
            question_id: The :attr:`Question.id` of the answer to take back; ``None``: the
                last, whatever it is. A page sends it, so that two clicks take back one.

        Returns:
            The question on screen now (the one taken back).

        Raises:
            StaleQuestionError: With no answer to take back, or when ``question_id`` is not
                the last one answered.
        """
        with self._lock:
            if not self.records:
                raise StaleQuestionError("there is no answer to take back")
            last = self.records[-1]
            last_id = f"q{last.question}-{last.index}"
            if question_id is not None and question_id != last_id:
                raise StaleQuestionError(
                    f"question {question_id} is not the last one answered ({last_id}); "
                    "nothing taken back"
                )
            self._writer.append_undo(last.question, self.clock())  # durable first
            keep = self.records[:-1]
            # an unfitted classifier: no warm start from the answer taken back
            self.symbol = dataclasses.replace(
                self.symbol, classifier=self.symbol.classifier.clone_unfitted()
            )
            self._start()
            for line, rec in enumerate(keep, start=2):  # as a file without undo lines
                self._replay(rec, line)
            if self.robot_source is not None and self._started and last.phase == "query":
                where = f"{self.path}, undo of question {last.question}"
                self.robot_source.replay(self._recorded_build(last, where), last.index)
            self._advance()
            self._save_symbol()
            logger.info("question %d (%s) taken back", last.question, last.answer)
            return self._current

    def estimated_rate(self) -> float | None:
        """The learner's estimate of its own test rate (``None`` before its first label)."""
        return float(self.learner.estimated_rate()) if self.learner.labels else None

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

    def __enter__(self) -> TeachingSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
