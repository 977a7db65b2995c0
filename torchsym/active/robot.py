"""The robot as a candidate source: it draws re-arrangements, builds the chosen one, senses it.

Experiment 2 (paper, section 3.2): the features the criterion chose come from a simulated
situation, but the robot can only approximate it on the table (placement noise, failed grasps,
objects settling), and it perceives the result with sensing noise. So the labelled sample
differs from the generated one: the teacher labels the *built* scene (the true geometry) and
the learner adds the *sensed* features with that label.

Each question of a :class:`~torchsym.active.learner.Learner` over a :class:`RobotSource`: sample
fresh candidate re-arrangements of the objects on the table (the symbol's sampler with
``objects=``), score them, let the robot build the best one
(:func:`kinematics.build.build`), ask the teacher about the built scene, learn the sensed
features. The built scene is where the next build starts, answered or skipped.

A build can be replayed without the robot (:meth:`RobotSource.replay`, for resuming a
session): the candidates are drawn and scored again, and the built and sensed scenes and the
noise generator's state after the build are taken from the record.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import torch
from torch import Tensor

from scenegen.samplers import sample_scenes
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball
from scenegen.transforms import quat_to_matrix
from torchsym.active.base import Build, Generators, Offer
from torchsym.errors import InputDataError, TorchsymError
from torchsym.seeds import REFERENCE_SEED_OFFSET, START_SEED_OFFSET, robot_candidate_seed
from torchsym.symbols.features import FeatureMap, Situation, situations

if TYPE_CHECKING:
    from kinematics import Robot
    from kinematics.execution import NoiseModel

__all__ = [
    "FACE_DRAWS",
    "ROBOT_CANDIDATES",
    "START_SCENES",
    "Builder",
    "ReplayMismatchError",
    "RobotSource",
    "robot_references",
]

logger = logging.getLogger(__name__)

FACE_DRAWS = 12
"""Draws per wanted candidate at most, when candidates are left out."""

ROBOT_CANDIDATES = 30
"""The robot's candidate re-arrangements per question in ``torchsym learn --robot``,
``torchsym teach --robot`` and experiment 2 (each is scored, one is built)."""

START_SCENES = 200
"""The default start is the first of this many sampled scenes where the symbol holds."""


class BuildResult(Protocol):
    """What a builder returns (:class:`kinematics.build.BuildResult`)."""

    built: Scene
    sensed: Scene
    operations: Sequence[Any]
    failed_operations: int


Builder = Callable[..., BuildResult]
"""``build(robot, scene, target_scene, noise=, rng=) -> BuildResult``."""


class ReplayMismatchError(TorchsymError, ValueError):
    """A replayed build is not the re-arrangement the source chooses (another seed or version)."""


def robot_references(symbol: str, n: int = 100, seed: int = 0) -> list[Situation]:
    """The default reference situations of a :class:`RobotSource` (``"global"``).

    Args:
        symbol: The symbol's name.
        n: How many.
        seed: The run's seed (sampled with ``seed + REFERENCE_SEED_OFFSET``).

    Returns:
        ``n`` situations from the symbol's sampler.
    """
    return situations(sample_scenes(symbol, n, seed=seed + REFERENCE_SEED_OFFSET))


class RobotSource:
    """The robot on a table as a :class:`~torchsym.active.base.CandidateSource` (one run).

    Args:
        symbol: The symbol's name (its sampler draws the candidates).
        features: The symbol's feature map.
        start: The scene on the table at the start, with a ``query`` naming the situation to
            show first; default: scenes from the symbol's sampler (seed
            ``seed + START_SEED_OFFSET``), shown in turn until the teacher says yes.
        robot: The robot (default ``kinematics.Robot.default()``).
        candidates: Fresh candidate re-arrangements per question.
        reference: Reference situations for ``"global"`` (default: :func:`robot_references`,
            100 from the sampler, drawn only when ``"global"`` needs them).
        noise: The execution and perception noise (default ``kinematics.execution``'s).
        seed: Seed of the candidate draws, the references and the noise.
        builder: ``build(robot, scene, target_scene, noise=, rng=) -> BuildResult``
            (default :func:`kinematics.build.build`).
        keep_faces: Offer only re-arrangements that keep every object (but balls) on the face
            it rests on now, turned about the vertical only (no regrasps; the learner then
            never sees objects on other faces).

    Candidates are the sampler's re-arrangements of the objects on the table, any face down;
    objects the hand cannot grasp where they are (a tray, a box wider than the hand spans
    across every horizontal axis: :func:`kinematics.planning.goals.graspable`) stay where
    they are. Those with a goal the robot does not build
    (:func:`kinematics.planning.goals.goal_problems`: out of reach, inside another object, not
    steady, leaning, wider than the hand spans, no room for the fingers, a face change of an
    object lower than 5 cm) are left out, and each build records how many were left out and
    why (:attr:`~torchsym.active.base.Build.left_out_reasons`). Candidates are drawn until
    ``candidates`` pass (at most :data:`FACE_DRAWS` times as many draws); if none does, the
    draws are offered as they are. Goals are judged for a :class:`kinematics.robot.Robot`; a
    stand-in robot with its own ``builder`` is offered every draw.

    Raises:
        InputDataError: For ``candidates < 1`` or a start scene without a query.
    """

    def __init__(
        self,
        symbol: str,
        features: FeatureMap,
        *,
        start: Scene | None = None,
        robot: Robot | None = None,
        candidates: int = 50,
        reference: Sequence[Situation] | None = None,
        noise: NoiseModel | None = None,
        seed: int = 0,
        builder: Builder | None = None,
        keep_faces: bool = False,
    ) -> None:
        if candidates < 1:
            raise InputDataError(f"RobotSource: candidates must be >= 1, got {candidates}")
        if start is not None and start.query is None:
            raise InputDataError("RobotSource: the start scene has no query (the situation)")
        if robot is None or builder is None:
            from kinematics import Robot
            from kinematics.build import build

            robot = Robot.default() if robot is None else robot
            builder = build if builder is None else builder
        self.symbol, self.fmap = symbol, features
        self.robot, self.builder, self.noise = robot, builder, noise
        self.candidates, self.seed, self.keep_faces = candidates, seed, keep_faces
        self._reference = None if reference is None else list(reference)
        self.rng = np.random.default_rng(seed)
        self.start = start
        self.scene: Scene | None = start
        self.builds = 0  # draws so far (each seeds its candidates)
        self._replay: Build | None = None
        self._replay_index: int | None = None
        self._left_out: list[str] = []
        self.last_result: BuildResult | None = None
        """The robot's last :func:`kinematics.build.build` result (``None`` before one)."""

    @property
    def batch_shape(self) -> torch.Size:
        """``()``: the robot serves one run."""
        return torch.Size(())

    def _table(self) -> Scene:
        if self.scene is None:
            raise TorchsymError(
                "RobotSource: no scene on the table yet; tell the learner a first positive "
                "(from RobotSource.initial) before asking"
            )
        return self.scene

    # ------------------------------------------------------------------ the protocol
    def draw(self, generator: Generators) -> tuple[Tensor, tuple[list[Situation], Tensor]]:
        """Fresh re-arrangements of the objects on the table (see ``keep_faces``).

        Returns:
            ``(X, (pool, X))``: the candidates' features ``C x d``, and the candidate
            situations with them.
        """
        pool = situations(self._candidates())
        self.builds += 1
        X = self.fmap(pool)
        return X, (pool, X)

    def replay(self, build: Build, index: int) -> None:
        """Realise the next chosen candidate from a record instead of calling the robot.

        The candidates are drawn and scored again and must choose ``build.planned`` (candidate
        ``index``); then the built and sensed scenes, the build's figures and the noise
        generator's state after the build are taken from ``build``. The planner's own
        randomness is seeded per call, so nothing else depends on the skipped build.
        """
        self._replay, self._replay_index = build, index

    def realise(self, handle: tuple[list[Situation], Tensor], best: Tensor) -> Offer:
        """Build the chosen re-arrangement (or replay it) and sense what was built.

        Raises:
            ReplayMismatchError: If a replayed build is not the one chosen.
        """
        b = int(best)
        pool, X = handle
        planned = pool[b]
        replay, self._replay = self._replay, None
        if replay is None:
            t = time.perf_counter()
            result = self.builder(
                self.robot, self._table(), planned.scene, noise=self.noise, rng=self.rng
            )
            seconds = time.perf_counter() - t
            self.last_result = result
            built = Situation(_with_query(result.built, planned.scene), planned.args)
            sensed = Situation(_with_query(result.sensed, planned.scene), planned.args)
            operations, failed = len(result.operations), int(result.failed_operations)
            regrasps, failures = _operation_summary(result.operations)
        else:
            if (
                b != self._replay_index
                or planned.args != replay.planned.args
                or planned.scene.to_dict() != replay.planned.scene.to_dict()
            ):
                raise ReplayMismatchError(
                    f"build {self.builds} chooses candidate {b} {self.symbol}{planned.args}, "
                    f"but the replayed build chose {self._replay_index} "
                    f"{self.symbol}{replay.planned.args} (another seed, table or version)"
                )
            self.rng.bit_generator.state = replay.rng_state
            built, sensed, seconds = replay.built, replay.sensed, replay.seconds
            operations, failed = replay.operations, replay.failed_operations
            regrasps, failures = replay.regrasps, replay.failures
        x = self.fmap([sensed])[0]
        build = Build(
            planned=planned,
            built=built,
            sensed=sensed,
            feature_error=float(torch.linalg.vector_norm(X[b] - x)),
            operations=operations,
            failed_operations=failed,
            seconds=seconds,
            rng_state=_copy_state(self.rng.bit_generator.state),
            regrasps=regrasps,
            failures=failures,
            left_out=len(self._left_out),
            left_out_reasons=tuple(self._left_out),
        )
        return Offer(index=torch.tensor(b), situation=built, features=x, build=build)

    def offer(self, situation: Situation) -> Offer:
        """A situation shown as it is (not built), e.g. one a person points at."""
        return Offer(
            index=torch.tensor(-1), situation=situation, features=self.fmap([situation])[0]
        )

    def initial(self, generator: Generators) -> Iterator[Offer]:
        """The start scene, or sampled scenes in turn (at most :data:`START_SCENES`)."""
        if self.start is not None:
            yield self.offer(Situation(self.start, tuple(self.start.query.args)))  # type: ignore[union-attr]
            return
        for scene in sample_scenes(self.symbol, START_SCENES, seed=self.seed + START_SEED_OFFSET):
            yield self.offer(Situation(scene, tuple(scene.query.args)))  # type: ignore[union-attr]

    def commit(self, offer: Offer, label: Tensor | None) -> None:
        """Take an answered or skipped offer: the robot's table changes.

        A build leaves its scene on the table, answered or skipped; a shown scene where the
        symbol holds becomes the table when none is there yet.
        """
        if offer.build is not None:
            self.scene = offer.build.built.scene  # the robot really moved the objects
        elif self.scene is None and label is not None and bool(label) and offer.situation:
            self.scene = offer.situation.scene

    def reference(self, generator: Generators, needed: bool = True) -> Tensor | None:
        """The references' features, ``K x d`` (sampled only when ``needed``)."""
        if not needed:
            return None
        if self._reference is None:
            self._reference = robot_references(self.symbol, 100, self.seed)
        return self.fmap(self._reference)

    def _candidates(self) -> list[Scene]:
        """Fresh re-arrangements of the objects on the table that the robot builds.

        The draws are a seeded stream: stopping early gives the same first scenes. The goals
        are judged for a :class:`kinematics.robot.Robot` only: a stand-in robot (with its own
        builder, as in tests) is offered every draw.
        """
        from kinematics.planning.goals import goal_problems, keep_ungraspable
        from kinematics.robot import Robot

        judge = isinstance(self.robot, Robot)
        name, n, table = self.symbol, self.candidates, self._table()
        seed = robot_candidate_seed(self.seed, self.builds)
        now = {o.name: _resting_face(o) for o in table.objects}
        kept: list[Scene] = []
        draws: list[Scene] = []
        self._left_out = []
        for scene in sample_scenes(name, FACE_DRAWS * n, seed=seed, objects=table.objects):
            if judge:
                scene = keep_ungraspable(table, scene)  # what the hand cannot grasp stays
            draws.append(scene)
            if self.keep_faces and not all(
                _resting_face(o) in (now[o.name], None) for o in scene.objects
            ):
                continue
            problems = goal_problems(self.robot, table, scene) if judge else {}
            if problems:
                self._left_out.append("; ".join(problems.values()))
                continue
            kept.append(scene)
            if len(kept) == n:
                break
        if self._left_out:
            logger.info(
                "left out %d of %d candidates the robot does not build (first: %s)",
                len(self._left_out),
                len(draws),
                self._left_out[0],
            )
        if not kept:
            logger.warning("no candidate is buildable; offering the first %d draws", n)
            return draws[:n]
        return kept


def _operation_summary(operations: Sequence[Any]) -> tuple[int, tuple[str, ...]]:
    """Regrasps among a build's operations, and ``"object purpose: reason"`` per failed one.

    Reads :class:`kinematics.build.Operation` fields where an operation has them (a builder
    may return other records: those count as successful placements).
    """
    regrasps, failures = 0, []
    for op in operations:
        purpose = getattr(op, "purpose", "place")
        regrasps += purpose == "regrasp"
        if not getattr(op, "success", True):
            why = getattr(op, "plan_reason", "") or (
                "grasp failed" if getattr(op, "grasp_failed", False) else "out of tolerance"
            )
            failures.append(f"{getattr(op, 'object', '?')} {purpose}: {why}")
    return regrasps, tuple(failures)


def _copy_state(state: dict[str, Any]) -> dict[str, Any]:
    """A deep copy of a bit generator's state (nested dicts of numbers)."""
    return {k: _copy_state(v) if isinstance(v, dict) else v for k, v in state.items()}


def _resting_face(obj: SceneObject) -> int | None:
    """The local axis that points up (0, 1, 2), ``-1`` if tilted, ``None`` for a ball.

    Tilted: no face axis within :data:`kinematics.planning.goals.FLAT_TOLERANCE` of vertical.
    """
    from kinematics.planning.goals import FLAT_TOLERANCE

    if isinstance(obj.shape, Ball):
        return None
    up = np.abs(quat_to_matrix(obj.quaternion)[2, :])
    axis = int(np.argmax(up))
    return axis if up[axis] > math.cos(FLAT_TOLERANCE) else -1


def _with_query(scene: Scene, like: Scene) -> Scene:
    """``scene`` carrying the query of ``like`` (the built scene is about the same atom)."""
    return dataclasses.replace(scene, query=like.query)
