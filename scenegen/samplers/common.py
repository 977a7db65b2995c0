"""What the task samplers share: choosing the objects of a scene and scattering extras."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from scenegen.errors import Retry
from scenegen.samplers.placement import (
    Workspace,
    free_spot,
    name_objects,
    new_object,
    rest_quaternion,
    set_on,
    top_center,
)
from scenegen.scene import SceneObject
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.transforms import quat_to_matrix

__all__ = ["can_carry", "fresh_objects", "random_rest", "rolls", "scatter", "stack_on"]


def fresh_objects(
    rng: np.random.Generator, kinds: Sequence[str], colors: Sequence[str | None] | None = None
) -> list[SceneObject]:
    """New random objects of the given kinds, named by kind (``b1``, ``s1``, ...)."""
    names = name_objects(kinds)
    colors = colors or [None] * len(kinds)
    return [new_object(rng, k, n, c) for k, n, c in zip(kinds, names, colors, strict=True)]


def random_rest(rng: np.random.Generator, obj: SceneObject) -> np.ndarray:
    """A random flat resting orientation: a box on any face, a cylinder standing or lying."""
    s = obj.shape
    if isinstance(s, Ball):
        return rest_quaternion(rng, 2, 1)
    if isinstance(s, Tray):
        return rest_quaternion(rng, 2, 1)
    if isinstance(s, Cylinder):
        return rest_quaternion(rng, 2 if rng.random() < 0.5 else 0)
    return rest_quaternion(rng, int(rng.integers(3)))


def can_carry(obj: SceneObject) -> bool:
    """Whether objects can be stacked on this one as placed (flat box, standing cylinder)."""
    if isinstance(obj.shape, Box):
        return True
    if isinstance(obj.shape, Cylinder):
        return abs(obj.rotation[2, 2]) > 0.999
    return False


def rolls(obj: SceneObject, quaternion: np.ndarray) -> bool:
    """Whether the object would roll if nudged: a ball, or a cylinder lying on its side."""
    if isinstance(obj.shape, Ball):
        return True
    if isinstance(obj.shape, Cylinder):
        return abs(float(quat_to_matrix(quaternion)[2, 2])) < 0.5
    return False


def stack_on(
    obj: SceneObject, quaternion: np.ndarray, support: SceneObject, offset: np.ndarray
) -> SceneObject:
    """The object resting on the top face of ``support``.

    Its centre goes ``offset`` (world xy) from the centre of that face.
    """
    c, z, _ = top_center(support)
    return set_on(obj, quaternion, c + offset, z)


def scatter(
    rng: np.random.Generator,
    ws: Workspace,
    placed: list[SceneObject],
    extras: Sequence[SceneObject],
    stack_prob: float = 0.25,
) -> list[SceneObject]:
    """Put each extra object on the table at a free spot, sometimes stacked on another one.

    Returns:
        ``placed`` followed by the placed extras.

    Raises:
        Retry: If an object found no room.
    """
    out = list(placed)
    for obj in extras:
        q = random_rest(rng, obj)
        supports = [p for p in out if can_carry(p) and not isinstance(obj.shape, Tray)]
        if rolls(obj, q):  # balls and lying cylinders go on supports that stand on the table
            supports = [p for p in supports if p.bottom_z() < 1e-6]
        if supports and rng.random() < stack_prob:
            sup = supports[int(rng.integers(len(supports)))]
            _, _, half = top_center(sup)
            off = rng.uniform(-0.3, 0.3, size=2) * np.min(half)
            cand = stack_on(obj, q, sup, off)
            if ws.inside(cand):
                out.append(cand)
                continue
        out.append(free_spot(rng, ws, out, obj, q))
    if not out:
        raise Retry
    return out
