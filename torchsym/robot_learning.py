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
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor

from scenegen.samplers import sample_scenes
from scenegen.scene import Scene
from torchsym.acquisition import AcquisitionFunction
from torchsym.features import Situation, situations
from torchsym.learning import STRATEGIES, make_acquisition
from torchsym.symbols import Symbol
from torchsym.teachers import Teacher

__all__ = ["BuiltQuery", "RobotLearner"]

logger = logging.getLogger(__name__)

Builder = Callable[..., Any]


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
        reference: Reference situations for ``"global"`` (default: 100 from the sampler;
            not used by the other strategies).
        noise: The execution and perception noise (default ``kinematics.execution``'s).
        seed: Seed of the candidate draws, the references and the noise.
        builder: ``build(robot, scene, target_scene, noise=, rng=) -> BuildResult``
            (default :func:`kinematics.execution.build`).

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
    ) -> None:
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
                reference = situations(sample_scenes(symbol.name, 100, seed=seed + 7_000_001))
            self.X_ref = symbol.features(list(reference))
        self.scene = start
        self.history: list[BuiltQuery] = []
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

    def acquisition(self) -> AcquisitionFunction:
        """The acquisition function of the strategy on the current model."""
        return make_acquisition(self.strategy, self.symbol.classifier, self.X_ref, self.generator)

    def step(self) -> BuiltQuery:
        """Choose a re-arrangement, build it, ask about what was built, refit."""
        q = len(self.history)
        cands = list(
            sample_scenes(
                self.symbol.name,
                self.candidates,
                seed=self.seed * 100_003 + q + 1,
                objects=self.scene.objects,
            )
        )
        pool = situations(cands)
        X = self.symbol.features(pool)
        scores = self.acquisition()(X)
        best = int(torch.argmax(scores))
        planned = pool[best]
        t = time.perf_counter()
        result = self.builder(self.robot, self.scene, planned.scene, noise=self.noise, rng=self.rng)
        seconds = time.perf_counter() - t
        built = Situation(_with_query(result.built, planned.scene), planned.args)
        sensed = Situation(_with_query(result.sensed, planned.scene), planned.args)
        x = self.symbol.features([sensed])[0]
        belief = float(self.symbol.classifier.predict_proba(x[None])[0])
        label = bool(self.teacher.label(built))
        self._X.append(x)
        self._y.append(1.0 if label else 0.0)
        self.symbol.classifier.fit(self.X, self.y)
        self.scene = built.scene
        rec = BuiltQuery(
            planned,
            built,
            sensed,
            label,
            float(scores[best]),
            belief,
            float(torch.linalg.vector_norm(X[best] - x)),
            len(result.operations),
            int(result.failed_operations),
            seconds,
        )
        self.history.append(rec)
        logger.info(
            "query %d: %s%s built with %d operations (%d failed) -> %s",
            q + 1,
            self.symbol.name,
            planned.args,
            rec.operations,
            rec.failed_operations,
            label,
        )
        return rec

    def run(self, queries: int) -> list[BuiltQuery]:
        """Build and ask ``queries`` questions; returns their records."""
        return [self.step() for _ in range(queries)]


def _with_query(scene: Scene, like: Scene) -> Scene:
    """``scene`` carrying the query of ``like`` (the built scene is about the same atom)."""
    return dataclasses.replace(scene, query=like.query)
