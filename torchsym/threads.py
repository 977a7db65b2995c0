"""Torch threads for the commands: one by default, one per idle core for experiment 1.

The library never changes torch's thread count; the command line runs each command inside
:func:`torch_threads` with ``--threads`` or the command's default (``docs/performance.md``
has the measurements behind the defaults).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

__all__ = ["COMMAND_THREADS", "idle_cores", "torch_threads"]

COMMAND_THREADS = 1
"""The commands' torch threads unless ``--threads`` says otherwise.

On the 2-core development machine one thread was as fast as two or faster for every workload
of ``learn``, ``teach``, ``cleanup`` and the robot's planning, idle or busy (two were up to 58
times slower on a busy machine). Experiment 1's batched tensors are the exception: two threads
took 0.6-0.7 of the time on an idle machine and up to 2.7 times as long on a busy one, so
``torchsym experiment`` (without ``--robot``) takes :func:`idle_cores` instead."""


def idle_cores() -> int:
    """The cores not busy at the last minute's load average (at least 1).

    Returns:
        ``cores - load`` rounded, between 1 and the number of cores; 1 where the platform has
        no load average.
    """
    cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        return 1
    return max(1, min(cores, int(cores - load + 0.5)))


@contextlib.contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run torch on ``n`` threads inside the block (the count before comes back after it).

    With torch's default of one thread per core, ``torchsym learn``'s 20 queries on `on` took
    59 s on a 2-core machine busy with other jobs against 2.3 s on one thread, with the same
    answers, beliefs and rates (``on.queries.jsonl`` identical); one query of experiment 2 76 s
    against 6.6 s.

    Args:
        n: Threads; ``None`` leaves the count as it is.

    Yields:
        Nothing.
    """
    if n is None:
        yield
        return
    import torch  # here: the command line starts before torch is loaded

    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)
