"""Units: the independent pieces of an experiment, and the journal of the finished ones.

An experiment is a list of :class:`Unit` s (a block of runs of one symbol and strategy, one robot
run, one clean-up run), each computed by a :class:`UnitFunction`: a pure function of the unit's
parameters (its seed among them) that returns the unit's rows as a JSON object. Whatever runs
the units (an :class:`~torchsym.experiments.executors.Executor`: this process, a process pool,
a Ray cluster) and in whatever order they finish, the same parameters give the same rows, so
the outputs, assembled in the units' order, are the same bytes.

A finished unit counts once its record is in the folder's journal, ``DIR/units.jsonl``
(:class:`UnitJournal`): one JSON line per unit, written, flushed and fsynced as the unit
arrives. A rerun with ``resume`` reads the journal and computes only the units it lacks;
``config.json`` must then match the earlier run's (:func:`config_difference`).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

from torchsym.errors import InputDataError, TorchsymError

__all__ = [
    "JOURNAL",
    "VOLATILE_CONFIG_KEYS",
    "Unit",
    "UnitFunction",
    "UnitJournal",
    "UnitOutcome",
    "UnitsFailedError",
    "config_difference",
]

logger = logging.getLogger(__name__)

JOURNAL = "units.jsonl"
"""The journal's name in an experiment's output folder."""

VOLATILE_CONFIG_KEYS = frozenset(
    {"seconds", "threads", "workers", "executor", "address", "finished", "units", "failed"}
)
"""Keys of ``config.json`` that say how and how fast a run went, not what it computes: a
resumed run may differ in them."""


class UnitFunction(Protocol):
    """Computes one unit: a pure function of its parameters.

    It must be importable by name (a module-level function) so that a process pool or a Ray
    worker can run it, return only JSON types (``dict``, ``list``, ``str``, ``int``,
    ``float``, ``bool``, ``None``), and depend on nothing but ``params``: no global random
    state, no order of earlier units.
    """

    def __call__(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """The unit's rows.

        Args:
            params: The unit's parameters (:attr:`Unit.params`).

        Returns:
            A JSON object of the unit's results.
        """
        ...


@dataclasses.dataclass(frozen=True, kw_only=True)
class Unit:
    """One independent piece of an experiment.

    Attributes:
        key: Its name, unique in the experiment (``upright/global/runs0-999``); the journal
            and the error messages use it.
        params: Everything its function needs, JSON types only (the seed among them).
        cpus: The CPUs it uses: the executor runs it with this many torch threads and Ray
            reserves them.
    """

    key: str
    params: Mapping[str, Any]
    cpus: int = 1


@dataclasses.dataclass(frozen=True, kw_only=True)
class UnitOutcome:
    """A unit as an executor returns it: its rows, or why it failed.

    Attributes:
        key: :attr:`Unit.key`.
        payload: The function's JSON object; ``None`` when it failed.
        error: One line on the last failure (``None`` when it succeeded).
        attempts: How many times it was started (``0`` where the executor cannot tell: Ray
            retries on its own).
        seconds: The last attempt's time in the function.
        worker: Where it ran (``host:pid``).
    """

    key: str
    payload: dict[str, Any] | None
    error: str | None = None
    attempts: int = 1
    seconds: float = 0.0
    worker: str = ""

    @property
    def ok(self) -> bool:
        """Whether the unit succeeded."""
        return self.error is None


class UnitsFailedError(TorchsymError, RuntimeError):
    """Some units failed after their retries; the others finished and are kept."""


class UnitJournal:
    """``DIR/units.jsonl``: one line per finished unit, fsynced as it arrives.

    A line is ``{"key": ..., "params": ..., "payload": ..., "attempts": ..., "seconds": ...,
    "worker": ...}``. A line cut short by a kill (the last one) is dropped when the journal is
    read for a resume, and cut from the file before new lines follow it.

    Args:
        path: The journal file.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def start(self) -> None:
        """Begin an empty journal (a new run)."""
        with open(self.path, "w", encoding="utf-8") as f:
            os.fsync(f.fileno())

    def read(self, units: Mapping[str, Unit]) -> dict[str, dict[str, Any]]:
        """The finished units' records by key, checked against the experiment's units.

        Args:
            units: The experiment's units by key.

        Returns:
            Key -> the journal record of that unit.

        Raises:
            InputDataError: For a damaged line other than a torn last one, a unit the
                experiment does not have, or one whose parameters differ (naming the file
                and line).
        """
        if not self.path.exists():
            return {}
        data = self.path.read_bytes()
        good = data.rfind(b"\n") + 1
        if good < len(data):
            logger.warning(
                "%s: dropping a last line cut short (%d bytes)", self.path, len(data) - good
            )
            with open(self.path, "r+b") as f:
                f.truncate(good)
                os.fsync(f.fileno())
        done: dict[str, dict[str, Any]] = {}
        for n, line in enumerate(data[:good].decode("utf-8", "replace").splitlines(), 1):
            where = f"{self.path}:{n}"
            try:
                rec = json.loads(line)
            except (ValueError, RecursionError) as e:
                raise InputDataError(f"{where}: not a unit record ({e})") from None
            if not isinstance(rec, dict) or not isinstance(rec.get("key"), str):
                raise InputDataError(f"{where}: not a unit record (no key)")
            unit = units.get(rec["key"])
            if unit is None:
                raise InputDataError(f"{where}: unit {rec['key']!r} is not in this experiment")
            if rec.get("params") != json.loads(json.dumps(dict(unit.params))):
                raise InputDataError(f"{where}: unit {rec['key']!r} was run with other parameters")
            if not isinstance(rec.get("payload"), dict):
                raise InputDataError(f"{where}: unit {rec['key']!r} has no payload")
            done[rec["key"]] = rec
        return done

    def append(self, unit: Unit, outcome: UnitOutcome) -> None:
        """Append a finished unit's record: written, flushed and fsynced before returning."""
        rec = {
            "key": unit.key,
            "params": dict(unit.params),
            "payload": outcome.payload,
            "attempts": outcome.attempts,
            "seconds": round(outcome.seconds, 3),
            "worker": outcome.worker,
        }
        line = json.dumps(rec, separators=(",", ":")) + "\n"
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(line)
            f.flush()
            os.fsync(f.fileno())


def config_difference(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """The keys in which two experiment configurations differ, volatile ones aside.

    Args:
        old: The folder's ``config.json``.
        new: The configuration of the command being resumed.

    Returns:
        The differing keys, sorted (empty: the same experiment).
    """
    keys = (set(old) | set(new)) - VOLATILE_CONFIG_KEYS
    plain = json.loads(json.dumps({k: new.get(k) for k in keys}))
    return sorted(k for k in keys if old.get(k) != plain[k])
