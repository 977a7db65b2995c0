"""The simulated candidate source: a bank of physically feasible situations (pool-based).

Paper, sec. 3.2 and 4.2: each query draws fresh candidates from a large bank of situations the
sampler made, and the chosen situation is asked about as it is (no robot builds it). A queried
(or skipped) situation leaves the bank. With ``runs=R`` the bank serves ``R`` independent runs
at once (``batch = (R,)``): each run has its own remaining bank and draws with its own
generator, exactly as ``R`` single banks would.

References (``"global"``, :meth:`SituationBank.reference`) are ``K`` situations of the bank or
of a separate sample (``reference_pool``). Drawn from the bank they stay in it by default
(``reference_draw="bank"``), so a reference can be among the candidates (with 100 candidates
and 100 references from a bank of 5000, two per query on average) and then scores its own
label entropy ``H(y_c) / K`` on top of its information about the others;
``reference_draw="held_out"`` takes them out of the bank, so that no candidate is ever a
reference. Over 200 runs of experiment 1 the two draws, and a separate sample, end within
0.001 of each other for every symbol and ``K`` (``docs/results/global-vs-local.md``).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Literal

import torch
from torch import Tensor

from torchsym.active.base import Generators, Offer
from torchsym.errors import InputDataError, PoolExhaustedError
from torchsym.symbols.features import Situation

__all__ = ["INITIAL_LIMIT", "ReferenceDraw", "SituationBank"]

ReferenceDraw = Literal["bank", "held_out"]
"""Where default references come from: ``"bank"`` (drawn from the bank and left in it) or
``"held_out"`` (drawn from the bank and taken out of it: never a candidate)."""

INITIAL_LIMIT = 1000
"""At most this many situations are shown while looking for a first positive."""


def _per_run(generator: Generators, runs: int | None) -> list[torch.Generator]:
    gens = [generator] if isinstance(generator, torch.Generator) else list(generator)
    want = 1 if runs is None else runs
    if len(gens) != want:
        raise InputDataError(f"SituationBank: {len(gens)} generator(s) for {want} run(s)")
    return gens


class SituationBank:
    """A bank of ``N`` situations as a :class:`~torchsym.active.base.CandidateSource`.

    Args:
        features: The situations' features, ``N x d``.
        situations: The situations themselves (what a teacher is asked about); optional for a
            batch of runs labelled by precomputed labels.
        runs: ``R`` independent runs (``batch = (R,)``), or ``None`` for one (``batch = ()``).
        candidates: Fresh candidates drawn per question from what is left of the bank;
            ``None`` scores the whole remaining bank.
        references: How many default references :meth:`reference` draws (``"global"``).
        reference_draw: ``"bank"`` (default): the references drawn from the bank stay in it;
            ``"held_out"``: they leave it (never candidates, nor a first example).
        reference_pool: Draw the references from these features instead, ``M x d`` (e.g. a
            separate sample of the test distribution); the bank is left whole.

    Raises:
        InputDataError: For an empty bank, features that are not ``N x d``, situations that
            do not match the features, an unknown ``reference_draw`` or a ``reference_pool``
            that is not ``M x d`` with the bank's ``d``.
    """

    def __init__(
        self,
        features: Tensor,
        situations: Sequence[Situation] | None = None,
        *,
        runs: int | None = None,
        candidates: int | None = 200,
        references: int = 200,
        reference_draw: ReferenceDraw = "bank",
        reference_pool: Tensor | None = None,
    ) -> None:
        if features.dim() != 2 or features.shape[0] == 0:
            raise InputDataError(
                f"SituationBank: features must be N x d with N >= 1, got {tuple(features.shape)}"
            )
        if situations is not None and len(situations) != features.shape[0]:
            raise InputDataError(
                f"SituationBank: {len(situations)} situations for {features.shape[0]} features"
            )
        if runs is not None and runs < 1:
            raise InputDataError(f"SituationBank: runs must be >= 1, got {runs}")
        if candidates is not None and candidates < 1:
            raise InputDataError(f"SituationBank: candidates must be >= 1, got {candidates}")
        if reference_draw not in ("bank", "held_out"):
            raise InputDataError(
                "SituationBank: reference_draw must be 'bank' or 'held_out', "
                f"got {reference_draw!r}"
            )
        if reference_pool is not None and (
            reference_pool.dim() != 2
            or reference_pool.shape[0] == 0
            or reference_pool.shape[1] != features.shape[1]
        ):
            raise InputDataError(
                f"SituationBank: reference_pool must be M x {features.shape[1]} with M >= 1, "
                f"got {tuple(reference_pool.shape)}"
            )
        self.X = features
        self.reference_draw: ReferenceDraw = reference_draw
        self.reference_pool = reference_pool
        self.situations = None if situations is None else list(situations)
        self.runs = runs
        self.candidates = candidates
        self.references = references
        shape = (features.shape[0],) if runs is None else (runs, features.shape[0])
        self.available = torch.ones(shape, dtype=torch.bool, device=features.device)

    @property
    def batch_shape(self) -> torch.Size:
        """``(R,)`` for ``R`` runs, ``()`` for one."""
        return torch.Size(() if self.runs is None else (self.runs,))

    def __len__(self) -> int:
        return self.X.shape[0]

    # ------------------------------------------------------------------ the protocol
    def draw(self, generator: Generators) -> tuple[Tensor, Tensor]:
        """Fresh candidates: ``candidates`` indices per run from what is left, ``batch x C``.

        Returns:
            ``(X, index)``: ``batch x C x d`` features and their bank indices ``batch x C``.

        Raises:
            PoolExhaustedError: If every situation has been asked about.
        """
        avail = self.available.reshape(-1, len(self))
        left = avail[0].nonzero().squeeze(-1)
        if len(left) == 0:
            raise PoolExhaustedError("every situation of the bank has been asked about")
        rows = []
        for r, g in enumerate(_per_run(generator, self.runs)):
            left = avail[r].nonzero().squeeze(-1)
            if self.candidates is not None and len(left) > self.candidates:
                pick = torch.randperm(len(left), generator=g)[: self.candidates]
                left = left[pick.to(left.device)]
            rows.append(left)
        index = rows[0] if self.runs is None else torch.stack(rows)
        return self.X[index], index

    def realise(self, handle: Tensor, best: Tensor) -> Offer:
        """The chosen candidate as it is: ``handle`` are the drawn indices, ``best`` ``batch``."""
        index = handle.gather(-1, best.unsqueeze(-1)).squeeze(-1)
        return self.offer(index)

    def offer(self, index: int | Tensor) -> Offer:
        """Situation ``index`` of the bank (one index per run, ``batch``).

        Raises:
            InputDataError: For an index of the wrong shape, outside the bank, or of a
                situation already asked about (or skipped).
        """
        index = torch.as_tensor(index, dtype=torch.long, device=self.available.device)
        if index.shape != self.batch_shape:
            raise InputDataError(
                f"SituationBank.offer: index has shape {tuple(index.shape)}, expected "
                f"{tuple(self.batch_shape)}"
            )
        if bool(((index < 0) | (index >= len(self))).any()):
            raise InputDataError(
                f"SituationBank.offer: index {index.tolist()} outside 0..{len(self) - 1}"
            )
        avail = self.available.reshape(-1, len(self))
        rows = torch.arange(avail.shape[0], device=avail.device)
        if not bool(avail[rows, index.reshape(-1)].all()):
            raise InputDataError(f"situation {index.tolist()} of the bank was already asked about")
        situation = None
        if self.situations is not None and self.runs is None:
            situation = self.situations[int(index)]
        return Offer(index=index, situation=situation, features=self.X[index])

    def initial(self, generator: Generators) -> Iterator[Offer]:
        """The bank in a seeded random order (at most :data:`INITIAL_LIMIT` situations).

        Raises:
            InputDataError: For a batch of runs (use :meth:`first_positive_index` with labels).
        """
        if self.runs is not None:
            raise InputDataError(
                "SituationBank.initial: a batch of runs finds its first positives with "
                "first_positive_index(generators, labels)"
            )
        g = _per_run(generator, None)[0]
        order = torch.randperm(len(self), generator=g).tolist()
        for i in order[:INITIAL_LIMIT]:
            if bool(self.available[i]):  # held-out references are not shown
                yield self.offer(i)

    def first_positive_index(self, generator: Generators, labels: Tensor) -> Tensor:
        """Per run the first situation of its seeded random order where ``labels`` is true.

        The same situation :meth:`initial` and a teacher answering ``labels`` find, per run;
        situations no longer in the bank (held-out references) are passed over.

        Args:
            generator: One generator per run.
            labels: The bank's labels, ``N`` (bool or {0, 1}).

        Returns:
            The indices, ``batch``.

        Raises:
            InputDataError: If no situation of the bank is labelled true.
        """
        pos = labels.to(dtype=torch.bool, device=self.available.device)
        if not bool(pos.any()):
            raise InputDataError("SituationBank: no situation of the bank is labelled true")
        avail = self.available.reshape(-1, len(self))
        out = []
        for r, g in enumerate(_per_run(generator, self.runs)):
            order = torch.randperm(len(self), generator=g).to(pos.device)
            ok = pos[order] & avail[r, order]
            if not bool(ok.any()):
                raise InputDataError("SituationBank: no situation left in the bank is true")
            out.append(order[ok.to(torch.uint8).argmax()])
        return out[0] if self.runs is None else torch.stack(out)

    def commit(self, offer: Offer, label: Tensor | None) -> None:
        """The situation leaves the bank, answered or skipped.

        Raises:
            InputDataError: If it was already asked about (or skipped).
        """
        index = offer.index
        avail = self.available.reshape(-1, len(self))
        rows = torch.arange(avail.shape[0], device=avail.device)
        flat = index.reshape(-1)
        if not bool(avail[rows, flat].all()):
            raise InputDataError(f"situation {index.tolist()} of the bank was already asked about")
        avail[rows, flat] = False

    def reference(self, generator: Generators, needed: bool = True) -> Tensor:
        """Default references: the first ``references`` of a seeded permutation, ``batch x K x d``.

        A permutation of ``reference_pool`` if one was given, else of the bank; drawn from the
        bank with ``reference_draw="held_out"`` they leave it (as if asked about). Drawn for
        every strategy (``needed`` is ignored), so that a run's generator and its bank are in
        the same state after its references whatever its strategy. Each call draws (and
        holds out) a new set.
        """
        pool = self.X if self.reference_pool is None else self.reference_pool
        k = min(self.references, len(pool))
        picks = [
            torch.randperm(len(pool), generator=g)[:k].to(pool.device)
            for g in _per_run(generator, self.runs)
        ]
        if self.reference_pool is None and self.reference_draw == "held_out":
            avail = self.available.reshape(-1, len(self))
            for r, pick in enumerate(picks):
                avail[r, pick.to(avail.device)] = False
        rows = [pool[pick] for pick in picks]
        return rows[0] if self.runs is None else torch.stack(rows)

    def exhausted(self) -> bool:
        """Whether nothing is left to draw."""
        return not bool(self.available.any())
