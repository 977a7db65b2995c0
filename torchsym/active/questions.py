"""Several questions per built scene: choose the scene by its best question set, ask the set.

A robot's build (or a scene from a bank) holds many groundings of a symbol, and the teacher
can answer several questions about it at once: one physical arrangement, several labels
(issue 15, item 2). Per build, :class:`QuestionsPerBuild`

1. turns each candidate scene into its questions (:func:`scene_questions`: every object for a
   unary symbol, every ordered pair of distinct objects for a binary one, within the symbol's
   domain), padded into one ``C x G x d`` batch with a mask;
2. chooses each scene's set of up to ``q`` questions, greedily by joint information gain
   (:func:`~torchsym.acquisition.joint.greedy_question_set`) or the individually best
   (``choice="individual"``, the baseline), and values each scene by its set;
3. asks the best scene's set; the answers go to :meth:`Learner.tell_many
   <torchsym.active.learner.Learner.tell_many>` (one refit per build).

``q = None`` asks every question of the chosen scene ("all"). One run (``batch = ()``): runs
differ in how many answers each build gives, so they are not batched.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import torch
from torch import Tensor

from scenegen.scene import Scene
from torchsym.acquisition.joint import MAX_BRANCHES, Choice, question_moments, question_set
from torchsym.active.learner import Learner
from torchsym.errors import InputDataError
from torchsym.symbols.features import Situation
from torchsym.symbols.symbol import Symbol

__all__ = [
    "BuildChoice",
    "QuestionsPerBuild",
    "SceneQuestions",
    "parse_questions_per_build",
    "scene_questions",
    "stack_questions",
]


@dataclasses.dataclass(frozen=True, kw_only=True)
class SceneQuestions:
    """The questions a symbol can ask about one scene as it stands.

    Attributes:
        scene: The scene.
        args: The groundings, ``G`` argument tuples.
        features: Their features, ``G x d``.
    """

    scene: Scene
    args: tuple[tuple[str, ...], ...]
    features: Tensor

    def situation(self, i: int) -> Situation:
        """Question ``i`` as a situation (what a teacher is asked about)."""
        return Situation(self.scene, self.args[i])


@dataclasses.dataclass(frozen=True, kw_only=True)
class BuildChoice:
    """The scene chosen for a build and the questions to ask about it.

    Attributes:
        scene: Its position among the candidates.
        questions: Positions of the chosen questions in its ``args``, in the order chosen.
        gains: Their terms (nats; joint: each given the ones before it), ``q``.
        total: The set's value (nats).
        totals: Every candidate scene's set value, ``C``.
    """

    scene: int
    questions: tuple[int, ...]
    gains: Tensor
    total: float
    totals: Tensor


def scene_questions(symbol: Symbol, scene: Scene) -> SceneQuestions:
    """Every grounding of ``symbol`` in ``scene`` (:meth:`Symbol.ground`) and its features."""
    args = tuple(symbol.ground(scene))
    return SceneQuestions(
        scene=scene, args=args, features=symbol.features.scene_features(scene, args)
    )


def stack_questions(candidates: Sequence[SceneQuestions]) -> tuple[Tensor, Tensor]:
    """Pad the candidates' questions into ``C x G x d`` features and a ``C x G`` mask.

    Raises:
        InputDataError: If there is no candidate or no question at all.
    """
    if not candidates or max(len(c.args) for c in candidates) == 0:
        raise InputDataError("stack_questions: no candidate scene has a question")
    G = max(len(c.args) for c in candidates)
    ref = next(c.features for c in candidates if len(c.args))
    X = ref.new_zeros(len(candidates), G, ref.shape[-1])
    mask = torch.zeros(len(candidates), G, dtype=torch.bool, device=ref.device)
    for i, c in enumerate(candidates):
        n = len(c.args)
        if n:
            X[i, :n] = c.features
            X[i, n:] = c.features[0]  # padding: any valid input, masked out
            mask[i, :n] = True
        else:
            X[i] = ref[0]
    return X, mask


def parse_questions_per_build(text: str | int | None) -> int | None:
    """``"all"`` (or ``None``) -> ``None``; an integer ``>= 1`` -> itself.

    Raises:
        InputDataError: For anything else.
    """
    if text is None or text == "all":
        return None
    try:
        q = int(text)
    except (TypeError, ValueError):
        raise InputDataError(
            f"questions per build: an integer >= 1 or 'all', got {text!r}"
        ) from None
    if q < 1:
        raise InputDataError(f"questions per build: an integer >= 1 or 'all', got {text!r}")
    return q


class QuestionsPerBuild:
    """Per build: choose a scene by the best question set it offers, then ask that set.

    Args:
        learner: A fitted single-run learner (its model and references are used; answers go
            to :meth:`~torchsym.active.learner.Learner.tell_many`).
        questions: Questions per build ``q``, or ``None`` for all of the chosen scene's.
        choice: ``"joint"`` (greedy by joint gain) or ``"individual"`` (the ``q`` best alone).
        exact: The joint terms with one chosen label by the exact quadrature (else ADF
            branches, faster; :mod:`torchsym.acquisition.joint`).
        max_branches: Label combinations kept by the joint terms.

    Raises:
        InputDataError: For a batched learner, one without references, ``questions < 1`` or
            an unknown choice.
    """

    def __init__(
        self,
        learner: Learner,
        questions: int | None = None,
        choice: Choice = "joint",
        *,
        exact: bool = True,
        max_branches: int = MAX_BRANCHES,
    ) -> None:
        if learner.batch_shape:
            raise InputDataError("QuestionsPerBuild: one run at a time (batch shape ())")
        if learner.X_ref is None:
            raise InputDataError("QuestionsPerBuild: the learner has no references")
        if questions is not None and questions < 1:
            raise InputDataError(f"QuestionsPerBuild: questions must be >= 1, got {questions}")
        if choice not in ("joint", "individual"):
            raise InputDataError(
                f"QuestionsPerBuild: choice must be 'joint' or 'individual', got {choice!r}"
            )
        self.learner = learner
        self.questions = questions
        self.choice: Choice = choice
        self.exact = exact
        self.max_branches = max_branches
        self.builds = 0

    def ask(self, candidates: Sequence[SceneQuestions]) -> BuildChoice:
        """Score each candidate scene by its best set and choose the best scene.

        Args:
            candidates: The scenes the robot could build (or the bank offers), ``C``.

        Raises:
            InputDataError: If no candidate has a question.
        """
        X, mask = stack_questions(candidates)
        X_ref = self.learner.X_ref
        if X_ref is None:  # pragma: no cover - checked in __init__
            raise InputDataError("QuestionsPerBuild: the learner has no references")
        qm = question_moments(self.learner.model, X.to(X_ref), X_ref, mask)
        q = X.shape[-2] if self.questions is None else self.questions
        s = question_set(qm, q, self.choice, exact=self.exact, max_branches=self.max_branches)
        totals = torch.where(mask.any(-1), s.total, torch.full_like(s.total, -1.0))
        best = int(totals.argmax())
        keep = s.valid[best]
        return BuildChoice(
            scene=best,
            questions=tuple(int(i) for i in s.index[best][keep]),
            gains=s.gains[best][keep],
            total=float(s.total[best]),
            totals=totals,
        )

    def tell(
        self, candidates: Sequence[SceneQuestions], choice: BuildChoice, labels: Tensor
    ) -> None:
        """Add the answers to the chosen questions (``labels``: ``q``, in ``choice`` order).

        Raises:
            InputDataError: For labels that do not match the questions.
        """
        lab = torch.as_tensor(labels)
        if lab.shape != (len(choice.questions),):
            raise InputDataError(
                f"QuestionsPerBuild.tell: {tuple(lab.shape)} labels for "
                f"{len(choice.questions)} questions"
            )
        scene = candidates[choice.scene]
        X = scene.features[list(choice.questions)]
        self.learner.tell_many(X.to(self.learner.model.train_X), lab)
        self.builds += 1
