"""Tests of scenegen.render: PNGs of scenes (Agg, no display)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from numpy.testing import assert_allclose
from PIL import Image

from scenegen.render import (
    DEFAULT_COLORS,
    FALLBACK_COLOR,
    object_color,
    object_mesh,
    render_grid,
    render_scene,
)
from scenegen.scene import Query, Scene, SceneObject, Table
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.transforms import quat_from_axis_angle

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _scene(box_color: str = "red") -> Scene:
    """One object of each shape, near the table centre; the box is ``box_color``."""
    objects = (
        SceneObject("tray", Tray((0.30, 0.20, 0.06), 0.01), np.array([0.0, 0.0, 0.03])),
        SceneObject("box", Box((0.06, 0.06, 0.06)), np.array([0.0, 0.0, 0.04]), color=box_color),
        SceneObject(
            "cyl",
            Cylinder(0.03, 0.12),
            np.array([0.25, 0.05, 0.03]),
            quat_from_axis_angle([1.0, 0.0, 0.0], np.pi / 2),
            color="green",
        ),
        SceneObject("ball", Ball(0.04), np.array([-0.22, 0.10, 0.04]), color="blue"),
    )
    return Scene(objects, Table((1.2, 0.8)), Query("in", ("box", "tray")))


def _pixels(path) -> np.ndarray:
    """RGB pixels of a PNG as floats in [0, 1], shape ``h x w x 3``."""
    with Image.open(path) as im:
        assert im.format == "PNG"
        return np.asarray(im.convert("RGB"), dtype=np.float64) / 255.0


def _red_dominant(px: np.ndarray) -> np.ndarray:
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    return (r > 0.45) & (g < 0.2) & (b < 0.2)


def test_render_scene_writes_png_of_expected_size(tmp_path):
    path = tmp_path / "scene.png"
    fig = render_scene(_scene(), path)
    assert isinstance(fig, Figure)
    assert isinstance(fig.canvas, FigureCanvasAgg)
    assert path.exists()
    assert path.read_bytes()[:8] == PNG_MAGIC
    with Image.open(path) as im:
        assert im.size == (640, 480)  # (6.4, 4.8) inches at 100 dpi


def test_render_scene_size_and_dpi(tmp_path):
    path = tmp_path / "small.png"
    render_scene(_scene(), path, size=(3.0, 2.0), dpi=80)
    with Image.open(path) as im:
        assert im.size == (240, 160)


def test_render_scene_is_not_blank(tmp_path):
    path = tmp_path / "scene.png"
    render_scene(_scene(), path)
    px = _pixels(path)
    assert px.var() > 1e-3
    # Many distinct colours (shading), not a flat fill.
    assert len(np.unique((px * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 50


def test_object_colour_appears(tmp_path):
    red = tmp_path / "red.png"
    render_scene(_scene("red"), red)
    n_red = int(_red_dominant(_pixels(red)).sum())
    assert n_red > 200
    # The red comes from the box: a blue box leaves (almost) no red-dominant pixels.
    blue = tmp_path / "blue.png"
    render_scene(_scene("blue"), blue)
    assert int(_red_dominant(_pixels(blue)).sum()) < n_red / 20


def test_default_and_fallback_colours():
    obj = SceneObject("b", Box((0.1, 0.1, 0.1)), np.zeros(3))
    assert object_color(obj) == pytest.approx(to_rgb(DEFAULT_COLORS["box"]))
    assert object_color(SceneObject("b", Ball(0.1), np.zeros(3), color="no-such-colour")) == (
        FALLBACK_COLOR
    )
    assert object_color(SceneObject("b", Ball(0.1), np.zeros(3), color="red")) == (1.0, 0.0, 0.0)
    assert object_color(SceneObject("b", Ball(0.1), np.zeros(3), color="#00ff00")) == (
        0.0,
        1.0,
        0.0,
    )
    kinds = {"ball", "box", "cylinder", "tray"}
    assert set(DEFAULT_COLORS) == kinds


def test_unknown_colour_renders(tmp_path):
    scene = Scene((SceneObject("b", Box((0.1, 0.1, 0.1)), np.array([0, 0, 0.05]), color="zzz"),))
    path = tmp_path / "grey.png"
    render_scene(scene, path)
    assert _pixels(path).var() > 1e-4


@pytest.mark.parametrize("name", ["tray", "box", "cyl", "ball"])
def test_object_mesh_matches_aabb(name):
    obj = _scene()[name]
    mesh = object_mesh(obj)
    lo, hi = obj.aabb()
    v = np.asarray(mesh.vertices)
    assert np.all(v >= lo - 1e-12) and np.all(v <= hi + 1e-12)
    # Tessellated curved surfaces are inscribed, so a little smaller than the exact box.
    assert_allclose(v.min(0), lo, atol=0.05 * float((hi - lo).max()))
    assert_allclose(v.max(0), hi, atol=0.05 * float((hi - lo).max()))
    assert mesh.is_volume or name == "tray"  # tray: five boxes, closed each


def test_title_defaults_to_query_atom():
    fig = render_scene(_scene())
    assert fig.axes[0].get_title() == "in(box,tray)"
    fig = render_scene(_scene(), title="custom")
    assert fig.axes[0].get_title() == "custom"
    fig = render_scene(_scene().replace(query=None))
    assert fig.axes[0].get_title() == ""


def test_labels_and_highlight():
    fig = render_scene(_scene(), highlight=("box", "tray"))
    texts = {t.get_text(): t for t in fig.axes[0].texts}
    assert set(texts) == {"tray", "box", "cyl", "ball"}
    assert texts["box"].get_fontweight() == "bold"
    assert texts["tray"].get_fontweight() == "bold"
    assert texts["ball"].get_fontweight() == "normal"


def test_highlight_unknown_name_raises():
    with pytest.raises(ValueError, match="nope"):
        render_scene(_scene(), highlight=("nope",))


def test_limits_fit_clustered_objects_with_equal_aspect():
    scene = _scene()
    ax = render_scene(scene).axes[0]
    lims = np.array([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()])
    lower = np.min([o.aabb()[0] for o in scene], axis=0)
    upper = np.max([o.aabb()[1] for o in scene], axis=0)
    # Every object inside the view, the table top (z = 0) included.
    assert np.all(lims[:, 0] < lower) and np.all(lims[:, 1] > upper)
    assert lims[2, 0] <= 0.0
    # Clustered objects: the view is smaller than the table.
    assert lims[0, 1] - lims[0, 0] < 1.2
    assert lims[1, 1] - lims[1, 0] < 0.8
    # Equal scale: the box aspect is proportional to the axis spans.
    spans = lims[:, 1] - lims[:, 0]
    aspect = np.asarray(ax.get_box_aspect(), dtype=np.float64)
    assert_allclose(aspect / aspect[0], spans / spans[0], rtol=1e-6)


def test_path_none_writes_nothing(tmp_path):
    fig = render_scene(_scene())
    assert isinstance(fig, Figure)
    assert list(tmp_path.iterdir()) == []


def test_empty_scene_shows_table(tmp_path):
    path = tmp_path / "empty.png"
    ax = render_scene(Scene(()), path).axes[0]
    assert path.exists()
    assert ax.get_xlim()[1] - ax.get_xlim()[0] >= 1.2


def test_render_grid(tmp_path):
    base = _scene()
    scenes = [base, base.replace(query=None), _scene("blue"), Scene(())]
    path = tmp_path / "grid.png"
    fig = render_grid(scenes, path, ncols=3, titles=["a", None, "c", "d"])
    assert path.read_bytes()[:8] == PNG_MAGIC
    with Image.open(path) as im:
        assert im.size == (1200, 640)  # 3 x 2 panels of 4.0 x 3.2 inches at 100 dpi
    assert [ax.get_title() for ax in fig.axes] == ["a", "", "c", "d"]
    px = _pixels(path)
    assert px.var() > 1e-3
    assert _red_dominant(px).sum() > 100


def test_render_grid_default_titles_and_fewer_scenes(tmp_path):
    path = tmp_path / "grid.png"
    fig = render_grid([_scene()], path)
    with Image.open(path) as im:
        assert im.size == (400, 320)  # one panel: ncols shrinks to the number of scenes
    assert fig.axes[0].get_title() == "in(box,tray)"
    bold = [t.get_text() for t in fig.axes[0].texts if t.get_fontweight() == "bold"]
    assert sorted(bold) == ["box", "tray"]


def test_render_grid_bad_arguments(tmp_path):
    with pytest.raises(ValueError):
        render_grid([], tmp_path / "x.png")
    with pytest.raises(ValueError):
        render_grid([_scene()], tmp_path / "x.png", titles=["a", "b"])
    with pytest.raises(ValueError):
        render_grid([_scene()], tmp_path / "x.png", ncols=0)
