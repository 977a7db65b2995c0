"""Settings shared by the whole test session (the tests and the packages' doctests)."""

import os

import torch


def pytest_configure(config):
    """One torch thread per pytest-xdist worker.

    Each worker is a process of its own; with torch's default of one thread per core, two
    workers on two cores oversubscribe them (a calibration test took 1.4 s alone and 88 s so).
    """
    if os.environ.get("PYTEST_XDIST_WORKER"):
        torch.set_num_threads(1)
