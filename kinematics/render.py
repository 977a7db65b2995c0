"""Pictures of the robot in a scene: a planned grasp, a trajectory, a built scene (PNG).

The scene is drawn by :func:`scenegen.render.render_scene` (matplotlib, Agg: no display); the
robot's collision primitives (boxes, cylinders, spheres of the URDF) are added as shaded
meshes at their forward-kinematics poses, and a trajectory as the path of the palm::

    fig = render_robot(robot, scene, plan.grasp_q, "grasp.png", trajectory=plan.reach)
"""

from __future__ import annotations

import os
from collections.abc import Iterable

import numpy as np
import torch
import trimesh
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection
from numpy.typing import NDArray
from torch import Tensor

from kinematics.robot import Robot
from kinematics.urdf import CollisionPrimitive
from scenegen.render import render_scene
from scenegen.scene import Scene

__all__ = ["ARM_COLOR", "HAND_COLOR", "render_robot", "robot_meshes"]

ARM_COLOR = (0.55, 0.58, 0.65)
HAND_COLOR = (0.85, 0.55, 0.25)


def _primitive_mesh(p: CollisionPrimitive) -> trimesh.Trimesh:
    if p.kind == "box":
        return trimesh.creation.box(extents=p.size)
    if p.kind == "cylinder":
        return trimesh.creation.cylinder(radius=p.size[0], height=p.size[1], sections=16)
    return trimesh.creation.icosphere(subdivisions=1, radius=p.size[0])


def robot_meshes(robot: Robot, q: Tensor) -> list[tuple[trimesh.Trimesh, bool]]:
    """The robot's collision primitives as world-frame meshes.

    Args:
        robot: The robot.
        q: One joint configuration, shape ``dof``.

    Returns:
        ``(mesh, is_hand)`` per primitive.

    Raises:
        ValueError: If ``q`` is not one configuration of ``robot.dof`` joints.
    """
    q = torch.as_tensor(q)
    if q.shape != (robot.dof,):
        raise ValueError(
            f"q: expected one configuration of shape ({robot.dof},), got {tuple(q.shape)}"
        )
    with torch.no_grad():
        poses = robot.forward(q.to(dtype=robot.dtype, device=robot.device)).double().cpu().numpy()
    hand = robot.link_is_hand.cpu().numpy()
    out = []
    for i, (_link, prims) in enumerate(robot.collision_geometry().items()):
        for p in prims:
            m = _primitive_mesh(p)
            m.apply_transform(poses[i] @ p.pose)
            out.append((m, bool(hand[i])))
    return out


def render_robot(
    robot: Robot,
    scene: Scene,
    q: Tensor,
    path: str | os.PathLike[str] | None = None,
    *,
    trajectory: Tensor | None = None,
    elev: float = 30.0,
    azim: float = -35.0,
    size: tuple[float, float] = (7.0, 5.6),
    dpi: int = 100,
    title: str | None = None,
    highlight: Iterable[str] = (),
) -> Figure:
    """Draw the robot at ``q`` in a scene, optionally with a trajectory's palm path.

    Args:
        robot: The robot.
        scene: The scene (objects and table).
        q: The configuration to draw, shape ``dof``.
        path: PNG file to write, or ``None`` to only return the figure.
        trajectory: Waypoints whose palm positions are drawn as a line, ``T x dof``.
        elev: Camera elevation in degrees.
        azim: Camera azimuth in degrees.
        size: Figure size in inches.
        dpi: Pixels per inch.
        title: Figure title (default: the scene's query atom, if any).
        highlight: Objects to outline, as in :func:`scenegen.render.render_scene`.

    Returns:
        The figure (Agg canvas; no pyplot state touched).

    Raises:
        ValueError: For a ``q`` or ``trajectory`` of the wrong shape, or unknown ``highlight``
            names.
    """
    if trajectory is not None:
        trajectory = torch.as_tensor(trajectory)
        if trajectory.ndim != 2 or trajectory.shape[1] != robot.dof:
            raise ValueError(
                f"trajectory: expected T x {robot.dof} waypoints, got {tuple(trajectory.shape)}"
            )
    meshes = robot_meshes(robot, q)
    fig = render_scene(
        scene, None, elev=elev, azim=azim, size=size, dpi=dpi, title=title, highlight=highlight
    )
    ax = fig.axes[0]
    light = _unit(np.array([0.3, -0.5, 1.0]))
    points = [np.asarray(m.vertices) for m, _ in meshes]
    for m, is_hand in meshes:
        base = np.asarray(HAND_COLOR if is_hand else ARM_COLOR)
        shade = 0.45 + 0.55 * np.clip(np.asarray(m.face_normals) @ light, 0.0, 1.0)
        colors = np.clip(shade[:, None] * base[None], 0.0, 1.0)
        ax.add_collection3d(
            Poly3DCollection(
                m.vertices[m.faces],
                facecolors=colors,
                edgecolors=colors,
                linewidths=0.1,
                zorder=5_000,
            )
        )
    if trajectory is not None:
        with torch.no_grad():
            palm = robot.palm_pose(trajectory.to(robot.dtype))[:, :3, 3].double().cpu().numpy()
        segs = np.stack([palm[:-1], palm[1:]], axis=1)
        ax.add_collection3d(
            Line3DCollection(segs, colors="tab:green", linewidths=1.5, zorder=6_000)
        )
        points.append(palm)
    _fit(ax, np.concatenate([*points, *(_scene_points(scene))]))
    if path is not None:
        fig.savefig(os.fspath(path), format="png", dpi=dpi)
    return fig


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return v / np.linalg.norm(v)


def _scene_points(scene: Scene) -> list[NDArray[np.float64]]:
    return [np.stack(o.aabb()) for o in scene.objects]


def _fit(ax: object, pts: NDArray[np.float64]) -> None:
    """Axis limits around points with equal scale (and the table top at the bottom)."""
    lo, hi = pts.min(0), pts.max(0)
    lo[2] = min(lo[2], 0.0)
    pad = 0.05 * float((hi - lo).max())
    lo, hi = lo - pad, hi + pad
    ax.set_xlim(lo[0], hi[0])  # type: ignore[attr-defined]
    ax.set_ylim(lo[1], hi[1])  # type: ignore[attr-defined]
    ax.set_zlim(max(lo[2], -0.01), hi[2])  # type: ignore[attr-defined]
    span = hi - lo
    span[2] = hi[2] - max(lo[2], -0.01)
    ax.set_box_aspect(tuple(float(s) for s in span), zoom=1.05)  # type: ignore[attr-defined]
