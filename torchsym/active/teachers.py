"""Teachers answer the robot's queries: is the symbol true in this situation?

:class:`Teacher` is the protocol (``label(situation) -> bool``). :class:`OracleTeacher` answers
with the geometric oracles of :mod:`scenegen.oracles` (the simulated teacher of the paper's
experiments); :class:`NoisyTeacher` flips another teacher's answers with probability ``p``,
for robustness studies.
"""

from __future__ import annotations

import random
from typing import Protocol, runtime_checkable

from scenegen.oracles import ORACLES
from torchsym.symbols.features import Situation

__all__ = ["NoisyTeacher", "OracleTeacher", "Teacher"]


@runtime_checkable
class Teacher(Protocol):
    """Something that labels situations for one symbol."""

    def label(self, situation: Situation) -> bool:
        """Whether the symbol holds in the situation."""
        ...


class OracleTeacher:
    """The simulated teacher: the symbol's geometric oracle.

    Args:
        symbol: A symbol with an oracle (``upright``, ``on``, ``close``, ``inside``).

    Raises:
        KeyError: If the symbol has no oracle.
    """

    def __init__(self, symbol: str) -> None:
        if symbol not in ORACLES:
            raise KeyError(f"no oracle for symbol {symbol!r}; known: {sorted(ORACLES)}")
        self.symbol = symbol
        self._oracle = ORACLES[symbol]
        self.queries = 0

    def label(self, situation: Situation) -> bool:
        """The oracle's answer (counts the queries asked)."""
        self.queries += 1
        return bool(self._oracle(situation.scene, *situation.args))


class NoisyTeacher:
    """Another teacher whose answers are flipped with probability ``p``.

    Args:
        teacher: The teacher to corrupt.
        p: Flip probability in [0, 1].
        seed: Seed of the flips.
    """

    def __init__(self, teacher: Teacher, p: float, seed: int = 0) -> None:
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"NoisyTeacher: p must be in [0, 1], got {p}")
        self.teacher = teacher
        self.p = p
        self._rng = random.Random(seed)

    def label(self, situation: Situation) -> bool:
        """The wrapped teacher's answer, flipped with probability ``p``."""
        y = self.teacher.label(situation)
        return (not y) if self._rng.random() < self.p else y
