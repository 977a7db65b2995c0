"""Every geometric tolerance of ``scenegen`` in one documented object.

The checks of :mod:`scenegen.collision`, :mod:`scenegen.stability` and :mod:`scenegen.oracles`
read their thresholds from the module-level instance :data:`tol`. Tests (or a user) may switch
to a stricter or looser setting with :func:`tolerances`, a context manager::

    with tolerances(contact=0.5e-3):
        report = check_steady(scene)

All lengths are metres, all angles radians.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Iterator

__all__ = ["Tolerance", "tol", "tolerances"]


@dataclasses.dataclass
class Tolerance:
    """Geometric tolerances.

    Attributes:
        contact: Touching is not penetrating: two surfaces closer than this (or overlapping by
            less than this) are in contact, not in collision. Also the largest gap between an
            object's bottom and its support that still counts as *resting*.
        on_touch: The largest surface distance for which the ``on`` oracle says two objects
            touch (5 mm, as the oracle is defined).
        support_margin: The centre of mass of an object and everything it carries must lie at
            least this far inside the support region (the convex hull of its contacts).
        axis_angle: How far (radians) a local axis may be from the vertical or the horizontal
            and still count as exactly vertical / horizontal when the support type of an object
            is decided (flat on a face, standing, lying).
        friction: The static friction coefficient the analytic check assumes for leaning
            objects (deliberately below the simulator's 0.8 so that the analytic check is the
            conservative one).
        lean_margin: How far (metres) the centre of mass of a leaning object must lie beyond
            its pivot edge so that it really leans on its support and does not fall back.
        unit_quaternion: The largest deviation of ``|q|`` from 1 accepted when reading a scene.
    """

    contact: float = 1e-3
    on_touch: float = 5e-3
    support_margin: float = 3e-3
    axis_angle: float = math.radians(1.0)
    friction: float = 0.4
    lean_margin: float = 3e-3
    unit_quaternion: float = 1e-4


tol = Tolerance()
"""The tolerances in force (module-level singleton, modified by :func:`tolerances`)."""


@contextlib.contextmanager
def tolerances(**changes: float) -> Iterator[Tolerance]:
    """Temporarily change fields of :data:`tol`.

    Args:
        **changes: Field names of :class:`Tolerance` and their temporary values.

    Yields:
        The modified :data:`tol`.

    Raises:
        TypeError: If a name is not a field of :class:`Tolerance`.
    """
    fields = {f.name for f in dataclasses.fields(Tolerance)}
    unknown = sorted(set(changes) - fields)
    if unknown:
        raise TypeError(f"tolerances(): unknown field(s) {unknown}; known: {sorted(fields)}")
    old = {k: getattr(tol, k) for k in changes}
    for k, v in changes.items():
        setattr(tol, k, v)
    try:
        yield tol
    finally:
        for k, v in old.items():
            setattr(tol, k, v)
