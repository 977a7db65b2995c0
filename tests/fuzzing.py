"""Hypothesis strategies shared by the fuzz tests of every file the project reads.

Each fuzz test feeds a reader random inputs built from a *valid* example: byte-level damage
(flips, cuts, insertions, a line repeated), and JSON-level damage (a value replaced by one of
another type, a huge or non-finite number, deep nesting, a key removed). The property is the
same everywhere: the input loads, or the reader raises the package's own error naming the
file and the line; never an exception of another type.
"""

from __future__ import annotations

import json
import re
from typing import Any

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

FUZZ = settings(
    max_examples=120,
    deadline=None,
    derandomize=True,  # the same examples on every run: CI is bounded and repeatable
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)

ODD_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.sampled_from([1e300, -1e300, 1e-320, 0.0, -0.0, 2**63, "NaN", "Infinity", "", "x" * 300]),
    st.text(max_size=20),
    st.lists(st.integers(), max_size=3),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
    st.integers(min_value=50, max_value=5000).map(lambda n: f"__DEEP_{n}__"),
)
"""JSON values of every type, extremes included; ``__DEEP_n__`` becomes ``n`` nested arrays in
the text (deeper than Python's parser can build)."""


def _paths(value: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path to a value inside nested dicts and lists."""
    out = [prefix]
    if isinstance(value, dict):
        for k, v in value.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            out += _paths(v, (*prefix, i))
    return out


def _replace(value: Any, path: tuple, new: Any, delete: bool) -> Any:
    if not path:
        return new
    head, rest = path[0], path[1:]
    if isinstance(value, dict):
        copy = dict(value)
        if delete and not rest:
            copy.pop(head, None)
        else:
            copy[head] = _replace(value[head], rest, new, delete)
        return copy
    copy = list(value)
    copy[head] = _replace(value[head], rest, new, delete)
    return copy


@st.composite
def damaged_json(draw: st.DrawFn, valid: dict) -> str:
    """``valid`` with one value replaced by an odd one, or one key removed, as JSON text."""
    path = draw(st.sampled_from(_paths(valid)))
    delete = bool(path) and draw(st.booleans())
    value = _replace(valid, path, None if delete else draw(ODD_VALUES), delete)
    text = json.dumps(value, allow_nan=True)
    text = text.replace('"NaN"', "NaN").replace('"Infinity"', "Infinity")
    return re.sub(r'"__DEEP_(\d+)__"', lambda m: "[" * int(m[1]) + "]" * int(m[1]), text)


@st.composite
def damaged_bytes(draw: st.DrawFn, valid: bytes | str) -> bytes:
    """``valid`` with random byte-level damage: flips, a cut, an insertion, a repeated line."""
    data = bytearray(valid.encode() if isinstance(valid, str) else valid)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["flip", "cut", "insert", "repeat"]))
        if not data:
            break
        i = draw(st.integers(0, len(data) - 1))
        if kind == "flip":
            data[i] = draw(st.integers(0, 255))
        elif kind == "cut":
            del data[i : i + draw(st.integers(1, 40))]
        elif kind == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=20))
        else:
            lines = bytes(data).split(b"\n")
            j = draw(st.integers(0, len(lines) - 1))
            lines.insert(j, lines[j])
            data = bytearray(b"\n".join(lines))
    return bytes(data)
