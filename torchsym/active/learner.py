"""The active-learning loop: score a pool, ask the teacher about the best situation, refit.

:class:`ActiveLearner` follows the paper (sec. 3.2, 4.2): it starts from one situation where
the symbol holds, then each :meth:`~ActiveLearner.step` draws fresh candidates from a large bank
of physically feasible situations (pool-based active learning), scores them with the
strategy's acquisition function, asks the teacher about the best one, adds the answer and
refits the classifier. A queried situation leaves the pool. For a teacher who answers in
their own time (a person, :mod:`torchsym.teach.session`), :meth:`~ActiveLearner.propose` chooses
the next situation and :meth:`~ActiveLearner.tell` (or :meth:`~ActiveLearner.skip`) adds the
answer: ``step()`` is exactly ``propose``, ``teacher.label``, ``tell``.

Strategies: ``"random"`` (the baseline), ``"local"`` (predictive entropy, eq. 4), ``"global"``
(expected reduction of the integrated entropy over a reference set, eq. 2-3), or any callable
``model -> AcquisitionFunction``.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Sequence

import torch
from torch import Tensor

from torchsym.acquisition.entropy import (
    AcquisitionFunction,
    GlobalEntropyReduction,
    LocalEntropy,
    RandomScore,
)
from torchsym.symbols.features import Situation
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.symbols.symbol import Symbol
from torchsym.active.teachers import Teacher

__all__ = [
    "STRATEGIES",
    "ActiveLearner",
    "Proposal",
    "QueryRecord",
    "classification_rate",
    "make_acquisition",
]

logger = logging.getLogger(__name__)

STRATEGIES = ("random", "local", "global")


@dataclasses.dataclass(frozen=True)
class QueryRecord:
    """One answered query.

    Attributes:
        index: Index of the situation in the bank.
        situation: The situation asked about.
        label: The teacher's answer.
        score: The acquisition value that selected it.
        belief: The model's probability that the symbol holds, before the answer.
    """

    index: int
    situation: Situation
    label: bool
    score: float
    belief: float


@dataclasses.dataclass(frozen=True)
class Proposal:
    """The situation the learner wants to ask about next (not yet answered).

    Attributes:
        index: Index of the situation in the bank.
        situation: The situation.
        score: Its acquisition value (for ``"global"``, the expected reduction of the
            integrated entropy: how much the learner expects to learn).
        belief: The model's probability that the symbol holds there.
    """

    index: int
    situation: Situation
    score: float
    belief: float


def make_acquisition(
    strategy: str,
    model: GPSymbolClassifier,
    reference_X: Tensor | None = None,
    generator: torch.Generator | None = None,
    method: str = "closed_form",
) -> AcquisitionFunction:
    """The acquisition function of a named strategy.

    Args:
        strategy: ``"random"``, ``"local"`` or ``"global"``.
        model: The current classifier.
        reference_X: References for ``"global"``, ``K x d`` (or ``batch x K x d``).
        generator: Random generator for ``"random"``.
        method: The ``GlobalEntropyReduction`` method.

    Raises:
        ValueError: For an unknown strategy, or ``"global"`` without references.
    """
    if strategy == "random":
        return RandomScore(model, generator=generator)
    if strategy == "local":
        return LocalEntropy(model)
    if strategy == "global":
        if reference_X is None:
            raise ValueError("make_acquisition(): 'global' needs reference_X")
        return GlobalEntropyReduction(model, reference_X, method=method)  # type: ignore[arg-type]
    raise ValueError(f"unknown strategy {strategy!r}; expected one of {STRATEGIES}")


def classification_rate(model: GPSymbolClassifier, X: Tensor, y: Tensor) -> Tensor:
    """Fraction of situations classified correctly at threshold 0.5.

    Args:
        model: A fitted classifier (batch shape ``batch``).
        X: Test features, ``N x d`` (or ``batch x N x d``).
        y: Test labels in {0, 1}, ``N`` (or ``batch x N``).

    Returns:
        The rate, shape ``batch``.
    """
    right = model.predict(X) == y.to(device=X.device, dtype=torch.bool)
    return right.to(X.dtype).mean(-1)


class ActiveLearner:
    """Learn one symbol by asking a teacher about chosen situations.

    Args:
        symbol: The symbol (its classifier is refitted after every answer).
        strategy: ``"random"``, ``"local"``, ``"global"`` or ``model -> AcquisitionFunction``.
        pool: The bank of candidate situations (``N``), all of the symbol's arity.
        teacher: Answers queries.
        reference: Reference situations for ``"global"`` (``K`` of them); default: 200 drawn
            from the bank.
        candidates: Fresh candidates scored per query (drawn from what is left of the bank);
            ``None`` scores the whole remaining bank.
        initial: Bank index of a situation where the symbol holds; default: the first
            situation (in a seeded random order) the teacher says yes to.
        seed: Seeds the candidate draws, the random strategy and the default references.
        method: The ``GlobalEntropyReduction`` method (``"closed_form"``, ``"adf"``,
            ``"refit"``).

    Raises:
        ValueError: For an empty pool, an unknown strategy, or no positive situation found.
    """

    def __init__(
        self,
        symbol: Symbol,
        strategy: str | Callable[[GPSymbolClassifier], AcquisitionFunction],
        pool: Sequence[Situation],
        teacher: Teacher,
        reference: Sequence[Situation] | None = None,
        candidates: int | None = 200,
        initial: int | None = None,
        seed: int = 0,
        method: str = "closed_form",
    ) -> None:
        if len(pool) == 0:
            raise ValueError("ActiveLearner: the pool is empty")
        if isinstance(strategy, str) and strategy not in STRATEGIES:
            raise ValueError(f"unknown strategy {strategy!r}; expected one of {STRATEGIES}")
        self.symbol = symbol
        self.strategy = strategy
        self.pool = list(pool)
        self.teacher = teacher
        self.candidates = candidates
        self.method = method
        self.generator = torch.Generator().manual_seed(seed)
        self.X_pool = symbol.features(self.pool)  # N x d, once
        self.available = torch.ones(len(self.pool), dtype=torch.bool)
        if reference is None:
            k = min(200, len(self.pool))
            idx = torch.randperm(len(self.pool), generator=self.generator)[:k]
            self.X_ref = self.X_pool[idx]
        else:
            self.X_ref = symbol.features(list(reference))
        self.history: list[QueryRecord] = []
        self._X: list[Tensor] = []
        self._y: list[float] = []
        first = self._find_initial() if initial is None else initial
        self._add(first, True, float("nan"), float("nan"))

    # --------------------------------------------------------------------- state
    @property
    def X(self) -> Tensor:  # noqa: N802 - the shape glossary's X
        """Labelled features so far, ``n x d``."""
        return torch.stack(self._X)

    @property
    def y(self) -> Tensor:
        """Labels so far, ``n``."""
        return torch.tensor(self._y, dtype=self.X_pool.dtype)

    @property
    def model(self) -> GPSymbolClassifier:
        """The current classifier."""
        return self.symbol.classifier

    def _find_initial(self) -> int:
        order = torch.randperm(len(self.pool), generator=self.generator).tolist()
        for asked, i in enumerate(order):
            if asked >= 1000:
                break
            if self.teacher.label(self.pool[i]):
                return i
        raise ValueError(
            f"ActiveLearner: the teacher said no to {min(len(order), 1000)} situations; "
            "pass initial= (a situation where the symbol holds)"
        )

    def _add(self, index: int, label: bool, score: float, belief: float) -> QueryRecord:
        if not self.available[index]:
            raise ValueError(f"situation {index} of the pool was already asked about")
        self.available[index] = False
        self._X.append(self.X_pool[index])
        self._y.append(1.0 if label else 0.0)
        self.model.fit(self.X, self.y)
        rec = QueryRecord(index, self.pool[index], bool(label), score, belief)
        self.history.append(rec)
        return rec

    def acquisition(self) -> AcquisitionFunction:
        """The acquisition function of the strategy on the current model."""
        s = self.strategy
        if callable(s):
            return s(self.model)
        return make_acquisition(s, self.model, self.X_ref, self.generator, self.method)

    # --------------------------------------------------------------------- the loop
    def propose(self) -> Proposal:
        """Score fresh candidates and choose the next situation to ask about.

        Nothing is labelled: answer with :meth:`tell` (or :meth:`skip`). Each call draws fresh
        candidates (advancing :attr:`generator`), so the same sequence of calls gives the same
        questions. :meth:`step` is ``propose``, ask the teacher, ``tell``.

        Raises:
            RuntimeError: If the pool is exhausted.
        """
        left = self.available.nonzero().squeeze(-1)
        if len(left) == 0:
            raise RuntimeError("ActiveLearner: every situation of the pool has been asked about")
        if self.candidates is not None and len(left) > self.candidates:
            pick = torch.randperm(len(left), generator=self.generator)[: self.candidates]
            left = left[pick]
        scores = self.acquisition()(self.X_pool[left])
        best = int(torch.argmax(scores))
        index = int(left[best])
        belief = float(self.model.predict_proba(self.X_pool[index : index + 1])[0])
        return Proposal(index, self.pool[index], float(scores[best]), belief)

    def tell(
        self, index: int, label: bool, score: float = float("nan"), belief: float = float("nan")
    ) -> QueryRecord:
        """Add an answer about situation ``index`` of the pool and refit.

        Args:
            index: Bank index (usually a :meth:`propose` result's).
            label: The answer.
            score: The acquisition value that selected it (recorded only).
            belief: The model's probability before the answer (recorded only).

        Raises:
            ValueError: If the situation was already asked about (or skipped).
        """
        return self._add(index, label, score, belief)

    def skip(self, index: int) -> None:
        """Take situation ``index`` out of the pool without a label (the teacher passed).

        Raises:
            ValueError: If the situation was already asked about (or skipped).
        """
        if not self.available[index]:
            raise ValueError(f"situation {index} of the pool was already asked about")
        self.available[index] = False

    def step(self) -> QueryRecord:
        """Score fresh candidates, ask about the best, add the answer and refit.

        Raises:
            RuntimeError: If the pool is exhausted.
        """
        p = self.propose()
        label = self.teacher.label(p.situation)
        rec = self.tell(p.index, label, p.score, p.belief)
        logger.info("query %d: %s -> %s", len(self.history) - 1, p.index, label)
        return rec

    def run(self, queries: int) -> list[QueryRecord]:
        """Ask ``queries`` questions; returns their records."""
        return [self.step() for _ in range(queries)]
