"""The experiments' output folder: made once, written as results arrive.

Each experiment writes its rows as soon as they are done (``curves.csv`` per symbol and
strategy, experiment 2's ``builds.csv`` per query) and keeps ``config.json`` current, so an
interrupted run keeps what it finished.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from torch import Tensor

from torchsym.errors import InputDataError

if TYPE_CHECKING:
    from torchsym.experiments.units import Unit

__all__ = ["CURVE_COLUMNS", "CurveGroups", "append_curves", "output_folder", "write_json"]

CURVE_COLUMNS = ("symbol", "strategy", "query", "mean", "std", "runs")
"""The columns of ``curves.csv``, exactly."""


def output_folder(out: str | Path, caller: str, overwrite: bool = False) -> Path:
    """The output folder, made if missing; one that holds results only with ``overwrite``.

    With ``overwrite``, the old ``config.json`` goes first, so that a run killed before its
    own first write leaves no folder claiming a finished run it no longer holds.

    Args:
        out: The folder.
        caller: For the message.
        overwrite: Whether the results of an earlier run may be replaced.

    Raises:
        InputDataError: If the path exists and is not a folder, or holds files and
            ``overwrite`` is false.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputDataError(f"{caller}: output {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise InputDataError(
                f"{caller}: output folder {out} holds an earlier run; pass --overwrite "
                "(overwrite=True) to replace it, or choose another folder"
            )
        (out / "config.json").unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    return out


def append_curves(path: Path, symbol: str, strategy: str, rates: Tensor) -> None:
    """Append the mean and std over runs of ``rates`` (``(queries + 1) x R``) to curves.csv."""
    runs = rates.shape[-1]
    mean = rates.mean(-1)
    std = rates.std(-1) if runs > 1 else mean.new_zeros(mean.shape)
    with open(path, "a", encoding="utf-8") as f:
        for q in range(rates.shape[0]):
            f.write(f"{symbol},{strategy},{q},{mean[q]:.6f},{std[q]:.6f},{runs}\n")


def write_json(path: Path, obj: dict[str, Any]) -> None:
    """Write ``obj`` as JSON atomically (a temporary file, then a rename)."""
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)


class CurveGroups:
    """``curves.csv`` rows of each symbol and strategy, written once all its units are in.

    Args:
        path: The ``curves.csv`` (its header written by the caller).
        units: The experiment's units; ``params["symbol"]`` and ``params["strategy"]`` name
            each one's group.
    """

    def __init__(self, path: Path, units: Sequence[Unit]) -> None:
        self.path = path
        self.units: dict[tuple[str, str], int] = {}
        for u in units:
            group = (u.params["symbol"], u.params["strategy"])
            self.units[group] = self.units.get(group, 0) + 1
        self.rates: dict[tuple[str, str], list[Tensor]] = {}

    def add(self, unit: Unit, payload: Mapping[str, Any]) -> None:
        """Take one unit's ``payload["rates"]``: ``R_unit x (queries + 1)`` (or one run's).

        Args:
            unit: The unit (in the units' order).
            payload: Its rows: ``rates`` (nested lists) and their ``dtype`` (``"float64"``).
        """
        group = (unit.params["symbol"], unit.params["strategy"])
        rates = torch.tensor(payload["rates"], dtype=getattr(torch, payload["dtype"]))
        self.rates.setdefault(group, []).append(rates.reshape(-1, rates.shape[-1]))
        if len(self.rates[group]) == self.units[group]:
            append_curves(self.path, *group, torch.cat(self.rates.pop(group)).T)
