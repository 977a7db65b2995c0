"""The symbolic state of a scene: the ground atoms that hold, by oracles or learned symbols.

One function for any grounding: :func:`symbolic_state` takes symbols by name (their geometric
oracle decides, :data:`~torchsym.symbols.registry.SYMBOLS`) or learned
:class:`~torchsym.symbols.Symbol` objects (their classifier decides, ``P > threshold``, paper
eq. 1), in any mix. :func:`ground_atoms` lists the argument tuples a symbol applies to.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from scenegen.scene import Scene
from torchsym.errors import InputDataError
from torchsym.symbols.features import Situation
from torchsym.symbols.registry import oracle_symbols, symbol_spec
from torchsym.symbols.symbol import Symbol, ground_args

__all__ = ["ground_atoms", "symbolic_state"]


def ground_atoms(scene: Scene, symbol: str | Symbol) -> Iterator[tuple[str, ...]]:
    """The argument tuples over which a symbol is defined in a scene.

    Args:
        scene: The scene.
        symbol: A registered symbol's name, or a :class:`~torchsym.symbols.Symbol`.

    Yields:
        Name tuples: single objects for unary symbols, ordered pairs of distinct objects for
        binary ones, skipping those outside the symbol's domain (``upright`` of a ball).

    Raises:
        UnknownSymbolError: For a name that is not registered.
    """
    if isinstance(symbol, Symbol):
        yield from symbol.ground(scene)
        return
    spec = symbol_spec(symbol)
    yield from ground_args(scene, spec.arity, spec.domain)


def symbolic_state(
    scene: Scene, symbols: Iterable[str | Symbol] | None = None, threshold: float = 0.5
) -> set[str]:
    """The ground atoms that hold in a scene.

    Args:
        scene: The scene.
        symbols: Symbols by name (the oracle decides) or learned symbols (their unbatched
            classifier decides); default: every registered symbol with an oracle.
        threshold: A learned atom holds when its probability exceeds this (0.5, paper eq. 1).

    Returns:
        The set of true atoms, e.g. ``{"on(s1,b1)", "upright(c1)"}``.

    Raises:
        UnknownSymbolError: For a name that is not registered, or has no oracle.
        InputDataError: For a learned symbol with a batched classifier.

    Example:
        >>> import numpy as np
        >>> from scenegen import Ball, Box, Scene, SceneObject
        >>> b = SceneObject("b1", Box((0.06, 0.06, 0.06)), np.array([0.0, 0.0, 0.03]))
        >>> s = SceneObject("s1", Ball(0.03), np.array([0.0, 0.0, 0.09]))
        >>> sorted(symbolic_state(Scene((b, s)), ["on", "close"]))
        ['close(b1,s1)', 'close(s1,b1)', 'on(s1,b1)']
    """
    if symbols is None:
        symbols = oracle_symbols()
    out: set[str] = set()
    for sym in symbols:
        args = list(ground_atoms(scene, sym))
        if not args:
            continue
        if isinstance(sym, Symbol):
            p = sym.probability([Situation(scene, a) for a in args])
            if p.dim() != 1:
                raise InputDataError(
                    f"symbolic_state: symbol {sym.name!r} has a batched classifier "
                    f"(batch shape {tuple(p.shape[:-1])}); use one classifier per symbol"
                )
            out.update(
                f"{sym.name}({','.join(a)})"
                for a, pi in zip(args, p.tolist(), strict=True)
                if pi > threshold
            )
        else:
            spec = symbol_spec(sym)
            out.update(f"{sym}({','.join(a)})" for a in args if spec.label(scene, a))
    return out
