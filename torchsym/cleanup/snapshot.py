"""The true clean-up world at one moment: the table and the object in the hand.

A :class:`Snapshot` is what :meth:`torchsym.cleanup.world.CleanupWorld.snapshot` returns and what
perception (:mod:`torchsym.cleanup.perception`) and the rewards (:mod:`torchsym.cleanup.goals`)
read. Those functions take a world, a snapshot or a bare scene alike (:data:`WorldLike`,
:func:`as_snapshot`).
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable

from scenegen.scene import Scene, SceneObject

__all__ = ["HasSnapshot", "Snapshot", "WorldLike", "as_snapshot"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Snapshot:
    """The true world at one moment: what is on the table and what is in the hand.

    Attributes:
        scene: The objects on the table (the held object is not among them).
        held: The held object (with the pose it had when it was grabbed), or ``None``.
    """

    scene: Scene
    held: SceneObject | None = None

    @property
    def objects(self) -> list[SceneObject]:
        """Every object, the held one last."""
        return [*self.scene.objects, *([self.held] if self.held is not None else [])]

    @property
    def names(self) -> list[str]:
        """Every object's name, the held one last."""
        return [o.name for o in self.objects]


@runtime_checkable
class HasSnapshot(Protocol):
    """Anything that can say what the world is now (a :class:`~.world.CleanupWorld`)."""

    def snapshot(self) -> Snapshot:
        """The true world now."""
        ...  # pragma: no cover - a protocol


WorldLike = HasSnapshot | Snapshot | Scene
"""A clean-up world, one of its snapshots, or a bare scene (nothing held)."""


def as_snapshot(world: WorldLike) -> Snapshot:
    """The snapshot of a world, a snapshot, or a scene (nothing held).

    Raises:
        TypeError: For anything else.
    """
    if isinstance(world, Snapshot):
        return world
    if isinstance(world, Scene):
        return Snapshot(scene=world)
    if isinstance(world, HasSnapshot):
        return world.snapshot()
    raise TypeError(f"expected a CleanupWorld, Snapshot or Scene, got {type(world).__name__}")
