"""Reading the dicts torchsym saves: ``torch.load(weights_only=True)`` and a format check.

A saved classifier (:meth:`~torchsym.models.gp_classifier.GPSymbolClassifier.save`) or symbol
is a plain ``dict`` of tensors, numbers and strings with a ``"format"`` entry
(``"torchsym.GPSymbolClassifier/1"``); loading it unpickles no code.
"""

from __future__ import annotations

import os
import pickle
from typing import Any

import torch

from torchsym.errors import InputDataError

__all__ = ["load_state"]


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
