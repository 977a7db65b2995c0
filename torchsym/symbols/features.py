"""Feature maps: from situations (a scene and the arguments of a symbol) to tensors.

Following eq. (1) of the paper, a unary symbol sees the object features ``x_X`` and a binary
symbol the concatenation ``(x_X, x_Y, x_XY)``:

- object features ``x_X`` (6): centre ``(x, y, z)``, size (the largest extent), and the sine
  and cosine of the tilt of the main axis from the vertical (objects without a main axis,
  balls, cubes and trays, count as untilted);
- pair features ``x_XY`` (6): centre difference ``x_X - x_Y`` (3), centre distance, size
  difference, and the sine of the angle between the two main axes.

Every map carries a fixed, documented standardisation (``loc`` and ``scale`` per dimension,
from the geometry of the table and the objects, never estimated from data): the classifier
sees ``(x - loc) / scale``, of order one. :data:`OBJECT_SCALE` and :data:`PAIR_SCALE` give
the numbers.

A pool converts to one ``N x d`` tensor in one call: the objects' raw properties are read once
(one pass over the objects), the features are computed by batched tensor operations.
User maps register with :func:`register_feature_map` and are found by name.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Sequence

import numpy as np
import torch
from torch import Tensor

from scenegen.scene import Scene, SceneObject

__all__ = [
    "OBJECT_FEATURES",
    "OBJECT_SCALE",
    "PAIR_FEATURES",
    "PAIR_SCALE",
    "FeatureMap",
    "Situation",
    "feature_map",
    "object_properties",
    "register_feature_map",
    "registered_feature_maps",
    "situations",
]


@dataclasses.dataclass(frozen=True)
class Situation:
    """A scene and the argument objects of one symbol, e.g. ``on(b1, s2)`` in ``scene``.

    Attributes:
        scene: The scene.
        args: Object names, as many as the symbol's arity.
    """

    scene: Scene
    args: tuple[str, ...]

    def __post_init__(self) -> None:
        for a in self.args:
            if a not in self.scene:
                raise KeyError(
                    f"Situation: no object {a!r} in the scene (names: {self.scene.names})"
                )


def situations(scenes: Iterable[Scene]) -> list[Situation]:
    """The situations the scenes were made for (each scene's ``query``).

    Raises:
        ValueError: If a scene has no query (naming its index).
    """
    out = []
    for i, s in enumerate(scenes):
        if s.query is None:
            raise ValueError(f"situations(): scene {i} has no query")
        out.append(Situation(s, tuple(s.query.args)))
    return out


OBJECT_FEATURES = ("x", "y", "z", "size", "sin_tilt", "cos_tilt")
PAIR_FEATURES = ("dx", "dy", "dz", "distance", "dsize", "sin_axes")

OBJECT_SCALE = {
    "loc": (0.0, 0.0, 0.05, 0.1, 0.5, 0.5),
    "scale": (0.3, 0.3, 0.05, 0.05, 0.5, 0.5),
}
"""Standardisation of the object features: positions over the usable table (about +-0.5 m,
scale 0.3 m), heights around a resting object's centre (5 +- 5 cm), sizes around 10 +- 5 cm,
sine and cosine mapped from [0, 1] to [-1, 1]."""

PAIR_SCALE = {
    "loc": (0.0, 0.0, 0.0, 0.15, 0.0, 0.5),
    "scale": (0.1, 0.1, 0.05, 0.1, 0.05, 0.5),
}
"""Standardisation of the pair features: horizontal offsets on a 10 cm scale, vertical on
5 cm (one object height), distance around the 15 cm of ``close``, size differences on 5 cm."""


def object_properties(objs: Sequence[SceneObject]) -> tuple[Tensor, Tensor, Tensor]:
    """Raw properties of objects: centres, sizes and main axes.

    Args:
        objs: ``M`` objects.

    Returns:
        ``(centre, size, axis)`` of shapes ``M x 3``, ``M`` and ``M x 3`` (float64); the axis is
        the unit main axis, or ``(0, 0, 1)`` where the object has none.
    """
    m = len(objs)
    centre = np.empty((m, 3))
    size = np.empty(m)
    axis = np.empty((m, 3))
    for i, o in enumerate(objs):
        centre[i] = o.position
        size[i] = 2.0 * float(np.max(o.shape.half_extents()))
        a = o.main_axis()
        axis[i] = (0.0, 0.0, 1.0) if a is None else a
    return torch.from_numpy(centre), torch.from_numpy(size), torch.from_numpy(axis)


def _object_block(centre: Tensor, size: Tensor, axis: Tensor) -> Tensor:
    cos_t = axis[..., 2].abs().clamp(max=1.0)
    sin_t = (1.0 - cos_t**2).clamp(min=0.0).sqrt()
    return torch.cat([centre, size[..., None], sin_t[..., None], cos_t[..., None]], dim=-1)


def _pair_block(c1: Tensor, s1: Tensor, a1: Tensor, c2: Tensor, s2: Tensor, a2: Tensor) -> Tensor:
    d = c1 - c2
    dist = d.norm(dim=-1, keepdim=True)
    sin_axes = torch.linalg.cross(a1, a2).norm(dim=-1, keepdim=True).clamp(max=1.0)
    return torch.cat([d, dist, (s1 - s2)[..., None], sin_axes], dim=-1)


@dataclasses.dataclass(frozen=True)
class FeatureMap:
    """A map from situations to standardised feature vectors.

    Attributes:
        name: Registry name.
        arity: How many objects a situation has (1 or 2).
        names: One name per feature dimension (``d`` of them).
        loc: Offset per dimension, shape ``d``.
        scale: Scale per dimension, shape ``d``.
        raw: ``raw(centre, size, axis) -> N x d`` from stacked properties of shape
            ``N x arity x 3``, ``N x arity`` and ``N x arity x 3``.
    """

    name: str
    arity: int
    names: tuple[str, ...]
    loc: tuple[float, ...]
    scale: tuple[float, ...]
    raw: Callable[[Tensor, Tensor, Tensor], Tensor]

    @property
    def dim(self) -> int:
        """The feature dimension ``d``."""
        return len(self.names)

    def __call__(
        self,
        pool: Sequence[Situation],
        dtype: torch.dtype = torch.float64,
        standardize: bool = True,
    ) -> Tensor:
        """Features of a pool of situations.

        Args:
            pool: ``N`` situations, each with ``arity`` arguments.
            dtype: Output dtype.
            standardize: Apply ``(x - loc) / scale`` (the classifier's input); else raw units.

        Returns:
            Features, shape ``N x d``.

        Raises:
            ValueError: If a situation has the wrong number of arguments (naming its index).
        """
        objs = []
        for i, s in enumerate(pool):
            if len(s.args) != self.arity:
                raise ValueError(
                    f"feature map {self.name!r} takes {self.arity} argument(s); situation {i} "
                    f"has {len(s.args)}: {list(s.args)}"
                )
            objs.extend(s.scene[a] for a in s.args)
        n = len(pool)
        if n == 0:
            return torch.zeros(0, self.dim, dtype=dtype)
        centre, size, axis = object_properties(objs)
        x = self.raw(
            centre.reshape(n, self.arity, 3),
            size.reshape(n, self.arity),
            axis.reshape(n, self.arity, 3),
        )
        if x.shape != (n, self.dim):
            raise ValueError(
                f"feature map {self.name!r}: raw() returned shape {tuple(x.shape)}, "
                f"expected {(n, self.dim)}"
            )
        if standardize:
            x = (x - torch.tensor(self.loc, dtype=x.dtype)) / torch.tensor(
                self.scale, dtype=x.dtype
            )
        return x.to(dtype)

    def scene_features(self, scene: Scene, args: Sequence[tuple[str, ...]]) -> Tensor:
        """Features of several argument tuples in one scene, shape ``len(args) x d``."""
        return self([Situation(scene, tuple(a)) for a in args])


def _unary(centre: Tensor, size: Tensor, axis: Tensor) -> Tensor:
    return _object_block(centre[:, 0], size[:, 0], axis[:, 0])


def _binary(centre: Tensor, size: Tensor, axis: Tensor) -> Tensor:
    x1 = _object_block(centre[:, 0], size[:, 0], axis[:, 0])
    x2 = _object_block(centre[:, 1], size[:, 1], axis[:, 1])
    x12 = _pair_block(centre[:, 0], size[:, 0], axis[:, 0], centre[:, 1], size[:, 1], axis[:, 1])
    return torch.cat([x1, x2, x12], dim=-1)


_REGISTRY: dict[str, FeatureMap] = {}


def register_feature_map(fmap: FeatureMap, overwrite: bool = False) -> FeatureMap:
    """Make a feature map available by name (:func:`feature_map`).

    Raises:
        ValueError: If the name is taken (and ``overwrite`` is false) or the map is malformed.
    """
    if fmap.name in _REGISTRY and not overwrite:
        raise ValueError(f"a feature map named {fmap.name!r} is already registered")
    if not (len(fmap.names) == len(fmap.loc) == len(fmap.scale)):
        raise ValueError(f"feature map {fmap.name!r}: names, loc and scale differ in length")
    if any(s <= 0 for s in fmap.scale):
        raise ValueError(f"feature map {fmap.name!r}: every scale must be positive")
    _REGISTRY[fmap.name] = fmap
    return fmap


def feature_map(name: str) -> FeatureMap:
    """The registered feature map of this name (``unary`` and ``binary`` are built in).

    Raises:
        KeyError: Naming the known maps.
    """
    if name not in _REGISTRY:
        raise KeyError(f"no feature map {name!r}; registered: {sorted(_REGISTRY)}")
    return _REGISTRY[name]


def registered_feature_maps() -> list[str]:
    """Names of the registered feature maps."""
    return sorted(_REGISTRY)


register_feature_map(
    FeatureMap("unary", 1, OBJECT_FEATURES, OBJECT_SCALE["loc"], OBJECT_SCALE["scale"], _unary)
)
register_feature_map(
    FeatureMap(
        "binary",
        2,
        tuple(f"{n}_X" for n in OBJECT_FEATURES)
        + tuple(f"{n}_Y" for n in OBJECT_FEATURES)
        + PAIR_FEATURES,
        OBJECT_SCALE["loc"] * 2 + PAIR_SCALE["loc"],
        OBJECT_SCALE["scale"] * 2 + PAIR_SCALE["scale"],
        _binary,
    )
)
