"""Small scenes for the settle and execution tests: boxes placed by hand, a two-box tower."""

from __future__ import annotations

import numpy as np

from scenegen.collision import penetrations
from scenegen.poses import pose_matrix
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Box
from scenegen.stability import check_steady
from scenegen.transforms import quat_from_axis_angle, quat_to_matrix


def yaw_q(angle: float) -> np.ndarray:
    return quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), angle)


def box(name, extents, xy, bottom=0.0, yaw=0.0) -> SceneObject:
    e = tuple(float(v) for v in extents)
    return SceneObject(name, Box(e), np.array([xy[0], xy[1], bottom + 0.5 * e[2]]), yaw_q(yaw))


def pose_at(obj: SceneObject, xy, bottom: float, yaw: float | None = None) -> np.ndarray:
    m = pose_matrix(obj)
    if yaw is not None:
        m[:3, :3] = quat_to_matrix(yaw_q(yaw))
    m[:3, 3] = [xy[0], xy[1], bottom + obj.world_half_extents()[2]]
    return m


def assert_clean(scene: Scene) -> None:
    report = check_steady(scene)
    assert report.steady, str(report.issues)
    assert not penetrations(scene)


def tower() -> tuple[Scene, SceneObject, SceneObject]:
    b = box("B", (0.07, 0.07, 0.06), (0.0, 0.0))
    a = box("A", (0.05, 0.05, 0.05), (0.0, 0.0), bottom=0.06)
    return Scene((a, b)), a, b
