"""A grounded relational symbol: a predicate, its feature map and its classifier.

A symbol ``sigma = (p, f)`` is a predicate ``p`` with an arity and a discriminative function
``f`` grounding it (paper, eq. 1): here a feature map (:mod:`torchsym.symbols.features`) and a
classifier (:class:`~torchsym.models.GPSymbolClassifier`), applied to every object (unary) or
ordered pair of distinct objects (binary) of a scene that its domain admits. The symbolic
state of a scene is :func:`torchsym.symbols.symbolic_state`.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
from collections.abc import Callable, Iterable

import torch
from torch import Tensor

from scenegen.scene import Scene
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.models.persistence import load_state, rebuilt
from torchsym.symbols.features import FeatureMap, Situation, feature_map

__all__ = ["Domain", "Symbol", "ground_args"]

Domain = Callable[[Scene, tuple[str, ...]], bool]
"""Whether a symbol applies to an argument tuple of a scene."""


def ground_args(scene: Scene, arity: int, domain: Domain | None = None) -> list[tuple[str, ...]]:
    """The argument tuples of a symbol of this arity in a scene.

    Args:
        scene: The scene.
        arity: 1 (every object) or 2 (every ordered pair of distinct objects).
        domain: Keeps only the tuples it says the symbol applies to (``None``: all).

    Returns:
        The tuples, in the scene's object order.
    """
    names = scene.names
    combos: Iterable[tuple[str, ...]] = (
        ((n,) for n in names) if arity == 1 else itertools.permutations(names, arity)
    )
    return [a for a in combos if domain is None or domain(scene, a)]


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
        """The argument tuples of this symbol in a scene (:func:`ground_args`)."""
        return ground_args(scene, self.arity, self.domain)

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
        return rebuilt(
            path,
            "torchsym Symbol",
            lambda: cls(
                d["name"],
                int(d["arity"]),
                feature_map(d["features"]),
                GPSymbolClassifier.from_state(d["classifier"]),
                domain,
            ),
        )
