"""Running an experiment's units into its output folder: the journal, resuming, failures.

:func:`prepare_folder` opens the folder (a new run, or ``resume`` of the run it holds, whose
``config.json`` must match); :func:`run_units` hands the units the journal lacks to an
:class:`~torchsym.experiments.executors.Executor` and passes every unit's rows, the journal's
first, to the experiment's :class:`Assembler` **in the units' order**, whatever order they
finish in: the outputs are the same bytes for any executor, any number of workers, and a run
resumed any number of times. A unit that fails after its retries is written to
``DIR/failed.jsonl`` with its parameters; the others go on, and the run ends with
:class:`~torchsym.experiments.units.UnitsFailedError` (resuming tries the failed units again).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

from torchsym.errors import InputDataError
from torchsym.experiments.executors import Executor
from torchsym.experiments.output import output_folder, write_json
from torchsym.experiments.units import (
    JOURNAL,
    Unit,
    UnitFunction,
    UnitJournal,
    UnitOutcome,
    UnitsFailedError,
    config_difference,
)

__all__ = ["FAILED", "Assembler", "SweepProgress", "prepare_folder", "run_units"]

FAILED = "failed.jsonl"
"""The units that failed in the last run of a folder, one JSON line each (key, parameters,
error, attempts); removed by a run in which none fails."""


class Assembler(Protocol):
    """Writes an experiment's outputs from its units' rows, given in the units' order."""

    def start(self) -> None:
        """(Re)write the outputs empty: their headers."""
        ...

    def add(self, unit: Unit, payload: Mapping[str, Any]) -> None:
        """Write one unit's rows (called in the units' order, each unit once)."""
        ...

    def finish(self) -> None:
        """Write what needs every unit (the figures)."""
        ...


@dataclasses.dataclass(frozen=True, kw_only=True)
class SweepProgress:
    """Where a run of units stands.

    Attributes:
        done: Units finished (those the journal held at the start among them).
        running: Units started and not yet finished.
        failed: Units failed after their retries.
        total: All the experiment's units.
        resumed: Units the journal held at the start.
    """

    done: int
    running: int
    failed: int
    total: int
    resumed: int


def prepare_folder(
    out: str | Path,
    caller: str,
    config: dict[str, Any],
    *,
    resume: bool = False,
    overwrite: bool = False,
) -> Path:
    """Open an experiment's output folder and write its ``config.json`` (unfinished).

    Args:
        out: The folder.
        caller: For the messages.
        config: The experiment's configuration (``finished`` is set to false).
        resume: Continue the run the folder holds: its ``config.json`` must equal ``config``
            but for :data:`~torchsym.experiments.units.VOLATILE_CONFIG_KEYS`.
        overwrite: Replace the run the folder holds (refused otherwise).

    Returns:
        The folder.

    Raises:
        InputDataError: For ``resume`` with ``overwrite``, a folder without an earlier run to
            resume or with another configuration (naming the differing keys), or a folder
            that holds a run and neither flag.
    """
    config["finished"] = False
    if resume:
        if overwrite:
            raise InputDataError(f"{caller}: --resume and --overwrite exclude each other")
        out = Path(out)
        path = out / "config.json"
        if not path.is_file():
            raise InputDataError(f"{caller}: --resume: {out} holds no run to resume ({path})")
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (ValueError, OSError) as e:
            raise InputDataError(f"{caller}: --resume: {path}: unreadable ({e})") from None
        if not isinstance(old, dict):
            raise InputDataError(f"{caller}: --resume: {path}: not a configuration")
        diff = config_difference(old, config)
        if diff:
            said = ", ".join(f"{k} (was {old.get(k)!r}, now {config.get(k)!r})" for k in diff)
            raise InputDataError(f"{caller}: --resume: {path} differs in {said}")
        write_json(path, config)
        return out
    out = output_folder(out, caller, overwrite)
    write_json(out / "config.json", config)  # unfinished, before any result is cut
    UnitJournal(out / JOURNAL).start()
    (out / FAILED).unlink(missing_ok=True)
    return out


class _InOrder:
    """Hands rows to the assembler in the units' order, holding those that came early."""

    def __init__(self, units: Sequence[Unit], assembler: Assembler) -> None:
        self.units = units
        self.index = {u.key: i for i, u in enumerate(units)}
        self.assembler = assembler
        self.waiting: dict[int, Mapping[str, Any]] = {}
        self.next = 0

    def put(self, key: str, payload: Mapping[str, Any]) -> None:
        self.waiting[self.index[key]] = payload
        while self.next in self.waiting:
            self.assembler.add(self.units[self.next], self.waiting.pop(self.next))
            self.next += 1


def run_units(
    out: Path,
    config: dict[str, Any],
    units: Sequence[Unit],
    fn: UnitFunction,
    assembler: Assembler,
    executor: Executor,
    progress: Callable[[SweepProgress], None] | None = None,
) -> None:
    """Run the units the journal lacks and assemble every unit's rows into the outputs.

    Args:
        out: The folder :func:`prepare_folder` opened.
        config: Its configuration, updated in ``config.json`` after every unit (``units``:
            done and failed; ``seconds``: this run's wall time and the units' time) and
            ``finished`` at the end.
        units: Every unit of the experiment, in the order of its outputs.
        fn: Computes one unit.
        assembler: Writes the outputs.
        executor: Runs the units.
        progress: Told after every change.

    Raises:
        InputDataError: For units with the same key, or a journal that does not fit them.
        UnitsFailedError: When some units failed after their retries; every other one
            finished and is kept, and the message names the failed ones.
    """
    by_key = {u.key: u for u in units}
    if len(by_key) != len(units):
        raise InputDataError("run_units: units with the same key")
    journal = UnitJournal(out / JOURNAL)
    done = journal.read(by_key)
    feed = _InOrder(units, assembler)
    assembler.start()
    for unit in units:
        if unit.key in done:
            feed.put(unit.key, done[unit.key]["payload"])
    unit_seconds = sum(float(r.get("seconds", 0.0)) for r in done.values())
    todo = [u for u in units if u.key not in done]
    count = {"done": len(done), "running": 0, "failed": 0}
    failures: list[dict[str, Any]] = []

    def report() -> None:
        if progress is not None:
            progress(SweepProgress(total=len(units), resumed=len(done), **count))

    def started(key: str) -> None:
        count["running"] += 1
        report()

    t0 = time.perf_counter()
    report()
    outcome: UnitOutcome
    for outcome in executor.run(fn, todo, started):
        count["running"] = max(0, count["running"] - 1)
        unit = by_key[outcome.key]
        if outcome.ok and outcome.payload is not None:
            journal.append(unit, outcome)  # counts from here on
            feed.put(unit.key, outcome.payload)
            count["done"] += 1
            unit_seconds += outcome.seconds
        else:
            count["failed"] += 1
            failures.append(
                {
                    "key": unit.key,
                    "params": dict(unit.params),
                    "error": outcome.error,
                    "attempts": outcome.attempts,
                }
            )
            lines = "".join(json.dumps(f) + "\n" for f in failures)
            (out / FAILED).write_text(lines, encoding="utf-8")
        config["units"] = {"total": len(units), "done": count["done"], "failed": count["failed"]}
        config["seconds"] = {
            "wall": round(time.perf_counter() - t0, 2),
            "units": round(unit_seconds, 2),
        }
        write_json(out / "config.json", config)
        report()
    config["units"] = {"total": len(units), "done": count["done"], "failed": count["failed"]}
    if failures:
        config["failed"] = [f["key"] for f in failures]
        write_json(out / "config.json", config)
        first = failures[0]
        raise UnitsFailedError(
            f"{len(failures)} of {len(units)} units failed (first: {first['key']}: "
            f"{first['error']}); the {count['done']} others are kept in {out}; parameters in "
            f"{out / FAILED}; rerun with --resume to try the failed ones again"
        )
    (out / FAILED).unlink(missing_ok=True)
    config.pop("failed", None)
    assembler.finish()
    config["finished"] = True
    write_json(out / "config.json", config)
