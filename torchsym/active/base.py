"""The protocols of the learning loop and the records it passes around.

One loop (:class:`~torchsym.active.learner.Learner`): ``ask() -> Proposal``, the teacher
labels ``proposal.situation``, ``tell(proposal, label) -> Query``. What differs between the
simulated bank, the robot and a person is

- a :class:`CandidateSource`: where candidates come from and what realising the chosen one
  means (:class:`~torchsym.active.bank.SituationBank`: the candidate *is* the situation;
  :class:`~torchsym.active.robot.RobotSource`: the robot builds it and senses what it built),
- a :class:`Teacher`: who labels (:mod:`torchsym.active.teachers`: the oracle, a noisy oracle;
  a person answers through :mod:`torchsym.teach`).

Shapes follow the glossary: a learner of ``R`` independent runs has ``batch = (R,)``, a single
learner ``batch = ()``; candidates are ``batch x C x d``, a proposal's features ``batch x d``
and its index, score, belief and label ``batch``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Sequence
from typing import Any, Protocol, runtime_checkable

import torch
from torch import Tensor

from torchsym.symbols.features import Situation

__all__ = [
    "Build",
    "CandidateSource",
    "Generators",
    "Offer",
    "Proposal",
    "Query",
    "Teacher",
]

Generators = torch.Generator | Sequence[torch.Generator]
"""One random generator (``batch = ()``) or one per run (``batch = (R,)``)."""


@runtime_checkable
class Teacher(Protocol):
    """Something that labels situations for one symbol."""

    def label(self, situation: Situation) -> bool:
        """Whether the symbol holds in the situation."""
        ...


@dataclasses.dataclass(frozen=True, kw_only=True)
class Build:
    """How the robot realised a chosen re-arrangement (:class:`~torchsym.active.robot.RobotSource`).

    Attributes:
        planned: The situation the criterion chose (simulated).
        built: What the robot built (the true geometry after noise and settling); the
            teacher is asked about it.
        sensed: What the robot perceived of it; its features are the ones learned from.
        feature_error: Euclidean distance between the planned and the sensed features
            (standardised units).
        operations: Pick-and-place operations the build took.
        failed_operations: Operations that failed (planning or grasp).
        seconds: Time of the build (planning and simulated execution).
        rng_state: The noise generator's state after the build
            (``numpy.random.Generator.bit_generator.state``), to replay it.
        regrasps: Operations that put an object down on another face to grasp it again.
        failures: For each failed operation, ``"object purpose: reason"``.
        left_out: Candidates drawn for this query that the robot could not build and were
            not offered (see :class:`~torchsym.active.robot.RobotSource`).
        left_out_reasons: Their reasons, one per left-out candidate.
    """

    planned: Situation
    built: Situation
    sensed: Situation
    feature_error: float
    operations: int
    failed_operations: int
    seconds: float
    rng_state: dict[str, Any]
    regrasps: int = 0
    failures: tuple[str, ...] = ()
    left_out: int = 0
    left_out_reasons: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True, kw_only=True)
class Offer:
    """A situation a candidate source can ask about, realised (built, for the robot).

    Attributes:
        index: Its index in the source, ``batch`` (bank index; for the robot, the index among
            the build's fresh candidates, ``-1`` for a scene shown as it is).
        situation: What the teacher is asked about (``None`` for a batch of runs).
        features: What the learner learns from, ``batch x d``.
        build: How the robot realised it, or ``None``.
    """

    index: Tensor
    situation: Situation | None
    features: Tensor
    build: Build | None = None


@dataclasses.dataclass(frozen=True, kw_only=True)
class Proposal:
    """What the learner wants to ask about next; answer with ``tell`` or ``skip``.

    Attributes:
        number: 0-based number of the proposal (every ``Learner.ask`` and ``Learner.show``
            counts).
        offer: The situation, as the source realised it.
        score: Its acquisition value, ``batch`` (NaN for a situation offered as it is; for
            ``"global"`` the expected reduction of the integrated entropy: how much the
            learner expects to learn).
        belief: The model's probability that the symbol holds there, ``batch`` (NaN before
            the first fit).
    """

    number: int
    offer: Offer
    score: Tensor
    belief: Tensor

    @property
    def index(self) -> Tensor:
        """The offer's index in the source, ``batch``."""
        return self.offer.index

    @property
    def situation(self) -> Situation | None:
        """What the teacher is asked about (the built scene, for the robot)."""
        return self.offer.situation

    @property
    def features(self) -> Tensor:
        """What is learned from, ``batch x d``."""
        return self.offer.features

    @property
    def build(self) -> Build | None:
        """How the robot built it, or ``None``."""
        return self.offer.build


@dataclasses.dataclass(frozen=True, kw_only=True)
class Query:
    """An answered proposal.

    Attributes:
        proposal: What was asked.
        label: The teacher's answer, ``batch`` (bool).
    """

    proposal: Proposal
    label: Tensor

    @property
    def index(self) -> Tensor:
        """The situation's index in the source, ``batch``."""
        return self.proposal.index

    @property
    def situation(self) -> Situation | None:
        """The situation asked about."""
        return self.proposal.situation

    @property
    def build(self) -> Build | None:
        """How the robot built it, or ``None``."""
        return self.proposal.build


class CandidateSource(Protocol):
    """Where a learner's candidates come from and what realising the chosen one means.

    A source keeps its own state (what is left of a bank; the scene on the robot's table).
    The learner calls :meth:`draw` and :meth:`realise` once per ``ask`` and :meth:`commit` once
    per answer or skip; what is left and where the table stands change only in
    :meth:`commit`, while the random streams (the robot's candidate seeds and noise) advance
    with every ``ask``, so the same sequence of calls gives the same questions.
    """

    @property
    def batch_shape(self) -> torch.Size:
        """``(R,)`` for ``R`` independent runs, ``()`` for one."""
        ...

    def draw(self, generator: Generators) -> tuple[Tensor, Any]:
        """Fresh candidates for one question.

        Args:
            generator: The learner's generator(s), one per run.

        Returns:
            ``(X, handle)``: the candidates' features, ``batch x C x d``, and what
            :meth:`realise` needs to realise one of them.
        """
        ...

    def realise(self, handle: Any, best: Tensor) -> Offer:
        """Realise the chosen candidate (``best``: its position in ``X``, ``batch``)."""
        ...

    def initial(self, generator: Generators) -> Iterator[Offer]:
        """Situations to show in a seeded order until the teacher says the symbol holds."""
        ...

    def commit(self, offer: Offer, label: Tensor | None) -> None:
        """Take an answered (``label``) or skipped (``None``) offer into the source's state."""
        ...

    def reference(self, generator: Generators, needed: bool = True) -> Tensor | None:
        """Default references for ``"global"``, ``batch x K x d`` (``None``: none).

        ``needed`` is false for the other strategies: a source may then skip costly sampling,
        or draw them all the same to keep its random stream independent of the strategy.
        """
        ...
