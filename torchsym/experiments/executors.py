"""Executors: what runs an experiment's units, in this process, a process pool, or on Ray.

The seam is :class:`Executor`: given a :class:`~torchsym.experiments.units.UnitFunction` and
units, it yields each unit's :class:`~torchsym.experiments.units.UnitOutcome` as it finishes
(in any order), retrying a unit that raises or whose worker dies, and reporting one that keeps
failing instead of stopping the others. Each unit runs with
``Unit.cpus`` torch threads.

- :class:`LocalExecutor`: ``workers=1`` runs the units one after the other in this process;
  ``workers=N`` in a pool of ``N`` processes (started with ``spawn``: torch's threads do not
  survive a ``fork``), each unit with at most its share of the cores as threads. A unit is
  tried at most ``1 + retries`` times (one retry by default). A worker that dies (a segfault,
  the OOM killer) breaks the pool, which is made anew; the units that were running in it are
  then run one at a time, so that only the one whose own worker dies is charged a try and
  the others finish.
- :class:`RayExecutor` (the ``torchsym[ray]`` extra, Ray 2.x): one Ray task per unit with
  ``num_cpus=unit.cpus``, ``max_retries`` for dead workers and raised errors alike; it
  connects to ``address`` (``auto``: a running cluster, ``ray://HOST:PORT``: a remote one) or
  starts a local instance. Ray is imported only when this executor is made.

:func:`make_executor` makes one by name (``torchsym experiment --executor local|ray``).
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import multiprocessing
import os
import socket
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any, Literal, Protocol

from torchsym.errors import InputDataError
from torchsym.experiments.units import Unit, UnitFunction, UnitOutcome
from torchsym.threads import torch_threads

__all__ = [
    "EXECUTORS",
    "Executor",
    "ExecutorName",
    "LocalExecutor",
    "RayExecutor",
    "make_executor",
    "run_unit",
]

logger = logging.getLogger(__name__)

ExecutorName = Literal["local", "ray"]
EXECUTORS: tuple[ExecutorName, ...] = ("local", "ray")
"""The executors :func:`make_executor` knows."""

Started = Callable[[str], None]
"""Called with a unit's key when an executor starts it (for the progress bar's running count)."""


class Executor(Protocol):
    """Runs units and yields their outcomes as they finish."""

    name: ExecutorName

    @property
    def in_process(self) -> bool:
        """Whether units run in this process (so their function may close over live objects)."""
        ...

    def run(
        self, fn: UnitFunction, units: Sequence[Unit], started: Started | None = None
    ) -> Iterator[UnitOutcome]:
        """Run ``units`` with ``fn``; yield each outcome once, as it finishes.

        Args:
            fn: The unit function (module-level, so that other processes can import it).
            units: The units to run.
            started: Told each unit's key when it starts.

        Yields:
            One :class:`UnitOutcome` per unit, successful or failed after its retries.
        """
        ...


def _worker() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _one_line(e: BaseException) -> str:
    text = str(e).strip().splitlines()
    return f"{type(e).__name__}: {text[0] if text else ''}".rstrip(": ")


def run_unit(
    fn: UnitFunction, params: Mapping[str, Any], cpus: int
) -> tuple[dict[str, Any], float, str]:
    """Run one unit with ``cpus`` torch threads: what every executor's worker calls.

    Returns:
        ``(payload, seconds, worker)``.
    """
    t0 = time.perf_counter()
    with torch_threads(cpus):
        payload = fn(params)
    return payload, time.perf_counter() - t0, _worker()


class LocalExecutor:
    """Units in this process (``workers=1``) or in a pool of ``workers`` processes.

    Args:
        workers: Processes; ``1`` runs every unit here, one after the other.
        retries: Tries after the first for a unit that raises or whose worker dies.
    """

    name: ExecutorName = "local"

    def __init__(self, workers: int = 1, retries: int = 1) -> None:
        if workers < 1 or retries < 0:
            raise InputDataError(
                f"LocalExecutor: workers must be >= 1 and retries >= 0, got {workers}, {retries}"
            )
        self.workers = workers
        self.retries = retries

    @property
    def in_process(self) -> bool:
        """Whether units run in this process (``workers == 1``)."""
        return self.workers == 1

    @property
    def _share(self) -> int:
        """A pool worker's torch threads at most: its share of the cores."""
        return max(1, (os.cpu_count() or 1) // self.workers)

    def run(
        self, fn: UnitFunction, units: Sequence[Unit], started: Started | None = None
    ) -> Iterator[UnitOutcome]:
        """See :meth:`Executor.run`."""
        if self.in_process:
            yield from self._here(fn, units, started)
        else:
            yield from self._pool(fn, units, started)

    def _here(
        self, fn: UnitFunction, units: Sequence[Unit], started: Started | None
    ) -> Iterator[UnitOutcome]:
        for unit in units:
            if started is not None:
                started(unit.key)
            for attempt in range(1, self.retries + 2):
                t0 = time.perf_counter()
                try:
                    payload, seconds, worker = run_unit(fn, unit.params, unit.cpus)
                except Exception as e:  # a unit's failure is reported, not raised
                    logger.warning("unit %s failed (try %d): %s", unit.key, attempt, _one_line(e))
                    error = _one_line(e)
                    seconds = time.perf_counter() - t0
                    continue
                yield UnitOutcome(
                    key=unit.key, payload=payload, attempts=attempt, seconds=seconds, worker=worker
                )
                break
            else:
                yield UnitOutcome(
                    key=unit.key, payload=None, error=error, attempts=attempt, seconds=seconds
                )

    def _pool(
        self, fn: UnitFunction, units: Sequence[Unit], started: Started | None
    ) -> Iterator[UnitOutcome]:
        queue = list(reversed(units))  # pop() from the end: the units' order
        suspects: list[Unit] = []  # in flight when a pool broke: each runs alone next
        runs: dict[str, int] = {}  # times started
        charged: dict[str, int] = {}  # tries it failed on its own (the retry budget)
        running: dict[cf.Future, Unit] = {}
        pool = self._new_pool()
        try:
            while queue or suspects or running:
                for unit in self._next(queue, suspects, len(running)):
                    runs[unit.key] = runs.get(unit.key, 0) + 1
                    threads = min(unit.cpus, self._share)
                    running[pool.submit(run_unit, fn, unit.params, threads)] = unit
                    if started is not None and runs[unit.key] == 1:
                        started(unit.key)
                alone = len(running) == 1
                finished, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                broken: list[Unit] = []
                for fut in finished:
                    unit = running.pop(fut)
                    try:
                        payload, seconds, worker = fut.result()
                    except cf.process.BrokenProcessPool:
                        broken.append(unit)
                        continue
                    except Exception as e:  # reported, not raised
                        outcome = self._retry(unit, runs, charged, _one_line(e), queue)
                    else:
                        outcome = UnitOutcome(
                            key=unit.key,
                            payload=payload,
                            attempts=runs[unit.key],
                            seconds=seconds,
                            worker=worker,
                        )
                    if outcome is not None:
                        yield outcome
                if not broken:
                    continue
                broken += running.values()  # the pool is gone: so is what ran in it
                running.clear()
                pool.shutdown(wait=False, cancel_futures=True)
                pool = self._new_pool()
                if alone:  # it ran alone: its own worker died
                    outcome = self._retry(broken[0], runs, charged, "its worker died", suspects)
                    if outcome is not None:
                        yield outcome
                else:  # any of them may have killed the pool: none is charged a try
                    suspects += broken
        finally:
            pool.shutdown(wait=False, cancel_futures=True)

    def _next(self, queue: list[Unit], suspects: list[Unit], running: int) -> list[Unit]:
        """The units to start now: a suspect alone in an empty pool, else fill the pool."""
        if suspects:
            return [suspects.pop(0)] if running == 0 else []
        n = min(len(queue), self.workers - running)
        return [queue.pop() for _ in range(n)]

    def _retry(
        self,
        unit: Unit,
        runs: dict[str, int],
        charged: dict[str, int],
        error: str,
        queue: list[Unit],
    ) -> UnitOutcome | None:
        """Charge ``unit`` a failed try: back in ``queue``, or its failure past the retries."""
        charged[unit.key] = charged.get(unit.key, 0) + 1
        logger.warning("unit %s failed (try %d): %s", unit.key, charged[unit.key], error)
        if charged[unit.key] <= self.retries:
            queue.append(unit)  # next to start
            return None
        return UnitOutcome(key=unit.key, payload=None, error=error, attempts=runs[unit.key])

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"))


class RayExecutor:
    """One Ray task per unit, on a running cluster or a local instance.

    Args:
        address: ``None`` starts a local instance (or uses ``RAY_ADDRESS``); ``auto`` joins
            the cluster running on this machine (``ray start --head``); ``ray://HOST:PORT`` a
            remote one through Ray Client.
        max_retries: Ray's retries of a task whose worker dies or that raises.
        init: More keyword arguments of ``ray.init`` (``num_cpus`` for a local instance...).

    Raises:
        InputDataError: If Ray is not installed (``pip install torchsym[ray]``).
    """

    name: ExecutorName = "ray"

    def __init__(
        self,
        address: str | None = None,
        max_retries: int = 2,
        init: Mapping[str, Any] | None = None,
    ) -> None:
        try:
            import ray
        except ImportError:
            raise InputDataError("--executor ray needs Ray: pip install 'torchsym[ray]'") from None
        if max_retries < 0:
            raise InputDataError(f"RayExecutor: max_retries must be >= 0, got {max_retries}")
        self._ray = ray
        self.address = address
        self.max_retries = max_retries
        self.init = dict(init or {})

    @property
    def in_process(self) -> bool:
        """Never: Ray runs units in its workers."""
        return False

    def run(
        self, fn: UnitFunction, units: Sequence[Unit], started: Started | None = None
    ) -> Iterator[UnitOutcome]:
        """See :meth:`Executor.run`; a local instance this call started is shut down after."""
        ray = self._ray
        ours = not ray.is_initialized()
        if ours:
            ray.init(
                address=self.address,
                include_dashboard=False,
                logging_level=logging.WARNING,
                log_to_driver=False,
                **self.init,
            )
        task = ray.remote(max_retries=self.max_retries, retry_exceptions=True)(run_unit)
        fn_ref = ray.put(fn)
        queue = list(reversed(units))
        running: dict[Any, Unit] = {}
        try:
            while queue or running:
                cpus = int(ray.cluster_resources().get("CPU", 1))
                while queue and sum(u.cpus for u in running.values()) < max(cpus, 1):
                    unit = queue.pop()
                    ref = task.options(num_cpus=unit.cpus).remote(fn_ref, unit.params, unit.cpus)
                    running[ref] = unit
                    if started is not None:
                        started(unit.key)
                done, _ = ray.wait(list(running), num_returns=1)
                for ref in done:
                    unit = running.pop(ref)
                    try:
                        payload, seconds, worker = ray.get(ref)
                    except ray.exceptions.RayError as e:
                        cause = getattr(e, "cause", None)
                        yield UnitOutcome(
                            key=unit.key,
                            payload=None,
                            error=_one_line(cause if cause is not None else e),
                            attempts=0,
                        )
                    else:
                        yield UnitOutcome(
                            key=unit.key,
                            payload=payload,
                            attempts=0,
                            seconds=seconds,
                            worker=worker,
                        )
        finally:
            for ref in running:
                ray.cancel(ref, force=True)
            if ours:
                ray.shutdown()


def make_executor(
    name: ExecutorName, workers: int = 1, address: str | None = None
) -> LocalExecutor | RayExecutor:
    """The executor of ``torchsym experiment --executor NAME``.

    Args:
        name: ``local`` or ``ray``.
        workers: The local executor's processes.
        address: The Ray cluster (:class:`RayExecutor`).

    Raises:
        InputDataError: For an unknown name, ``workers`` with Ray, an ``address`` without it, or
            Ray not installed.
    """
    if name == "local":
        if address is not None:
            raise InputDataError("--address is for --executor ray")
        return LocalExecutor(workers)
    if name == "ray":
        if workers != 1:
            raise InputDataError("--workers is for --executor local (Ray schedules by cpus)")
        return RayExecutor(address)
    raise InputDataError(f"unknown executor {name!r}; executors: {', '.join(EXECUTORS)}")
