"""Unit functions and a conformance case for testing an experiment executor.

An :class:`~torchsym.experiments.executors.Executor` of one's own (a SLURM array, a Dask
cluster) must run each unit once, retry a unit that fails and report one that keeps failing
without stopping the others. :class:`ExecutorTestCase` checks that with the module-level unit
functions here (importable by any worker process):

* :func:`square_unit`: ``{"value": x ** 2}``.
* :func:`flaky_unit`: fails its first ``times`` attempts, by raising or by killing its own
  process (``os.kill(getpid(), SIGKILL)``: a worker dying mid-unit), counting the attempts in a
  file, then returns ``{"value": x ** 2}``.

Nothing here imports pytest.
"""

from __future__ import annotations

import os
import signal
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from torchsym.experiments.executors import Executor
from torchsym.experiments.units import Unit, UnitOutcome

__all__ = ["ExecutorTestCase", "attempts", "flaky_unit", "square_unit"]


def square_unit(params: Mapping[str, Any]) -> dict[str, Any]:
    """A unit of ``{"x": number}``: ``{"value": x ** 2}``."""
    return {"value": params["x"] ** 2}


def flaky_unit(params: Mapping[str, Any]) -> dict[str, Any]:
    """A unit that fails its first attempts.

    Args:
        params: ``x``, ``marker`` (a file: one line is appended per attempt), ``times`` (how
            many attempts fail) and ``how``: ``"raise"`` (a ``RuntimeError``) or ``"die"``
            (the process kills itself with SIGKILL, mid-unit).

    Returns:
        ``{"value": x ** 2}`` once ``times`` attempts have failed.

    Raises:
        RuntimeError: On a failing attempt with ``how="raise"``.
    """
    marker = Path(params["marker"])
    with open(marker, "a", encoding="utf-8") as f:
        f.write(f"{os.getpid()}\n")
    if attempts(marker) <= params["times"]:
        if params["how"] == "die":
            os.kill(os.getpid(), signal.SIGKILL)
        raise RuntimeError(f"flaky_unit: attempt {attempts(marker)} fails on purpose")
    return {"value": params["x"] ** 2}


def attempts(marker: str | Path) -> int:
    """How many times :func:`flaky_unit` was started with this marker file."""
    path = Path(marker)
    return len(path.read_text(encoding="utf-8").splitlines()) if path.exists() else 0


class ExecutorTestCase:
    """The :class:`~torchsym.experiments.executors.Executor` contract, as a test mixin.

    Subclass it in a pytest or unittest class and define :meth:`make_executor`; the
    ``test_*`` methods run small units through it. ``retries`` is how many times the executor
    retries a failing unit.
    """

    retries: int = 1

    def make_executor(self) -> Executor:
        """The executor under test."""
        raise NotImplementedError

    def _run(self, fn: Any, units: list[Unit]) -> dict[str, UnitOutcome]:
        started: list[str] = []
        outcomes = list(self.make_executor().run(fn, units, started.append))
        keys = [o.key for o in outcomes]
        if sorted(keys) != sorted(u.key for u in units):
            raise AssertionError(f"each unit must come back once, got {keys}")
        if sorted(set(started)) != sorted(u.key for u in units):
            raise AssertionError(f"each unit must be reported started, got {started}")
        return {o.key: o for o in outcomes}

    def test_every_unit_once_with_its_rows(self) -> None:
        """Every unit comes back once, with the rows of its function."""
        units = [Unit(key=f"u{i}", params={"x": i}) for i in range(5)]
        out = self._run(square_unit, units)
        for i in range(5):
            if not out[f"u{i}"].ok or out[f"u{i}"].payload != {"value": i * i}:
                raise AssertionError(f"unit u{i}: {out[f'u{i}']}")

    def test_a_failing_unit_is_retried_then_reported_and_the_others_go_on(self) -> None:
        """A unit failing ``retries`` times succeeds; one failing more is reported; others run."""
        with tempfile.TemporaryDirectory() as d:
            again = {"marker": f"{d}/again", "times": self.retries, "how": "raise"}
            never = {"marker": f"{d}/never", "times": self.retries + 1, "how": "raise"}
            units = [
                Unit(key="again", params={"x": 3, **again}),
                Unit(key="never", params={"x": 4, **never}),
                Unit(key="fine", params={"x": 5, "marker": f"{d}/f", "times": 0, "how": "raise"}),
            ]
            out = self._run(flaky_unit, units)
            if not out["again"].ok or out["again"].payload != {"value": 9}:
                raise AssertionError(f"a unit that fails {self.retries} times is retried: {out}")
            if out["never"].ok or "on purpose" not in (out["never"].error or ""):
                raise AssertionError(f"a unit that keeps failing is reported: {out['never']}")
            if out["fine"].payload != {"value": 25}:
                raise AssertionError(f"the other units go on: {out['fine']}")
            if attempts(f"{d}/never") != self.retries + 1:
                raise AssertionError(f"tries of a failing unit: {attempts(f'{d}/never')}")
