"""``benchmarks/prada.py`` as a module: its worlds and the per-sequence reference sampler."""

import functools
import importlib.util
from pathlib import Path

_PATH = Path(__file__).resolve().parents[3] / "benchmarks" / "prada.py"


@functools.cache
def benchmark():
    """The benchmark script, loaded once."""
    spec = importlib.util.spec_from_file_location("prada_benchmark", _PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
