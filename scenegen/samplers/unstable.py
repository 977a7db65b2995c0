"""Deliberately unsteady scenes, for testing steadiness checks (analytic and physical).

Five kinds, drawn in turn: an overhang (the upper box's centre 1–2.5 cm beyond the lower box's
edge), a box on a ball (5–10 mm off its top), a box floating 2–4 cm above the table, a
three-box tower whose combined centre of mass lies beyond its base, and a thick box tilted
5° short of leaning on a wall (it falls back onto its face).
"""

from __future__ import annotations

import math

import numpy as np

from scenegen.samplers.upright import lean_pose
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball, Box
from scenegen.transforms import quat_from_axis_angle, quat_multiply, quat_to_matrix

__all__ = ["UNSTABLE_KINDS", "sample_unstable"]

UNSTABLE_KINDS = ("overhang", "box_on_ball", "floating", "tower", "falls_back")


def _box(
    name: str, ext: np.ndarray | list[float], pos: list[float], yaw: float = 0.0
) -> SceneObject:
    q = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw)
    return SceneObject(name, Box(tuple(float(e) for e in ext)), np.asarray(pos, float), q)  # type: ignore[arg-type]


def sample_unstable(rng: np.random.Generator, kind: str) -> Scene:
    """One scene that is not steady.

    Args:
        rng: Random generator.
        kind: One of :data:`UNSTABLE_KINDS`.

    Returns:
        The scene (centred near the origin, yawed at random).

    Raises:
        ValueError: For an unknown kind.
    """
    yaw = float(rng.uniform(-math.pi, math.pi))
    if kind == "overhang":
        lo = rng.uniform(0.04, 0.08, 3)
        hi = rng.uniform(0.04, 0.08, 3)
        off = 0.5 * lo[0] + rng.uniform(0.01, 0.025)
        objs = [
            _box("b1", lo, [0, 0, lo[2] / 2]),
            _box("b2", hi, [off, rng.uniform(-0.01, 0.01), lo[2] + hi[2] / 2]),
        ]
    elif kind == "box_on_ball":
        r = float(rng.uniform(0.025, 0.04))
        e = rng.uniform(0.04, 0.08, 3)
        objs = [
            SceneObject("s1", Ball(r), np.array([0.0, 0.0, r])),
            _box("b1", e, [rng.uniform(0.005, 0.01), 0, 2 * r + e[2] / 2]),
        ]
    elif kind == "floating":
        e = rng.uniform(0.04, 0.08, 3)
        objs = [_box("b1", e, [0, 0, e[2] / 2 + rng.uniform(0.02, 0.04)])]
    elif kind == "tower":
        e, d = 0.06, float(rng.uniform(0.022, 0.028))
        objs = [_box(f"b{k + 1}", [e, e, e], [k * d, 0, e / 2 + k * e]) for k in range(3)]
    elif kind == "falls_back":
        length = float(rng.uniform(0.14, 0.2))
        box = Box((0.05, 0.04, length))
        tilt = math.atan(0.05 / length) - math.radians(5.0)  # centre of mass behind the pivot
        pos, q, wall_x = lean_pose(box, tilt, 1)
        objs = [
            SceneObject("b1", box, pos, q),
            _box("b2", [0.1, 0.12, 0.25], [wall_x + 0.05, 0, 0.125]),
        ]
    else:
        raise ValueError(f"unknown unstable kind {kind!r}; expected one of {UNSTABLE_KINDS}")
    qz = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw)
    rz = quat_to_matrix(qz)
    return Scene(tuple(o.moved(rz @ o.position, quat_multiply(qz, o.quaternion)) for o in objs))
