"""The learning loop: one ask/tell learner over any candidate source, for one run or a batch.

:class:`Learner` follows the paper (sec. 3.2, 4.2). :meth:`~Learner.ask` draws fresh candidates
from its :class:`~torchsym.active.base.CandidateSource`, scores them with the strategy's
acquisition function and realises the best one (as it is from a bank; built and sensed by the
robot); the teacher labels ``proposal.situation``; :meth:`~Learner.tell` adds the label with the
proposal's features and refits the classifier (:meth:`~Learner.skip` passes). The constructor
calls no teacher and fits nothing: the first positive example is a ``tell`` of a situation
shown as it is (:meth:`~Learner.show`), e.g. the first one :func:`first_positive` finds
(``start="positive"``, the paper's setting). With ``start="none"`` the first :meth:`~Learner.ask`
comes before any label: the criterion scores the classifier's prior
(:class:`~torchsym.models.prior.PriorPosterior`, prior-only scores).

With a source of ``R`` runs (``SituationBank(..., runs=R)``) the same learner runs ``R``
independent learners at once: one batched classifier (``batch_shape = (R,)``), one batched
acquisition call per question, one random generator per run (seeded ``seeds[r]``). Run ``r``
makes the same choices as a single learner with seed ``seeds[r]`` (``tests/torchsym/active``
checks it); experiment 1 is this learner with ``R = 1000``.

Strategies: ``"random"`` (the baseline), ``"local"`` (predictive entropy, eq. 4), ``"global"``
(expected reduction of the integrated entropy over a reference set, eq. 2-3), or any callable
``model -> AcquisitionFunction``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from typing import Literal

import torch
from torch import Tensor

from torchsym.acquisition import AcquisitionFunction, Strategy, check_strategy, make_acquisition
from torchsym.acquisition.entropy import Method
from torchsym.active.base import CandidateSource, Generators, Offer, Proposal, Query, Teacher
from torchsym.errors import InputDataError, NotFittedError, ProtocolError, TorchsymError
from torchsym.models import LatentPosterior
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.models.prior import PriorPosterior
from torchsym.symbols.features import Situation
from torchsym.symbols.symbol import Symbol

__all__ = ["Learner", "NoPositiveError", "Start", "classification_rate", "first_positive"]

logger = logging.getLogger(__name__)

StrategyLike = Strategy | Callable[[LatentPosterior], AcquisitionFunction]
"""A strategy's name, or ``model -> AcquisitionFunction``."""

Start = Literal["positive", "none"]
"""How a learner starts: ``"positive"`` (the paper's: a first example shown and told, e.g. by
:func:`first_positive`, before the first :meth:`Learner.ask`) or ``"none"`` (the first question
is asked with no label at all, scored on the prior)."""


class NoPositiveError(TorchsymError, ValueError):
    """No situation the source showed was said to be one where the symbol holds."""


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


class Learner:
    """Learn one symbol by asking a teacher about chosen situations (ask / tell / skip).

    Args:
        symbol: The symbol (its classifier is refitted after every label).
        strategy: ``"random"``, ``"local"``, ``"global"`` or ``model -> AcquisitionFunction``.
        source: Where candidates come from (:class:`~torchsym.active.bank.SituationBank`,
            :class:`~torchsym.active.robot.RobotSource`); its ``batch_shape`` is the learner's.
        seed: Seeds the random generator (candidate draws, the random strategy, default
            references); for ``R`` runs one seed per run (an int ``s`` means ``s, s+1, ...``).
        reference: References for ``"global"``: situations, or features ``K x d`` (shared) or
            ``batch x K x d``; default: the source's (:meth:`CandidateSource.reference`).
        method: The ``GlobalEntropyReduction`` method (``"closed_form"``, ``"adf"``,
            ``"refit"``).
        start: ``"positive"`` (default): :meth:`ask` needs a first label (:meth:`show` and
            :meth:`tell` one, e.g. :func:`first_positive`); ``"none"``: :meth:`ask` may come
            first, scored on the classifier's prior (``"refit"`` cannot score it).

    Raises:
        UnknownStrategyError: For an unknown strategy name.
        InputDataError: For seeds that do not match the source's runs, ``"global"``
            without references, or an unknown ``start``.
    """

    def __init__(
        self,
        symbol: Symbol,
        strategy: StrategyLike,
        source: CandidateSource,
        *,
        seed: int | Sequence[int] = 0,
        reference: Sequence[Situation] | Tensor | None = None,
        method: Method = "closed_form",
        start: Start = "positive",
    ) -> None:
        if start not in ("positive", "none"):
            raise InputDataError(f"Learner: start must be 'positive' or 'none', got {start!r}")
        self.start: Start = start
        if isinstance(strategy, str):
            strategy = check_strategy(strategy)
        self.symbol = symbol
        self.strategy = strategy
        self.source = source
        self.method = method
        self.batch_shape = torch.Size(source.batch_shape)
        if len(self.batch_shape) > 1:
            raise InputDataError(f"Learner: batch shape must be () or (R,), got {self.batch_shape}")
        self.seeds = self._seeds(seed)
        gens = [torch.Generator().manual_seed(s) for s in self.seeds]
        self.generator: Generators = gens if self.batch_shape else gens[0]
        if reference is None:
            self.X_ref = source.reference(self.generator, needed=strategy == "global")
        elif isinstance(reference, Tensor):
            self.X_ref = reference
        else:
            self.X_ref = symbol.features(list(reference))
        if strategy == "global" and self.X_ref is None:
            raise InputDataError("Learner: 'global' needs references and the source has none")
        self.history: list[Query] = []
        self.proposals = 0
        self._pending: Proposal | None = None
        self._X: list[Tensor] = []
        self._y: list[Tensor] = []

    def _seeds(self, seed: int | Sequence[int]) -> list[int]:
        if not self.batch_shape:
            if not isinstance(seed, int):
                raise InputDataError(f"Learner: one run takes one seed, got {seed!r}")
            return [seed]
        runs = self.batch_shape[0]
        seeds = [seed + r for r in range(runs)] if isinstance(seed, int) else list(seed)
        if len(seeds) != runs:
            raise InputDataError(f"Learner: {len(seeds)} seeds for {runs} runs")
        return seeds

    # --------------------------------------------------------------------- state
    @property
    def X(self) -> Tensor:  # noqa: N802 - the shape glossary's X
        """Labelled features so far, ``batch x n x d``."""
        if not self._X:
            raise NotFittedError("Learner: no label yet")
        return torch.stack(self._X, dim=-2)

    @property
    def y(self) -> Tensor:
        """Labels so far, ``batch x n`` (0.0 or 1.0)."""
        if not self._y:
            raise NotFittedError("Learner: no label yet")
        return torch.stack(self._y, dim=-1)

    @property
    def labels(self) -> int:
        """``n``: labels told so far."""
        return len(self._y)

    @property
    def model(self) -> GPSymbolClassifier:
        """The current classifier (the symbol's)."""
        return self.symbol.classifier

    @property
    def pending(self) -> Proposal | None:
        """The proposal asked and not answered yet, if any."""
        return self._pending

    @property
    def latent(self) -> GPSymbolClassifier | PriorPosterior:
        """What the criteria score: the classifier, or its prior before the first label."""
        if self._y:
            return self.model
        return PriorPosterior.of(self.model, self.batch_shape)

    def acquisition(self) -> AcquisitionFunction:
        """The acquisition function of the strategy on the current model (:attr:`latent`)."""
        s = self.strategy
        if callable(s):
            return s(self.latent)
        return make_acquisition(s, self.latent, self.X_ref, self.generator, self.method)

    # --------------------------------------------------------------------- the loop
    def _propose(self, offer: Offer, score: Tensor) -> Proposal:
        if self._y:
            belief = self.model.predict_proba(offer.features.unsqueeze(-2)).squeeze(-1)
        else:
            belief = torch.full(
                self.batch_shape, math.nan, dtype=offer.features.dtype, device=offer.features.device
            )
        p = Proposal(number=self.proposals, offer=offer, score=score, belief=belief)
        self.proposals += 1
        self._pending = p
        return p

    def _check_free(self, what: str) -> None:
        if self._pending is not None:
            raise ProtocolError(
                f"Learner.{what}(): proposal {self._pending.number} has not been answered "
                "(tell or skip it first)"
            )

    def ask(self) -> Proposal:
        """Draw fresh candidates, score them and realise the best; nothing is learned.

        Each call advances the generator(s), so the same sequence of calls gives the same
        questions. Answer with :meth:`tell` or :meth:`skip` before the next ``ask``.

        Raises:
            ProtocolError: If the last proposal has not been answered.
            NotFittedError: Before the first label (:meth:`show` a first example), unless the
                learner starts with none (``start="none"``).
            PoolExhaustedError: If the source has nothing left.
        """
        self._check_free("ask")
        if not self._y and self.start == "positive":
            raise NotFittedError(
                "Learner.ask(): no label yet; tell a first example (Learner.show, first_positive)"
            )
        X, handle = self.source.draw(self.generator)
        scores = self.acquisition()(X)  # batch x C
        best = scores.argmax(-1)
        score = scores.gather(-1, best.unsqueeze(-1)).squeeze(-1)
        return self._propose(self.source.realise(handle, best), score)

    def show(self, offer: Offer) -> Proposal:
        """Propose a situation of the source as it is (e.g. a first example); no scores.

        Raises:
            ProtocolError: If the last proposal has not been answered.
        """
        self._check_free("show")
        nan = torch.full(
            self.batch_shape, math.nan, dtype=offer.features.dtype, device=offer.features.device
        )
        return self._propose(offer, nan)

    def _check_pending(self, proposal: Proposal) -> None:
        if proposal is not self._pending:
            raise ProtocolError(
                f"Learner: proposal {proposal.number} is not the one asked last "
                f"({'none' if self._pending is None else self._pending.number})"
            )

    def tell(self, proposal: Proposal, label: bool | Tensor) -> Query:
        """Add the answer about the last proposal (its features with ``label``) and refit.

        Args:
            proposal: The last :meth:`ask` (or :meth:`show`) result.
            label: The teacher's answer, ``batch`` (bool).

        The model is refitted before anything else changes: if the fit fails, the learner,
        its source and the pending proposal are as they were, and the answer can be told again.

        Raises:
            ProtocolError: If ``proposal`` is not the one asked last (or was answered).
            InputDataError: For a label of the wrong shape.
        """
        lab = torch.as_tensor(label).to(torch.bool)
        if lab.shape != self.batch_shape:
            raise InputDataError(
                f"Learner.tell: label has shape {tuple(lab.shape)}, expected "
                f"{tuple(self.batch_shape)}"
            )
        self._check_pending(proposal)
        x = proposal.features
        y = lab.to(dtype=x.dtype, device=x.device)
        self.model.fit(torch.stack([*self._X, x], dim=-2), torch.stack([*self._y, y], dim=-1))
        self.source.commit(proposal.offer, lab)
        self._pending = None
        self._X.append(x)
        self._y.append(y)
        rec = Query(proposal=proposal, label=lab)
        self.history.append(rec)
        logger.info("label %d: %s -> %s", len(self.history), proposal.index.tolist(), lab.tolist())
        return rec

    def tell_many(self, features: Tensor, labels: Tensor) -> None:
        """Add several answers about one built scene at once and refit once.

        The questions of :class:`~torchsym.active.questions.QuestionsPerBuild`: groundings
        of the scene as it stands, not proposals of the source (the source is not told).

        Args:
            features: The questions' features, ``batch x q x d``.
            labels: The teacher's answers, ``batch x q`` (bool or {0, 1}).

        Raises:
            ProtocolError: If a proposal is waiting for its answer.
            InputDataError: For shapes that do not match the learner's batch.
        """
        self._check_free("tell_many")
        lab = torch.as_tensor(labels).to(torch.bool)
        if features.dim() != len(self.batch_shape) + 2 or lab.shape != features.shape[:-1]:
            raise InputDataError(
                f"Learner.tell_many: features {tuple(features.shape)} and labels "
                f"{tuple(lab.shape)} are not batch x q x d and batch x q "
                f"(batch {tuple(self.batch_shape)})"
            )
        if lab.shape[-1] == 0:
            return
        y = lab.to(dtype=features.dtype, device=features.device)
        xs = list(features.unbind(-2))
        ys = list(y.unbind(-1))
        self.model.fit(torch.stack([*self._X, *xs], dim=-2), torch.stack([*self._y, *ys], dim=-1))
        self._X.extend(xs)
        self._y.extend(ys)
        logger.info("labels %d: %d answers about one scene", len(self._y), len(ys))

    def skip(self, proposal: Proposal) -> None:
        """The teacher passed: nothing is learned (the source still takes the situation).

        Raises:
            ProtocolError: If ``proposal`` is not the one asked last (or was answered).
        """
        self._check_pending(proposal)
        self.source.commit(proposal.offer, None)
        self._pending = None

    def step(self, teacher: Teacher) -> Query:
        """``ask``, ``teacher.label(proposal.situation)``, ``tell`` (one run).

        Raises:
            InputDataError: For a batch of runs (label them with ``tell(proposal, labels)``).
        """
        if self.batch_shape:
            raise InputDataError("Learner.step: a batch of runs is labelled with tell(p, labels)")
        p = self.ask()
        if p.situation is None:
            self._pending = None
            raise InputDataError("Learner.step: the source gave no situation to ask about")
        return self.tell(p, teacher.label(p.situation))

    def run(
        self, teacher: Teacher, queries: int, stop_when_gain_below: float | None = None
    ) -> list[Query]:
        """Ask up to ``queries`` questions (one run); returns their records.

        Args:
            teacher: Who answers.
            queries: Questions at most.
            stop_when_gain_below: Stop, before asking, once the best next question's
                acquisition value (:attr:`Proposal.score`: for ``global`` the expected
                information gain in nats) is below this; ``None`` asks all ``queries``.
        """
        out: list[Query] = []
        for _ in range(queries):
            if stop_when_gain_below is None:
                out.append(self.step(teacher))
                continue
            p = self.ask()
            if bool((p.score < stop_when_gain_below).all()):
                self.skip(p)  # not worth the teacher's time: the loop ends here
                break
            if p.situation is None:
                raise InputDataError("Learner.run: the source gave no situation to ask about")
            out.append(self.tell(p, teacher.label(p.situation)))
        return out

    def estimated_rate(self) -> Tensor:
        """The learner's estimate of its own test rate, from its posterior alone.

        The expected accuracy of its predictions over the reference situations:
        ``mean_r max(p_r, 1 - p_r)`` with ``p_r`` the probability that the symbol holds at
        reference ``r`` given the answers so far. No test labels are needed: this is the
        number a teacher can watch to decide when the symbol is good enough.

        Returns:
            The estimate, ``batch``.

        Raises:
            NotFittedError: Before the first label.
            InputDataError: Without references (the source gives none).
        """
        if not self._y:
            raise NotFittedError("Learner.estimated_rate(): no label yet")
        if self.X_ref is None:
            raise InputDataError("Learner.estimated_rate(): the learner has no references")
        p = self.model.predict_proba(self.X_ref)  # batch x K
        return torch.maximum(p, 1.0 - p).mean(-1)


def first_positive(learner: Learner, teacher: Teacher) -> Query:
    """Show the source's situations in its seeded order until the teacher says yes; tell it.

    The teacher's no's are not learned from and those situations stay in the source (the
    paper's learner starts from one situation where the symbol holds).

    Raises:
        NoPositiveError: If no situation the source shows is a yes.
    """
    asked = 0
    for offer in learner.source.initial(learner.generator):
        asked += 1
        if offer.situation is not None and teacher.label(offer.situation):
            return learner.tell(learner.show(offer), True)
    raise NoPositiveError(
        f"the teacher said no to all {asked} situations the source showed; show a situation "
        "where the symbol holds (Learner.show)"
    )
