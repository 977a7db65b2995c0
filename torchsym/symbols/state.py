"""Symbolic states: every symbol over every object or ordered pair of a scene.

A symbolic state is the set of true ground atoms, written ``pred(a,b)``, e.g.
``{"on(s1,b1)", "upright(c1)"}`` (closed world: what is not in the set is false). Here the
symbols are decided by the geometric oracles of :mod:`scenegen.oracles`, the teacher's ground
truth; learned symbols replace the oracles with classifiers and the same enumeration.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence

from scenegen.oracles import ORACLES
from scenegen.scene import Scene

__all__ = ["ground_atoms", "oracle_state"]


def ground_atoms(scene: Scene, symbol: str) -> Iterator[tuple[str, ...]]:
    """The argument tuples over which a symbol is defined in a scene.

    Args:
        scene: The scene.
        symbol: A symbol with an oracle (``upright``, ``close``, ``on``, ``inside``).

    Yields:
        Name tuples: single objects for unary symbols, ordered pairs of distinct objects for
        binary ones, skipping those for which the symbol is undefined (``upright`` of a ball).

    Raises:
        KeyError: If the symbol has no oracle.
    """
    if symbol not in ORACLES:
        raise KeyError(f"no oracle for symbol {symbol!r}; known: {sorted(ORACLES)}")
    oracle = ORACLES[symbol]
    names = scene.names
    combos = (
        ((n,) for n in names) if oracle.arity == 1 else itertools.permutations(names, oracle.arity)
    )
    for args in combos:
        if oracle.defined(scene, *args):
            yield tuple(args)


def oracle_state(scene: Scene, symbols: Sequence[str] | None = None) -> set[str]:
    """The symbolic state of a scene according to the oracles.

    Args:
        scene: The scene.
        symbols: Which symbols (default: all four).

    Returns:
        The true ground atoms, e.g. ``{"on(s1,b1)", "close(s1,b1)", "upright(c1)"}``.

    Example:
        >>> import numpy as np
        >>> from scenegen import Ball, Box, Scene, SceneObject
        >>> b = SceneObject("b1", Box((0.06, 0.06, 0.06)), np.array([0.0, 0.0, 0.03]))
        >>> s = SceneObject("s1", Ball(0.03), np.array([0.0, 0.0, 0.09]))
        >>> sorted(oracle_state(Scene((b, s))))
        ['close(b1,s1)', 'close(s1,b1)', 'on(s1,b1)']
    """
    out: set[str] = set()
    for sym in symbols if symbols is not None else sorted(ORACLES):
        oracle = ORACLES.get(sym)
        if oracle is None:
            raise KeyError(f"no oracle for symbol {sym!r}; known: {sorted(ORACLES)}")
        for args in ground_atoms(scene, sym):
            if oracle(scene, *args):
                out.add(f"{sym}({','.join(args)})")
    return out
