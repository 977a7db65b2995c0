"""Whether Ray is installed, and the mark that skips a test without it."""

import importlib.util

import pytest

HAS_RAY = importlib.util.find_spec("ray") is not None
needs_ray = pytest.mark.skipif(
    not HAS_RAY, reason="Ray is not installed: pip install torchsym[ray]"
)
