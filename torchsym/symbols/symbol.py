"""Grounded relational symbols and the symbolic state of a scene.

A symbol ``sigma = (p, f)`` is a predicate ``p`` with an arity and a discriminative function
``f`` grounding it (paper, eq. 1): here a feature map (:mod:`torchsym.symbols.features`) and a
classifier (:class:`~torchsym.models.gp_classifier.GPSymbolClassifier`). The symbolic state of a scene is the
set of ground atoms ``p(o)`` whose probability exceeds 0.5, over every object (unary) or
ordered pair of distinct objects (binary): ``{"on(s1,b1)", "upright(c1)"}``.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
from collections.abc import Callable, Iterable

import torch
from torch import Tensor

from scenegen.scene import Scene
from torchsym.symbols.features import FeatureMap, Situation, feature_map
from torchsym.models.gp_classifier import GPSymbolClassifier, load_state

__all__ = ["Symbol", "symbolic_state"]

Domain = Callable[[Scene, tuple[str, ...]], bool]


@dataclasses.dataclass
class Symbol:
    """A predicate grounded by a classifier on features.

    Attributes:
        name: The predicate, e.g. ``"on"``.
        arity: 1 or 2.
        features: The feature map (its arity must match).
        classifier: The classifier (fitted before use).
        domain: Optional filter of the argument tuples the symbol applies to, e.g. only
            objects with a main axis for ``upright``; default: every object / ordered pair of
            distinct objects.
    """

    name: str
    arity: int
    features: FeatureMap
    classifier: GPSymbolClassifier
    domain: Domain | None = None

    def __post_init__(self) -> None:
        if self.arity not in (1, 2):
            raise ValueError(f"Symbol {self.name!r}: arity must be 1 or 2, got {self.arity}")
        if self.features.arity != self.arity:
            raise ValueError(
                f"Symbol {self.name!r} has arity {self.arity} but its feature map "
                f"{self.features.name!r} has arity {self.features.arity}"
            )

    def ground(self, scene: Scene) -> list[tuple[str, ...]]:
        """The argument tuples of this symbol in a scene."""
        names = scene.names
        combos: Iterable[tuple[str, ...]] = (
            ((n,) for n in names) if self.arity == 1 else itertools.permutations(names, 2)
        )
        return [a for a in combos if self.domain is None or self.domain(scene, a)]

    def probability(self, pool: list[Situation]) -> Tensor:
        """``P(p(o) | s)`` for each situation, shape ``N``."""
        if not pool:
            return torch.zeros(0, dtype=torch.float64)
        return self.classifier.predict_proba(self.features(pool))

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the symbol (name, arity, feature map name, fitted classifier) to a file."""
        torch.save(
            {
                "format": "torchsym.Symbol/1",
                "name": self.name,
                "arity": self.arity,
                "features": self.features.name,
                "classifier": self.classifier.state(),
            },
            path,
        )

    @classmethod
    def load(cls, path: str | os.PathLike[str], domain: Domain | None = None) -> Symbol:
        """Read a symbol written by :meth:`save` (``weights_only``: no pickled code).

        Its feature map must be registered under the saved name.

        Raises:
            ValueError: If the file is not a saved symbol.
        """
        d = load_state(path, "torchsym.Symbol/1", "torchsym Symbol")
        return cls(
            d["name"],
            int(d["arity"]),
            feature_map(d["features"]),
            GPSymbolClassifier.from_state(d["classifier"]),
            domain,
        )


def symbolic_state(scene: Scene, symbols: Iterable[Symbol], threshold: float = 0.5) -> set[str]:
    """The ground atoms that hold in a scene by the symbols' classifiers.

    Args:
        scene: The scene.
        symbols: Fitted symbols (unbatched classifiers).
        threshold: An atom holds when its probability exceeds this (0.5, paper eq. 1).

    Returns:
        The set of true atoms, e.g. ``{"on(s1,b1)", "upright(c1)"}``.
    """
    out: set[str] = set()
    for sym in symbols:
        args = sym.ground(scene)
        if not args:
            continue
        p = sym.probability([Situation(scene, a) for a in args])
        if p.dim() != 1:
            raise ValueError(
                f"symbolic_state: symbol {sym.name!r} has a batched classifier "
                f"(batch shape {tuple(p.shape[:-1])}); use one classifier per symbol"
            )
        for a, pi in zip(args, p.tolist(), strict=True):
            if pi > threshold:
                out.add(f"{sym.name}({','.join(a)})")
    return out
