"""Pictures of scenes: a shaded 3D view of the table and its objects (matplotlib, Agg).

Nothing here touches ``pyplot`` or needs a display: figures are plain
:class:`matplotlib.figure.Figure` objects with an Agg canvas, so rendering works in tests, on
headless machines and in worker processes::

    fig = render_scene(scene, "scene.png", highlight=scene.query.args)
    render_grid(scenes[:6], "gallery.png", ncols=3)

Each object is drawn as a triangle mesh (built with :mod:`trimesh.creation`) in its world pose,
with flat shading (face normal against a light direction) in the object's ``color``. Colour
names are anything matplotlib understands (``"red"``, ``"tab:blue"``, ``"#ff8800"``); unknown
names fall back to grey and objects without a colour get a default colour per shape kind.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence

import numpy as np
import trimesh
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d import Axes3D
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection
from numpy.typing import NDArray

from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball, Box, Cylinder, Shape, Tray

__all__ = [
    "DEFAULT_COLORS",
    "FALLBACK_COLOR",
    "TABLE_COLOR",
    "object_color",
    "object_mesh",
    "render_grid",
    "render_scene",
]

DEFAULT_COLORS: dict[str, str] = {
    "ball": "tab:orange",
    "box": "tab:blue",
    "cylinder": "tab:green",
    "tray": "tab:brown",
}
"""Colour of an object without a ``color``, by shape kind."""

FALLBACK_COLOR: tuple[float, float, float] = (0.6, 0.6, 0.6)
"""Colour (RGB) of an object whose ``color`` matplotlib does not know."""

TABLE_COLOR: tuple[float, float, float] = (0.82, 0.71, 0.55)
"""Colour (RGB) of the table top (drawn translucent)."""

_AMBIENT = 0.35
_SPHERE_SUBDIVISIONS = 2
_CYLINDER_SECTIONS = 32
_FEATURE_ANGLE = math.radians(30.0)


# ------------------------------------------------------------------------------ geometry
def _local_mesh(shape: Shape) -> trimesh.Trimesh:
    """A triangle mesh of a shape in its local frame (centred on its bounding box)."""
    if isinstance(shape, Ball):
        return trimesh.creation.icosphere(subdivisions=_SPHERE_SUBDIVISIONS, radius=shape.radius)
    if isinstance(shape, Cylinder):
        # trimesh's cylinder has its axis along z and is centred at the origin, as ours.
        return trimesh.creation.cylinder(
            radius=shape.radius, height=shape.height, sections=_CYLINDER_SECTIONS
        )
    if isinstance(shape, Tray):
        parts = []
        for centre, extents in shape.boxes():
            transform = np.eye(4)
            transform[:3, 3] = centre
            parts.append(trimesh.creation.box(extents=extents, transform=transform))
        return trimesh.util.concatenate(parts)
    if isinstance(shape, Box):
        return trimesh.creation.box(extents=np.asarray(shape.extents, dtype=np.float64))
    raise TypeError(f"cannot draw shape {shape!r}")


def object_mesh(obj: SceneObject) -> trimesh.Trimesh:
    """A triangle mesh of an object in world coordinates.

    Args:
        obj: The object.

    Returns:
        A new mesh: balls are icospheres, cylinders have 32 sides, trays are their five boxes.

    Raises:
        TypeError: If the object's shape is not one of the four primitives.
    """
    mesh = _local_mesh(obj.shape)
    transform = np.eye(4)
    transform[:3, :3] = obj.rotation
    transform[:3, 3] = obj.position
    mesh.apply_transform(transform)
    return mesh


def object_color(obj: SceneObject) -> tuple[float, float, float]:
    """The RGB colour an object is drawn in.

    Args:
        obj: The object.

    Returns:
        Its ``color`` as RGB in ``[0, 1]``; :data:`FALLBACK_COLOR` if matplotlib does not know
        the name; the default of its shape kind (:data:`DEFAULT_COLORS`) if it has no colour.
    """
    name = obj.color if obj.color is not None else DEFAULT_COLORS.get(obj.kind)
    if name is None:
        return FALLBACK_COLOR
    try:
        return tuple(float(c) for c in to_rgb(name))  # type: ignore[return-value]
    except ValueError:
        return FALLBACK_COLOR


def _view_direction(elev: float, azim: float) -> NDArray[np.float64]:
    """Unit vector from the scene towards the camera (matplotlib's 3D view convention)."""
    e, a = math.radians(elev), math.radians(azim)
    return np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])


def _light_direction(elev: float, azim: float) -> NDArray[np.float64]:
    """Unit vector towards the light: above, and somewhat behind the camera."""
    v = _view_direction(elev, azim) + np.array([0.0, 0.0, 1.0])
    return v / np.linalg.norm(v)


def _shade(
    normals: NDArray[np.float64], rgb: tuple[float, float, float], light: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Per-face RGB colours, ambient plus Lambertian term, shape ``n x 3``."""
    lambert = np.clip(normals @ light, 0.0, 1.0)
    intensity = _AMBIENT + (1.0 - _AMBIENT) * lambert
    return np.clip(intensity[:, None] * np.asarray(rgb)[None, :], 0.0, 1.0)


def _feature_edges(mesh: trimesh.Trimesh) -> NDArray[np.float64]:
    """Segments (shape ``n x 2 x 3``) of the mesh's sharp edges (box edges, cylinder rims)."""
    sharp = mesh.face_adjacency_angles > _FEATURE_ANGLE
    return mesh.vertices[mesh.face_adjacency_edges[sharp]]


def _box_edges(lower: NDArray[np.float64], upper: NDArray[np.float64]) -> NDArray[np.float64]:
    """The 12 edges (shape ``12 x 2 x 3``) of an axis-aligned box."""
    corners = np.array(
        [[(upper if (i >> k) & 1 else lower)[k] for k in range(3)] for i in range(8)]
    )
    edges = [(i, i | (1 << k)) for i in range(8) for k in range(3) if not (i >> k) & 1]
    return np.stack([corners[[a, b]] for a, b in edges])


def _view_bounds(scene: Scene) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Axis limits ``(lower, upper)``: the objects and the table top below them, plus a margin.

    With no objects the whole table is shown.
    """
    if len(scene) == 0:
        half = 0.5 * np.asarray(scene.table.extents, dtype=np.float64)
        lower = np.array([-half[0], -half[1], 0.0])
        upper = np.array([half[0], half[1], 0.1 * max(half)])
    else:
        boxes = [o.aabb() for o in scene.objects]
        lower = np.min([lo for lo, _ in boxes], axis=0)
        upper = np.max([hi for _, hi in boxes], axis=0)
        lower[2] = min(lower[2], 0.0)
        upper[2] = max(upper[2], 0.0)
    span = upper - lower
    margin = max(0.02, 0.15 * float(span.max()))
    lower = lower - margin
    upper = upper + margin
    # Nothing below the table top needs room except what reaches under it.
    if lower[2] < 0.0 and (len(scene) == 0 or min(o.bottom_z() for o in scene) >= 0.0):
        lower[2] = -0.25 * margin
    return lower, upper


def _table_polygon(
    scene: Scene, lower: NDArray[np.float64], upper: NDArray[np.float64]
) -> NDArray[np.float64] | None:
    """Corners (shape ``4 x 3``) of the part of the table top inside the view, or ``None``."""
    half = 0.5 * np.asarray(scene.table.extents, dtype=np.float64)
    x0, x1 = max(-half[0], lower[0]), min(half[0], upper[0])
    y0, y1 = max(-half[1], lower[1]), min(half[1], upper[1])
    if x0 >= x1 or y0 >= y1:
        return None
    return np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])


# ------------------------------------------------------------------------------ drawing
def _draw_scene(
    ax: Axes3D,
    scene: Scene,
    *,
    elev: float,
    azim: float,
    title: str | None,
    highlight: Iterable[str],
    fontsize: float = 8.0,
) -> None:
    """Draw a scene into a 3D axes (limits, aspect, table, objects, labels, title)."""
    marked = set(highlight)
    unknown = sorted(marked - set(scene.names))
    if unknown:
        raise ValueError(
            f"highlight names no object of the scene: {unknown} (names: {scene.names})"
        )

    lower, upper = _view_bounds(scene)
    span = upper - lower
    ax.view_init(elev=elev, azim=azim)
    ax.computed_zorder = False  # we order the artists ourselves: table, then far to near
    ax.set_xlim(lower[0], upper[0])
    ax.set_ylim(lower[1], upper[1])
    ax.set_zlim(lower[2], upper[2])
    ax.set_box_aspect(tuple(float(s) for s in span), zoom=1.1)
    ax.set_xlabel("x [m]", fontsize=fontsize, labelpad=-4)
    ax.set_ylabel("y [m]", fontsize=fontsize, labelpad=-4)
    ax.set_zlabel("z [m]", fontsize=fontsize, labelpad=-4)
    ax.tick_params(labelsize=0.75 * fontsize, pad=-2)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_pane_color((0.97, 0.97, 0.97, 1.0))

    table = _table_polygon(scene, lower, upper)
    if table is not None:
        ax.add_collection3d(
            Poly3DCollection(
                [table],
                facecolors=[(*TABLE_COLOR, 0.35)],
                edgecolors=[(*(0.6 * np.asarray(TABLE_COLOR)), 0.8)],
                linewidths=0.8,
                zorder=1,
            )
        )

    view = _view_direction(elev, azim)
    light = _light_direction(elev, azim)
    far_to_near = sorted(scene.objects, key=lambda o: float(o.position @ view))
    zorder = 2
    for obj in far_to_near:
        mesh = object_mesh(obj)
        colors = _shade(np.asarray(mesh.face_normals), object_color(obj), light)
        ax.add_collection3d(
            Poly3DCollection(
                mesh.vertices[mesh.faces],
                facecolors=colors,
                edgecolors=colors,  # same colour: hides the seams between triangles
                linewidths=0.2,
                zorder=zorder,
            )
        )
        zorder += 1
        if obj.name in marked:
            edges = _feature_edges(mesh)
            if len(edges):
                ax.add_collection3d(
                    Line3DCollection(edges, colors="black", linewidths=1.0, zorder=zorder)
                )
            lo, hi = obj.aabb()
            ax.add_collection3d(
                Line3DCollection(
                    _box_edges(lo, hi),
                    colors="black",
                    linewidths=0.8,
                    linestyles="dashed",
                    zorder=zorder,
                )
            )
            zorder += 1

    for obj in scene.objects:
        bold = obj.name in marked
        ax.text(
            float(obj.position[0]),
            float(obj.position[1]),
            obj.top_z() + 0.04 * float(span.max()),
            obj.name,
            ha="center",
            va="bottom",
            fontsize=fontsize * (1.1 if bold else 1.0),
            fontweight="bold" if bold else "normal",
            zorder=10_000,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.7},
        )

    if title is None and scene.query is not None:
        title = scene.query.atom()
    if title:
        ax.set_title(title, fontsize=1.25 * fontsize)


def render_scene(
    scene: Scene,
    path: str | os.PathLike[str] | None = None,
    *,
    elev: float = 25.0,
    azim: float = -60.0,
    size: tuple[float, float] = (6.4, 4.8),
    dpi: int = 100,
    title: str | None = None,
    highlight: Iterable[str] = (),
) -> Figure:
    """Draw a scene in 3D and optionally save it as a PNG.

    The view fits the objects plus a margin (and the part of the table top below them), with
    equal scale on all three axes. Each object is labelled with its name.

    Args:
        scene: The scene.
        path: PNG file to write (parents must exist), or ``None`` to only return the figure.
        elev: Camera elevation in degrees.
        azim: Camera azimuth in degrees.
        size: Figure size ``(width, height)`` in inches; the PNG is ``size * dpi`` pixels.
        dpi: Pixels per inch.
        title: Figure title; defaults to the scene's query atom (e.g. ``"on(s1,b1)"``) if the
            scene has a query, else no title. Pass ``""`` for no title at all.
        highlight: Names of objects to outline (sharp edges and a dashed bounding box) and label
            in bold, typically ``scene.query.args``.

    Returns:
        The figure (with an Agg canvas; no pyplot state is touched).

    Raises:
        ValueError: If ``highlight`` names an object the scene does not have.
    """
    fig = Figure(figsize=size, dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    _draw_scene(ax, scene, elev=elev, azim=azim, title=title, highlight=highlight)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.02, top=0.92)
    if path is not None:
        fig.savefig(os.fspath(path), format="png", dpi=dpi)
    return fig


def render_grid(
    scenes: Sequence[Scene],
    path: str | os.PathLike[str] | None,
    ncols: int = 3,
    titles: Sequence[str | None] | None = None,
    *,
    elev: float = 25.0,
    azim: float = -60.0,
    panel_size: tuple[float, float] = (4.0, 3.2),
    dpi: int = 100,
) -> Figure:
    """Draw several scenes side by side into one figure and save it as a PNG (for docs).

    Each panel is drawn as by :func:`render_scene`, with the query's objects highlighted.

    Args:
        scenes: The scenes, drawn row by row.
        path: PNG file to write, or ``None`` to only return the figure.
        ncols: Panels per row (fewer if there are fewer scenes).
        titles: One title per scene; ``None`` entries (or ``titles=None``) use the scene's
            query atom.
        elev: Camera elevation in degrees.
        azim: Camera azimuth in degrees.
        panel_size: Size of one panel ``(width, height)`` in inches.
        dpi: Pixels per inch.

    Returns:
        The figure; the PNG is ``ncols * panel_size[0] * dpi`` by
        ``nrows * panel_size[1] * dpi`` pixels.

    Raises:
        ValueError: If there are no scenes, ``ncols < 1`` or ``titles`` has the wrong length.
    """
    scenes = list(scenes)
    if not scenes:
        raise ValueError("render_grid needs at least one scene")
    if ncols < 1:
        raise ValueError(f"ncols must be at least 1, got {ncols}")
    if titles is not None and len(titles) != len(scenes):
        raise ValueError(f"got {len(titles)} titles for {len(scenes)} scenes")
    ncols = min(ncols, len(scenes))
    nrows = math.ceil(len(scenes) / ncols)
    fig = Figure(figsize=(ncols * panel_size[0], nrows * panel_size[1]), dpi=dpi)
    FigureCanvasAgg(fig)
    for i, scene in enumerate(scenes):
        ax = fig.add_subplot(nrows, ncols, i + 1, projection="3d")
        title = titles[i] if titles is not None else None
        marked = scene.query.args if scene.query is not None else ()
        _draw_scene(ax, scene, elev=elev, azim=azim, title=title, highlight=marked, fontsize=7.0)
    fig.subplots_adjust(left=0.01, right=0.99, bottom=0.02, top=0.94, wspace=0.05, hspace=0.1)
    if path is not None:
        fig.savefig(os.fspath(path), format="png", dpi=dpi)
    return fig
