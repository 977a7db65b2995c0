"""The four primitive shapes: ``ball``, ``box``, ``cylinder`` and ``tray``.

Every shape is described in its own local frame, centred at the centre of its bounding box:

- ``Ball(radius)``.
- ``Box(extents)``: full edge lengths along local x, y, z.
- ``Cylinder(radius, height)``: the axis is local z.
- ``Tray(extents, wall)``: outer extents along x, y, z; open at local +z; four walls of thickness
  ``wall`` and a floor of the same thickness. Its collision geometry is five boxes
  (:meth:`Tray.boxes`).

All shapes are of uniform density, so masses are proportional to :meth:`volume`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

__all__ = ["SHAPE_KINDS", "Ball", "Box", "Cylinder", "Shape", "Tray"]


@dataclasses.dataclass(frozen=True)
class Shape:
    """Base class of the primitive shapes (not instantiated itself)."""

    kind: ClassVar[str] = ""

    def half_extents(self) -> NDArray[np.float64]:
        """Half extents of the local bounding box, shape ``3``."""
        raise NotImplementedError

    def volume(self) -> float:
        """Volume in cubic metres (the mass at unit density)."""
        raise NotImplementedError

    def com_local(self) -> NDArray[np.float64]:
        """Centre of mass in the local frame, shape ``3`` (the origin except for trays)."""
        return np.zeros(3)

    def params(self) -> dict[str, float | list[float]]:
        """The shape's parameters as they appear in the JSON form."""
        raise NotImplementedError

    def boxes(self) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """The shape as a union of local boxes ``(centre, extents)``; empty if not box-like."""
        return []


@dataclasses.dataclass(frozen=True)
class Ball(Shape):
    """A ball (sphere).

    Attributes:
        radius: Radius in metres.
    """

    radius: float
    kind: ClassVar[str] = "ball"

    def half_extents(self) -> NDArray[np.float64]:  # noqa: D102
        return np.full(3, self.radius)

    def volume(self) -> float:  # noqa: D102
        return 4.0 / 3.0 * math.pi * self.radius**3

    def params(self) -> dict[str, float | list[float]]:  # noqa: D102
        return {"radius": self.radius}


@dataclasses.dataclass(frozen=True)
class Box(Shape):
    """A rectangular box.

    Attributes:
        extents: Edge lengths along local x, y, z, in metres.
    """

    extents: tuple[float, float, float]
    kind: ClassVar[str] = "box"

    def half_extents(self) -> NDArray[np.float64]:  # noqa: D102
        return 0.5 * np.asarray(self.extents, dtype=np.float64)

    def volume(self) -> float:  # noqa: D102
        return float(np.prod(self.extents))

    def params(self) -> dict[str, float | list[float]]:  # noqa: D102
        return {"extents": list(self.extents)}

    def boxes(self) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:  # noqa: D102
        return [(np.zeros(3), np.asarray(self.extents, dtype=np.float64))]


@dataclasses.dataclass(frozen=True)
class Cylinder(Shape):
    """A solid cylinder whose axis is local z.

    Attributes:
        radius: Radius in metres.
        height: Length along the axis, in metres.
    """

    radius: float
    height: float
    kind: ClassVar[str] = "cylinder"

    def half_extents(self) -> NDArray[np.float64]:  # noqa: D102
        return np.array([self.radius, self.radius, 0.5 * self.height])

    def volume(self) -> float:  # noqa: D102
        return math.pi * self.radius**2 * self.height

    def params(self) -> dict[str, float | list[float]]:  # noqa: D102
        return {"radius": self.radius, "height": self.height}


@dataclasses.dataclass(frozen=True)
class Tray(Shape):
    """An open tray: a floor and four walls, all ``wall`` thick, open at local +z.

    Attributes:
        extents: Outer edge lengths along local x, y, z, in metres.
        wall: Thickness of the walls and of the floor, in metres.
    """

    extents: tuple[float, float, float]
    wall: float
    kind: ClassVar[str] = "tray"

    def half_extents(self) -> NDArray[np.float64]:  # noqa: D102
        return 0.5 * np.asarray(self.extents, dtype=np.float64)

    def boxes(self) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """Floor, then walls at -x, +x, -y, +y, as ``(local centre, extents)`` pairs."""
        ex, ey, ez = (float(v) for v in self.extents)
        w = self.wall
        hz = ez - w  # wall height above the floor
        zc = -0.5 * ez + w + 0.5 * hz
        return [
            (np.array([0.0, 0.0, -0.5 * ez + 0.5 * w]), np.array([ex, ey, w])),
            (np.array([-0.5 * ex + 0.5 * w, 0.0, zc]), np.array([w, ey, hz])),
            (np.array([0.5 * ex - 0.5 * w, 0.0, zc]), np.array([w, ey, hz])),
            (np.array([0.0, -0.5 * ey + 0.5 * w, zc]), np.array([ex - 2 * w, w, hz])),
            (np.array([0.0, 0.5 * ey - 0.5 * w, zc]), np.array([ex - 2 * w, w, hz])),
        ]

    def inner_half_extents(self) -> NDArray[np.float64]:
        """Half extents of the inner (open) volume, shape ``3``."""
        ex, ey, ez = (float(v) for v in self.extents)
        return np.array([0.5 * ex - self.wall, 0.5 * ey - self.wall, 0.5 * (ez - self.wall)])

    def volume(self) -> float:  # noqa: D102
        return float(sum(np.prod(e) for _, e in self.boxes()))

    def com_local(self) -> NDArray[np.float64]:  # noqa: D102
        parts = self.boxes()
        m = np.array([np.prod(e) for _, e in parts])
        c = np.stack([c for c, _ in parts])
        return (m[:, None] * c).sum(0) / m.sum()

    def params(self) -> dict[str, float | list[float]]:  # noqa: D102
        return {"extents": list(self.extents), "wall": self.wall}


SHAPE_KINDS: dict[str, type[Shape]] = {
    "ball": Ball,
    "box": Box,
    "cylinder": Cylinder,
    "tray": Tray,
}
"""Shape kinds by the name used in the JSON form."""
