"""Teachers answer the learner's questions: does the symbol hold in this situation?

:class:`~torchsym.active.base.Teacher` is the protocol (``label(situation) -> bool``).
:class:`OracleTeacher` answers with the symbol's geometric oracle (the simulated teacher of the
paper's experiments, from the registry); :class:`NoisyTeacher` flips another teacher's
answers with probability ``p``, for robustness studies. A person answers through
:mod:`torchsym.teach`.
"""

from __future__ import annotations

import random

from torchsym.active.base import Teacher
from torchsym.errors import InputDataError, UnknownSymbolError
from torchsym.symbols.features import Situation
from torchsym.symbols.registry import symbol_spec

__all__ = ["NoisyTeacher", "OracleTeacher", "Teacher"]


class OracleTeacher:
    """The simulated teacher: the symbol's geometric oracle.

    Args:
        symbol: A registered symbol with an oracle (``upright``, ``on``, ``close``, ``inside``).

    Raises:
        UnknownSymbolError: If the symbol is not registered or has no oracle.
    """

    def __init__(self, symbol: str) -> None:
        spec = symbol_spec(symbol)
        if not spec.has_oracle:
            raise UnknownSymbolError(f"symbol {symbol!r} has no oracle (a person teaches it)")
        self.symbol = symbol
        self._spec = spec
        self.queries = 0

    def label(self, situation: Situation) -> bool:
        """The oracle's answer (counts the queries asked)."""
        self.queries += 1
        return self._spec.label(situation.scene, situation.args)


class NoisyTeacher:
    """Another teacher whose answers are flipped with probability ``p``, each independently.

    A model told the rate (``GPSymbolClassifier(label_noise=p)``, :mod:`torchsym.models.noise`)
    expects exactly these answers.

    Args:
        teacher: The teacher to corrupt.
        p: Flip probability in [0, 1].
        seed: Seed of the flips.

    Attributes:
        flipped: Whether each answer so far was flipped, in the order given.

    Raises:
        InputDataError: For ``p`` outside [0, 1].
    """

    def __init__(self, teacher: Teacher, p: float, seed: int = 0) -> None:
        if not 0.0 <= p <= 1.0:
            raise InputDataError(f"NoisyTeacher: p must be in [0, 1], got {p}")
        self.teacher = teacher
        self.p = p
        self._rng = random.Random(seed)
        self.flipped: list[bool] = []

    def label(self, situation: Situation) -> bool:
        """The wrapped teacher's answer, flipped with probability ``p`` (recorded)."""
        y = self.teacher.label(situation)
        flip = self._rng.random() < self.p
        self.flipped.append(flip)
        return (not y) if flip else y
