"""Rewards of the planner: on ground states, and their expectation under beliefs.

:class:`Reward` is the protocol PRADA plans with: ``reward(state)`` on a closed-world state and
``reward.expected(beliefs, index)`` on ``N x A`` atom marginals. :class:`AtomCountReward` counts
true ground atoms (the clean-up reward: objects in the right tray); :class:`PatternReward` counts
the substitutions under which a pattern and its conditions hold.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from typing import Protocol, runtime_checkable

import torch

from torchsym.errors import InputDataError, RelationalError
from torchsym.relational.atoms import (
    Atom,
    Literal,
    State,
    is_variable,
    objects_of,
    parse_atom,
    parse_literal,
)
from torchsym.relational.prada.belief import AtomIndex

__all__ = ["AtomCountReward", "PatternReward", "Reward"]


@runtime_checkable
class Reward(Protocol):
    """A reward on ground states, with its expectation under factored beliefs.

    ``__call__`` is the real reward of a closed-world state; ``expected`` its expectation
    under independent atom marginals, used for planning.
    """

    def __call__(self, state: State) -> float:
        """The reward of a ground state."""
        ...

    def expected(self, beliefs: torch.Tensor, index: AtomIndex) -> torch.Tensor:
        """``N`` expected rewards of ``N x A`` atom beliefs over ``index``."""
        ...


class AtomCountReward:
    """``weight`` times the number of the given ground atoms that are true.

    Args:
        atoms: Ground atoms (``"inside(b1,t2)"``) to count.
        weight: Reward per true atom.

    Raises:
        RelationalError: If an atom is malformed or has a variable.
        InputDataError: If ``weight`` is not finite.

    Example:
        >>> r = AtomCountReward(["inside(b1,t1)", "inside(s1,t2)"])
        >>> r(frozenset({parse_atom("inside(b1,t1)")}))
        1.0
        >>> idx = AtomIndex([parse_atom("inside(b1,t1)"), parse_atom("ball(s1)")])
        >>> r.expected(torch.tensor([[0.25, 1.0], [1.0, 0.0]]), idx)
        tensor([0.2500, 1.0000])
    """

    def __init__(self, atoms: Iterable[str | Atom], weight: float = 1.0) -> None:
        if isinstance(atoms, (str, Atom)):
            atoms = [atoms]
        self.atoms: tuple[Atom, ...] = tuple(dict.fromkeys(parse_atom(a) for a in atoms))
        bad = [a for a in self.atoms if not a.ground]
        if bad:
            raise RelationalError(f"AtomCountReward: atom {bad[0]} has a variable")
        if not math.isfinite(weight):
            raise InputDataError(f"AtomCountReward: weight must be finite, got {weight}")
        self.weight = float(weight)

    def __call__(self, state: State) -> float:
        """``weight`` times the number of counted atoms in ``state``."""
        return self.weight * sum(1 for a in self.atoms if a in state)

    def expected(self, beliefs: torch.Tensor, index: AtomIndex) -> torch.Tensor:
        """Expected count (``N``) under ``N x A`` beliefs; unindexed atoms are false."""
        cols = [c for c in (index.get(a) for a in self.atoms) if c is not None]
        if not cols:
            return beliefs.new_zeros(beliefs.shape[0])
        sel = torch.tensor(cols, device=beliefs.device)
        return self.weight * beliefs.index_select(1, sel).sum(1)

    def __repr__(self) -> str:
        return f"AtomCountReward({[str(a) for a in self.atoms]}, weight={self.weight})"


class PatternReward:
    """``weight`` times the number of substitutions under which a pattern holds.

    Variables range injectively over the objects of the state (or the index); every literal
    of ``where`` must hold too. Under a belief the expectation is the sum over substitutions of
    the product of the literal beliefs.

    Args:
        pattern: An atom with variables, e.g. ``"inside(X,Y)"``.
        where: Further literals over the pattern's variables, e.g. ``["ball(X)", "blue(Y)"]``.
        weight: Reward per satisfying substitution.

    Example:
        >>> r = PatternReward("inside(X,Y)", where=["ball(X)", "blue(Y)"])
        >>> s = frozenset(map(parse_atom, ["ball(s1)", "blue(t2)", "inside(s1,t2)", "box(b1)",
        ...                                "inside(b1,t2)"]))
        >>> r(s)
        1.0
    """

    def __init__(
        self, pattern: str | Atom, where: Iterable[str | Literal] = (), weight: float = 1.0
    ) -> None:
        self.pattern = parse_atom(pattern)
        self.where: tuple[Literal, ...] = tuple(parse_literal(w) for w in where)
        self.variables: tuple[str, ...] = tuple(
            dict.fromkeys(
                v
                for a in (self.pattern, *(w.atom for w in self.where))
                for v in a.args
                if is_variable(v)
            )
        )
        pv = set(v for v in self.pattern.args if is_variable(v))
        extra = [v for v in self.variables if v not in pv]
        if extra:
            raise RelationalError(
                f"PatternReward: variable {extra[0]} of 'where' is not in the pattern "
                f"{self.pattern}"
            )
        self.weight = float(weight)
        self._memo: tuple[AtomIndex, torch.Tensor, torch.Tensor, torch.Tensor] | None = None

    def _substitutions(self, objects: Iterable[str]) -> Iterable[dict[str, str]]:
        objs = sorted(set(objects))
        for combo in itertools.permutations(objs, len(self.variables)):
            yield dict(zip(self.variables, combo, strict=True))

    def __call__(self, state: State) -> float:
        """``weight`` times the number of satisfying substitutions in ``state``."""
        n = 0
        for sigma in self._substitutions(objects_of(state)):
            if self.pattern.substitute(sigma) in state and all(
                w.substitute(sigma).holds(state) for w in self.where
            ):
                n += 1
        return self.weight * n

    def expected(self, beliefs: torch.Tensor, index: AtomIndex) -> torch.Tensor:
        """Expected number of satisfying substitutions (``N``) under ``N x A`` beliefs."""
        if self._memo is None or self._memo[0] is not index:
            rows: list[list[tuple[int, bool]]] = []
            for sigma in self._substitutions(objects_of(index.atoms)):
                c = index.get(self.pattern.substitute(sigma))
                if c is None:
                    continue
                row = [(c, True)]
                ok = True
                for w in self.where:
                    cw = index.get(w.atom.substitute(sigma))
                    if cw is None:
                        if w.positive:
                            ok = False
                            break
                        continue
                    row.append((cw, w.positive))
                if ok:
                    rows.append(row)
            width = max((len(r) for r in rows), default=1)
            cols = torch.zeros(len(rows), width, dtype=torch.long)
            neg = torch.zeros(len(rows), width)
            pad = torch.zeros(len(rows), width, dtype=torch.bool)
            for i, r in enumerate(rows):
                for j, (c, pos) in enumerate(r):
                    cols[i, j], neg[i, j] = c, 0.0 if pos else 1.0
                pad[i, len(r) :] = True
            self._memo = (index, cols, neg, pad)
        _, cols, neg, pad = self._memo
        if cols.shape[0] == 0:
            return beliefs.new_zeros(beliefs.shape[0])
        cols, neg, pad = (t.to(beliefs.device) for t in (cols, neg, pad))
        lit = beliefs[:, cols]  # N x rows x width
        lit = neg.to(lit.dtype) + (1.0 - 2.0 * neg.to(lit.dtype)) * lit
        lit = lit.masked_fill(pad, 1.0)
        return self.weight * lit.prod(-1).sum(-1)
