"""Reading the dicts torchsym saves: ``torch.load(weights_only=True)`` and a format check.

A saved classifier (:meth:`~torchsym.models.gp_classifier.GPSymbolClassifier.save`) or symbol
is a plain ``dict`` of tensors, numbers and strings with a ``"format"`` entry
(``"torchsym.GPSymbolClassifier/1"``); loading it unpickles no code.
"""

from __future__ import annotations

import os
import pickle
from collections.abc import Callable
from typing import Any, TypeVar

import torch

from torchsym.errors import InputDataError

__all__ = ["load_state", "rebuilt"]

T = TypeVar("T")


def load_state(path: str | os.PathLike[str], fmt: str, what: str) -> dict[str, Any]:
    """Read a dict saved by torchsym (``weights_only``: no pickled code) and check its format.

    Args:
        path: The file.
        fmt: The expected ``"format"`` entry.
        what: What the file should hold, for the message.

    Returns:
        The dict.

    Raises:
        InputDataError: ``"{path}: not a saved {what}"`` for any other file (a ``ValueError``).
    """
    try:
        d = torch.load(path, weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, KeyError, ValueError) as e:
        raise InputDataError(f"{path}: not a saved {what} ({e})") from None
    if not isinstance(d, dict) or d.get("format") != fmt:
        raise InputDataError(f"{path}: not a saved {what}")
    return d


def rebuilt(path: str | os.PathLike[str], what: str, build: Callable[[], T]) -> T:
    """``build()``, with anything a damaged file makes it raise as one :class:`InputDataError`.

    A file can pass :func:`load_state` (a dict of the right format) and still hold values of
    the wrong type or shape; rebuilding the object from it then fails somewhere inside torch
    or GPyTorch. The caller gets ``"{path}: not a usable {what} (...)"`` instead.

    Args:
        path: The file, for the message.
        what: What it should hold.
        build: Builds the object from the file's contents.

    Returns:
        What ``build`` returns.

    Raises:
        InputDataError: For any error of ``build``, naming ``path``.
    """
    try:
        return build()
    except InputDataError as e:  # a setting out of range: say which file holds it
        msg = str(e)
        raise InputDataError(msg if msg.startswith(f"{path}:") else f"{path}: {msg}") from None
    except (KeyError, TypeError, ValueError, RuntimeError, IndexError, AttributeError) as e:
        raise InputDataError(f"{path}: not a usable {what} ({type(e).__name__}: {e})") from None
