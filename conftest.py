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


def _missing(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is None


# the integrations' modules import their host library at the top: their doctests are collected
# only where the extra is installed (their tests skip with a reason otherwise)
collect_ignore = [
    path
    for path, extra in [
        ("torchsym/integrations/botorch.py", "botorch"),
        ("torchsym/integrations/skactiveml.py", "skactiveml"),
        ("torchsym/models/sklearn.py", "sklearn"),
        ("torchsym/models/adapt.py", "sklearn"),
    ]
    if _missing(extra)
]
