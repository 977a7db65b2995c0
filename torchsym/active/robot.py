"""Experiment 2: the robot builds every queried situation and the teacher labels what was built.

Paper, section 3.2: the features the criterion chose come from a simulated situation, but the
robot can only approximate it on the table (placement noise, failed grasps, objects settling),
and it perceives the result with sensing noise. So the labelled sample differs from the
generated one: the teacher labels the *built* scene (the true geometry) and the learner adds
the *sensed* features with that label.

Each query of :class:`RobotLearner`: sample fresh candidate re-arrangements of the objects that
are on the table (the symbol's sampler with ``objects=``), score them with the strategy, let the
robot build the best one (:func:`kinematics.execution.build`), ask the teacher about the built
scene, add the sensed features, refit. The built scene is where the next query starts.

For a teacher who answers in their own time (a person, :mod:`torchsym.teach.session`),
:meth:`~RobotLearner.propose` chooses and builds the next situation (a :class:`PendingBuild`)
and :meth:`~RobotLearner.tell` (or :meth:`~RobotLearner.skip`) takes the answer: ``step()`` is
exactly ``propose``, ``teacher.label(built)``, ``tell``. A build can be replayed without the
robot (``propose(replay=...)``, for resuming a session): the candidates are drawn and scored
again, and the built and sensed scenes and the random generator's state after the build are
taken from the record.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor

from scenegen.samplers import sample_scenes
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball
from scenegen.transforms import quat_to_matrix
from torchsym.acquisition.entropy import AcquisitionFunction
from torchsym.symbols.features import Situation, situations
from torchsym.active.learner import STRATEGIES, make_acquisition
from torchsym.symbols.symbol import Symbol
from torchsym.active.teachers import Teacher

__all__ = [
    "REFERENCE_SEED_OFFSET",
    "BuiltQuery",
    "PendingBuild",
    "RobotLearner",
    "robot_references",
]

logger = logging.getLogger(__name__)

Builder = Callable[..., Any]

REFERENCE_SEED_OFFSET = 7_000_001

FACE_DRAWS = 12
"""With ``keep_faces``: draws per wanted candidate at most."""

FLAT_COSINE = math.cos(math.radians(5.0))
"""An object rests flat on a face when that face's axis is within 5 degrees of vertical."""
"""Default references are sampled with ``seed + REFERENCE_SEED_OFFSET``."""


def robot_references(symbol: str, n: int = 100, seed: int = 0) -> list[Situation]:
    """The default reference situations of a :class:`RobotLearner` (``"global"``).

    Args:
        symbol: The symbol's name.
        n: How many.
        seed: The learner's seed (sampled with ``seed + REFERENCE_SEED_OFFSET``).

    Returns:
        ``n`` situations from the symbol's sampler.
    """
    return situations(sample_scenes(symbol, n, seed=seed + REFERENCE_SEED_OFFSET))


@dataclasses.dataclass(frozen=True)
class PendingBuild:
    """A situation the robot chose and built, not answered yet (:meth:`RobotLearner.propose`).

    Attributes:
        number: 0-based number of the build (it seeds the candidate draw).
        index: Index of the chosen re-arrangement among the build's fresh candidates.
        planned: The situation the criterion chose (simulated).
        built: What the robot built; the teacher is asked about it.
        sensed: What the robot perceived of it.
        features: The features of ``sensed`` (learned from), ``d``.
        score: The acquisition value of ``planned``.
        belief: The model's probability for ``sensed`` before the answer.
        feature_error: Euclidean distance between the planned and the sensed features.
        operations: Pick-and-place operations the build took.
        failed_operations: Operations that failed (planning or grasp).
        seconds: Time of the build (planning and simulated execution).
        rng_state: The noise generator's state after the build
            (``numpy.random.Generator.bit_generator.state``), to replay it.
    """

    number: int
    index: int
    planned: Situation
    built: Situation
    sensed: Situation
    features: Tensor
    score: float
    belief: float
    feature_error: float
    operations: int
    failed_operations: int
    seconds: float
    rng_state: dict[str, Any]


@dataclasses.dataclass(frozen=True)
class BuiltQuery:
    """One query the robot built and the teacher answered.

    Attributes:
        planned: The situation the criterion chose (simulated).
        built: What the robot built (the true geometry after noise and settling).
        sensed: What the robot perceived of it; its features are the ones learned from.
        label: The teacher's answer about ``built``.
        score: The acquisition value of ``planned``.
        belief: The model's probability for ``sensed`` before the answer.
        feature_error: Euclidean distance between the planned and the sensed features
            (standardised units).
        operations: Pick-and-place operations the build took.
        failed_operations: Operations that failed (planning or grasp).
        seconds: Time of the build (planning and simulated execution).
    """

    planned: Situation
    built: Situation
    sensed: Situation
    label: bool
    score: float
    belief: float
    feature_error: float
    operations: int
    failed_operations: int
    seconds: float


class RobotLearner:
    """Learn one symbol by having the robot build each query (experiment 2).

    Args:
        symbol: The symbol (its classifier is refitted after every answer).
        strategy: ``"random"``, ``"local"`` or ``"global"``.
        teacher: Answers queries about built situations.
        start: The scene on the table at the start, with a ``query`` naming a situation where
            the symbol holds; default: the first such scene from the symbol's sampler.
        robot: The robot (default ``kinematics.Robot.default()``).
        candidates: Fresh candidate re-arrangements per query.
        reference: Reference situations for ``"global"`` (default: :func:`robot_references`,
            100 from the sampler; not used by the other strategies).
        noise: The execution and perception noise (default ``kinematics.execution``'s).
        seed: Seed of the candidate draws, the references and the noise.
        builder: ``build(robot, scene, target_scene, noise=, rng=) -> BuildResult``
            (default :func:`kinematics.execution.build`).
        keep_faces: Offer only re-arrangements that one pick-and-place per object can build:
            every object (but balls) rests flat on the same face as now, turned about the
            vertical only. Turning a box or cylinder onto another face needs a regrasp, which
            the planner does not do, so without this most builds of ``on`` queries fail (a
            16-32 degree placement rotation error) and the teacher labels what was left; with
            it builds succeed, but the learner never sees objects on other faces (in
            experiment 2, ``on`` then ended at 0.85-0.87 instead of 0.88-0.94: see
            docs/kinematics.md). Candidates are drawn until ``candidates`` pass (at most
            ``FACE_DRAWS`` times as many draws), else the draws are used as they are.

    Raises:
        ValueError: For an unknown strategy, ``candidates < 1`` or a start scene without a
            query, or where the teacher says the symbol does not hold.
    """

    def __init__(
        self,
        symbol: Symbol,
        strategy: str,
        teacher: Teacher,
        start: Scene | None = None,
        robot: Any = None,
        candidates: int = 50,
        reference: Sequence[Situation] | None = None,
        noise: Any = None,
        seed: int = 0,
        builder: Builder | None = None,
        keep_faces: bool = False,
    ) -> None:
        self.keep_faces = keep_faces
        if strategy not in STRATEGIES:
            raise ValueError(f"unknown strategy {strategy!r}; expected one of {STRATEGIES}")
        if candidates < 1:
            raise ValueError(f"candidates must be >= 1, got {candidates}")
        if robot is None or builder is None:
            from kinematics import Robot
            from kinematics.execution import build

            robot = Robot.default() if robot is None else robot
            builder = build if builder is None else builder
        self.symbol, self.strategy, self.teacher = symbol, strategy, teacher
        self.robot, self.builder, self.noise = robot, builder, noise
        self.candidates, self.seed = candidates, seed
        self.rng = np.random.default_rng(seed)
        self.generator = torch.Generator().manual_seed(seed)
        if start is None:
            start = self._positive_start()
        if start.query is None:
            raise ValueError("RobotLearner: the start scene has no query (the situation)")
        first = Situation(start, tuple(start.query.args))
        if not teacher.label(first):
            raise ValueError(
                f"RobotLearner: {symbol.name}{first.args} does not hold in the start scene; "
                "the robot starts from a situation where it holds"
            )
        self.X_ref: Tensor | None = None
        if strategy == "global":
            if reference is None:
                reference = robot_references(symbol.name, 100, seed)
            self.X_ref = symbol.features(list(reference))
        self.scene = start
        self.history: list[BuiltQuery] = []
        self.builds = 0  # propose() calls so far (each seeds its candidate draw)
        self._pending: PendingBuild | None = None
        self._X: list[Tensor] = [symbol.features([first])[0]]
        self._y: list[float] = [1.0]
        self.symbol.classifier.fit(self.X, self.y)

    def _positive_start(self) -> Scene:
        for scene in sample_scenes(self.symbol.name, 200, seed=self.seed + 5_000_011):
            if self.teacher.label(Situation(scene, tuple(scene.query.args))):  # type: ignore[union-attr]
                return scene
        raise ValueError(f"RobotLearner: no scene among 200 where {self.symbol.name} holds")

    @property
    def X(self) -> Tensor:  # noqa: N802 - the shape glossary's X
        """Labelled (sensed) features so far, ``n x d``."""
        return torch.stack(self._X)

    @property
    def y(self) -> Tensor:
        """Labels so far, ``n``."""
        return torch.tensor(self._y, dtype=self.X.dtype)

    @property
    def model(self) -> Any:
        """The current classifier (the symbol's)."""
        return self.symbol.classifier

    def acquisition(self) -> AcquisitionFunction:
        """The acquisition function of the strategy on the current model."""
        return make_acquisition(self.strategy, self.symbol.classifier, self.X_ref, self.generator)

    def add(self, situation: Situation, label: bool) -> None:
        """Add a labelled situation the robot did not build (e.g. shown from a bank) and refit.

        Its features are learned as they are (no sensing noise); the table does not change.
        """
        self._X.append(self.symbol.features([situation])[0])
        self._y.append(1.0 if label else 0.0)
        self.symbol.classifier.fit(self.X, self.y)

    @property
    def pending(self) -> PendingBuild | None:
        """The build proposed and not answered yet, if any."""
        return self._pending

    def _candidates(self) -> list[Scene]:
        """Fresh re-arrangements of the objects on the table (see ``keep_faces``)."""
        name, n, objects = self.symbol.name, self.candidates, self.scene.objects
        seed = self.seed * 100_003 + self.builds + 1
        if not self.keep_faces:
            return list(sample_scenes(name, n, seed=seed, objects=objects))
        now = {o.name: _resting_face(o) for o in objects}
        kept: list[Scene] = []
        draws: list[Scene] = []
        # the draws are a seeded stream: stopping early gives the same first scenes
        for scene in sample_scenes(name, FACE_DRAWS * n, seed=seed, objects=objects):
            draws.append(scene)
            if all(_resting_face(o) in (now[o.name], None) for o in scene.objects):
                kept.append(scene)
                if len(kept) == n:
                    break
        if not kept:
            logger.info("no candidate keeps the resting faces; using the first %d draws", n)
            return draws[:n]
        return kept

    def propose(self, replay: PendingBuild | None = None) -> PendingBuild:
        """Choose a re-arrangement of the objects on the table and build it; nothing is learned.

        Fresh candidates are drawn (seeded by :attr:`builds`), scored by the strategy, and the
        robot builds the best. Answer with :meth:`tell` or :meth:`skip` before the next
        ``propose``.

        Args:
            replay: Replay a build made before (by this learner's twin, e.g. before a session
                was interrupted) instead of calling the robot: the candidates are drawn and
                scored again and must choose ``replay.planned``; then the built and sensed
                scenes, the build's figures and the noise generator's state after the build
                are taken from ``replay``. The planner's own randomness is seeded per call, so
                nothing else of the learner depends on the skipped build.

        Returns:
            The build (its ``built`` situation is the one to ask about).

        Raises:
            RuntimeError: If a proposed build has not been answered yet.
            ValueError: If ``replay`` is not the re-arrangement this learner chooses.
        """
        if self._pending is not None:
            raise RuntimeError(
                "RobotLearner.propose(): the last build has not been answered (tell or skip)"
            )
        q = self.builds
        cands = self._candidates()
        pool = situations(cands)
        X = self.symbol.features(pool)
        scores = self.acquisition()(X)
        best = int(torch.argmax(scores))
        planned = pool[best]
        if replay is None:
            t = time.perf_counter()
            result = self.builder(
                self.robot, self.scene, planned.scene, noise=self.noise, rng=self.rng
            )
            seconds = time.perf_counter() - t
            built = Situation(_with_query(result.built, planned.scene), planned.args)
            sensed = Situation(_with_query(result.sensed, planned.scene), planned.args)
            operations, failed = len(result.operations), int(result.failed_operations)
        else:
            if (
                best != replay.index
                or planned.args != replay.planned.args
                or planned.scene.to_dict() != replay.planned.scene.to_dict()
            ):
                raise ValueError(
                    f"RobotLearner.propose(): build {q + 1} chooses candidate {best} "
                    f"{self.symbol.name}{planned.args}, but the replayed build chose "
                    f"{replay.index} {self.symbol.name}{replay.planned.args} (another seed, "
                    "table or version)"
                )
            self.rng.bit_generator.state = replay.rng_state
            built, sensed, seconds = replay.built, replay.sensed, replay.seconds
            operations, failed = replay.operations, replay.failed_operations
        x = self.symbol.features([sensed])[0]
        belief = float(self.symbol.classifier.predict_proba(x[None])[0])
        self.builds += 1
        self._pending = PendingBuild(
            q,
            best,
            planned,
            built,
            sensed,
            x,
            float(scores[best]),
            belief,
            float(torch.linalg.vector_norm(X[best] - x)),
            operations,
            failed,
            seconds,
            _copy_state(self.rng.bit_generator.state),
        )
        return self._pending

    def _take(self, pending: PendingBuild) -> None:
        if pending is not self._pending:
            raise ValueError("RobotLearner: this build is not the one proposed last")
        self._pending = None
        self.scene = pending.built.scene  # the robot really moved the objects

    def tell(self, pending: PendingBuild, label: bool) -> BuiltQuery:
        """Add the answer about a proposed build: its sensed features with ``label``; refit.

        The built scene becomes the table (where the next build starts).

        Args:
            pending: The build of the last :meth:`propose`.
            label: The teacher's answer about ``pending.built``.

        Raises:
            ValueError: If ``pending`` is not the build proposed last (or was answered).
        """
        self._take(pending)
        label = bool(label)
        self._X.append(pending.features)
        self._y.append(1.0 if label else 0.0)
        self.symbol.classifier.fit(self.X, self.y)
        rec = BuiltQuery(
            pending.planned,
            pending.built,
            pending.sensed,
            label,
            pending.score,
            pending.belief,
            pending.feature_error,
            pending.operations,
            pending.failed_operations,
            pending.seconds,
        )
        self.history.append(rec)
        logger.info(
            "query %d: %s%s built with %d operations (%d failed) -> %s",
            len(self.history),
            self.symbol.name,
            pending.planned.args,
            rec.operations,
            rec.failed_operations,
            label,
        )
        return rec

    def skip(self, pending: PendingBuild) -> None:
        """The teacher passed on a proposed build: nothing is learned from it.

        The table is still what was built (the robot really moved the objects), so the next
        build starts from ``pending.built``; its candidates are a fresh draw.

        Raises:
            ValueError: If ``pending`` is not the build proposed last (or was answered).
        """
        self._take(pending)

    def step(self) -> BuiltQuery:
        """Choose a re-arrangement, build it, ask about what was built, refit.

        Exactly :meth:`propose`, ``teacher.label(built)``, :meth:`tell`.
        """
        p = self.propose()
        return self.tell(p, bool(self.teacher.label(p.built)))

    def run(self, queries: int) -> list[BuiltQuery]:
        """Build and ask ``queries`` questions; returns their records."""
        return [self.step() for _ in range(queries)]


def _copy_state(state: dict[str, Any]) -> dict[str, Any]:
    """A deep copy of a bit generator's state (nested dicts of numbers)."""
    return {k: _copy_state(v) if isinstance(v, dict) else v for k, v in state.items()}


def _resting_face(obj: SceneObject) -> int | None:
    """The local axis that points up (0, 1, 2), ``-1`` if tilted, ``None`` for a ball."""
    if isinstance(obj.shape, Ball):
        return None
    up = np.abs(quat_to_matrix(obj.quaternion)[2, :])
    axis = int(np.argmax(up))
    return axis if up[axis] > FLAT_COSINE else -1


def _with_query(scene: Scene, like: Scene) -> Scene:
    """``scene`` carrying the query of ``like`` (the built scene is about the same atom)."""
    return dataclasses.replace(scene, query=like.query)
