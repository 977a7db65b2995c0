"""The exceptions of :mod:`torchsym`: one root, built-in types as mixins.

Every error the package raises on purpose derives from :class:`TorchsymError`, so a caller can
catch the family (``except TorchsymError``) or the kind (``except KeyError``); the command line
prints any of them as one line. Modelled on ``botorch/exceptions/errors.py``.
"""

from __future__ import annotations

__all__ = [
    "InputDataError",
    "NotFittedError",
    "NumericalError",
    "PoolExhaustedError",
    "ProtocolError",
    "RelationalError",
    "TorchsymError",
    "UnknownLinkError",
    "UnknownStrategyError",
    "UnknownSymbolError",
]


class TorchsymError(Exception):
    """The root of torchsym's exceptions."""


class UnknownSymbolError(TorchsymError, KeyError):
    """A symbol that is not in the registry (:mod:`torchsym.symbols.registry`)."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it one plain line
        return str(self.args[0]) if self.args else ""


class UnknownStrategyError(TorchsymError, ValueError):
    """A strategy name that is not in the strategy registry (:mod:`torchsym.acquisition`)."""


class InputDataError(TorchsymError, ValueError):
    """Inputs of the wrong shape, dtype or values (the message names the argument)."""


class UnknownLinkError(InputDataError):
    """A model whose link (``Phi(f)`` or ``sigmoid(f)``) cannot be told, or a link name unknown."""


class NotFittedError(TorchsymError, RuntimeError):
    """A model or learner used before it has data (e.g. ``posterior`` before ``fit``)."""


class PoolExhaustedError(TorchsymError, RuntimeError):
    """A candidate source with nothing left to offer."""


class RelationalError(TorchsymError, ValueError):
    """A malformed atom, literal, state, transition, rule or belief (:mod:`torchsym.relational`).

    The message says where (``"transition 3, action: ..."``, ``"line 7: ..."``).
    """


class NumericalError(TorchsymError, RuntimeError):
    """A computation that cannot be done in floating point.

    E.g. a covariance that stays indefinite with the largest jitter.
    """


class ProtocolError(TorchsymError, RuntimeError):
    """A call out of order: e.g. a second ``ask`` before the last proposal was answered."""
