"""Tests of scenegen.shapes and of the geometry of SceneObject (numpy, seeded)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from numpy.testing import assert_allclose

from scenegen.scene import SceneObject
from scenegen.shapes import SHAPE_KINDS, Ball, Box, Cylinder, Tray
from scenegen.transforms import quat_from_axis_angle, quat_to_matrix

TRAYS = [
    Tray((0.30, 0.20, 0.06), 0.01),
    Tray((0.10, 0.40, 0.02), 0.004),
    Tray((0.05, 0.05, 0.30), 0.02),
]


def _random_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _in_tray(t: Tray, p: np.ndarray) -> np.ndarray:
    """Membership in the tray solid, from its definition: outer box minus the open cavity."""
    h = t.half_extents()
    w = t.wall
    outer = np.all(np.abs(p) <= h, axis=-1)
    cavity = (np.abs(p[:, 0]) < h[0] - w) & (np.abs(p[:, 1]) < h[1] - w) & (p[:, 2] > -h[2] + w)
    return outer & ~cavity


def _in_boxes(t: Tray, p: np.ndarray) -> np.ndarray:
    """How many of the tray's boxes contain each point, shape ``n``."""
    return sum(np.all(np.abs(p - c) <= 0.5 * e, axis=-1).astype(int) for c, e in t.boxes())


# ------------------------------------------------------------------------------ volumes
def test_shape_kinds():
    assert dict(SHAPE_KINDS) == {"ball": Ball, "box": Box, "cylinder": Cylinder, "tray": Tray}
    for kind, cls in SHAPE_KINDS.items():
        assert cls.kind == kind


@pytest.mark.parametrize("r", [0.01, 0.05, 1.0])
def test_ball_volume(r):
    assert_allclose(Ball(r).volume(), 4.0 / 3.0 * math.pi * r**3, rtol=1e-12)


@pytest.mark.parametrize("e", [(0.1, 0.2, 0.3), (1.0, 1.0, 1.0), (0.02, 0.5, 0.07)])
def test_box_volume(e):
    assert_allclose(Box(e).volume(), e[0] * e[1] * e[2], rtol=1e-12)
    assert_allclose(Box(e).volume(), trimesh.creation.box(extents=e).volume, rtol=1e-12)


@pytest.mark.parametrize(("r", "h"), [(0.03, 0.12), (0.1, 0.01), (1.0, 2.0)])
def test_cylinder_volume(r, h):
    assert_allclose(Cylinder(r, h).volume(), math.pi * r * r * h, rtol=1e-12)
    # A 512-gon cylinder has volume (n/2) sin(2 pi/n) r^2 h.
    n = 512
    mesh = trimesh.creation.cylinder(radius=r, height=h, sections=n)
    assert_allclose(mesh.volume, 0.5 * n * math.sin(2 * math.pi / n) * r * r * h, rtol=1e-9)


@pytest.mark.parametrize("t", TRAYS)
def test_tray_volume_is_outer_minus_inner(t):
    ex, ey, ez = t.extents
    w = t.wall
    expected = ex * ey * ez - (ex - 2 * w) * (ey - 2 * w) * (ez - w)
    assert_allclose(t.volume(), expected, rtol=1e-12)
    assert_allclose(sum(np.prod(e) for _, e in t.boxes()), expected, rtol=1e-12)
    inner = 2 * t.inner_half_extents()
    assert_allclose(ex * ey * ez - np.prod(inner), expected, rtol=1e-12)


# ------------------------------------------------------------------------------ half extents
def test_half_extents():
    assert_allclose(Ball(0.1).half_extents(), [0.1, 0.1, 0.1])
    assert_allclose(Box((0.1, 0.2, 0.3)).half_extents(), [0.05, 0.1, 0.15])
    assert_allclose(Cylinder(0.1, 0.5).half_extents(), [0.1, 0.1, 0.25])
    t = Tray((0.3, 0.2, 0.06), 0.01)
    assert_allclose(t.half_extents(), [0.15, 0.1, 0.03])
    assert_allclose(t.inner_half_extents(), [0.14, 0.09, 0.025])


def test_com_local_is_origin_except_for_trays():
    for s in (Ball(0.1), Box((0.1, 0.2, 0.3)), Cylinder(0.1, 0.5)):
        assert_allclose(s.com_local(), np.zeros(3), atol=0)


def test_params():
    assert Ball(0.1).params() == {"radius": 0.1}
    assert Box((0.1, 0.2, 0.3)).params() == {"extents": [0.1, 0.2, 0.3]}
    assert Cylinder(0.1, 0.5).params() == {"radius": 0.1, "height": 0.5}
    assert Tray((0.3, 0.2, 0.06), 0.01).params() == {"extents": [0.3, 0.2, 0.06], "wall": 0.01}


def test_boxes_of_non_trays():
    assert Ball(0.1).boxes() == []
    assert Cylinder(0.1, 0.2).boxes() == []
    ((c, e),) = Box((0.1, 0.2, 0.3)).boxes()
    assert_allclose(c, np.zeros(3))
    assert_allclose(e, [0.1, 0.2, 0.3])


# ------------------------------------------------------------------------------ trays
@pytest.mark.parametrize("t", TRAYS)
def test_tray_boxes_tile_the_tray(t):
    boxes = t.boxes()
    assert len(boxes) == 5
    h = t.half_extents()
    for c, e in boxes:
        assert np.all(e > 0)
        assert np.all(c - 0.5 * e >= -h - 1e-12) and np.all(c + 0.5 * e <= h + 1e-12)
    # Floor first, flush with the bottom, full footprint, ``wall`` thick.
    c, e = boxes[0]
    assert_allclose(e, [t.extents[0], t.extents[1], t.wall])
    assert_allclose(c[2] - 0.5 * e[2], -h[2])
    # Walls at -x, +x, -y, +y, reaching the rim.
    for (c, e), axis, sign in zip(boxes[1:], [0, 0, 1, 1], [-1, 1, -1, 1], strict=True):
        assert_allclose(sign * (c[axis] + sign * 0.5 * e[axis]), h[axis])
        assert_allclose(e[axis], t.wall)
        assert_allclose(c[2] + 0.5 * e[2], h[2])
    # Points: inside the solid <=> inside exactly one box (no overlaps, no gaps).
    rng = np.random.default_rng(11)
    p = rng.uniform(-h, h, size=(200_000, 3))
    count = _in_boxes(t, p)
    inside = _in_tray(t, p)
    assert np.all(count <= 1)
    assert np.array_equal(count == 1, inside)


@pytest.mark.parametrize("t", TRAYS)
def test_tray_com_monte_carlo(t):
    rng = np.random.default_rng(1234)
    h = t.half_extents()
    p = rng.uniform(-h, h, size=(1_000_000, 3))
    inside = p[_in_tray(t, p)]
    mc = inside.mean(axis=0)
    sigma = inside.std(axis=0) / math.sqrt(len(inside))
    com = t.com_local()
    assert np.all(np.abs(com - mc) < 5 * sigma + 1e-12), (com, mc, sigma)
    # x, y by symmetry; the floor pulls the centre of mass below the box centre.
    assert_allclose(com[:2], [0.0, 0.0], atol=1e-15)
    assert com[2] < 0.0
    # And the volume fraction agrees with volume().
    frac = len(inside) / len(p)
    assert_allclose(frac * np.prod(2 * h), t.volume(), rtol=5 * math.sqrt((1 - frac) / len(inside)))


@pytest.mark.parametrize("t", TRAYS)
def test_tray_com_voxels(t):
    n = 160
    h = t.half_extents()
    axes = [(np.arange(n) + 0.5) / n * 2 * h[k] - h[k] for k in range(3)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = g[_in_tray(t, g)]
    # Midpoint voxels: error of the order of one voxel.
    assert_allclose(inside.mean(axis=0), t.com_local(), atol=2 * float(h.max()) / n)


# ------------------------------------------------------------------------------ world boxes
def _mesh(shape) -> trimesh.Trimesh:
    if isinstance(shape, Ball):
        return trimesh.creation.icosphere(subdivisions=5, radius=shape.radius)
    if isinstance(shape, Cylinder):
        return trimesh.creation.cylinder(radius=shape.radius, height=shape.height, sections=720)
    if isinstance(shape, Tray):
        parts = []
        for c, e in shape.boxes():
            m = np.eye(4)
            m[:3, 3] = c
            parts.append(trimesh.creation.box(extents=e, transform=m))
        return trimesh.util.concatenate(parts)
    return trimesh.creation.box(extents=shape.extents)


@pytest.mark.parametrize(
    "shape",
    [Ball(0.05), Box((0.2, 0.05, 0.03)), Cylinder(0.03, 0.15), Cylinder(0.1, 0.02), TRAYS[0]],
    ids=["ball", "box", "cylinder", "disc", "tray"],
)
def test_world_half_extents_against_surface_samples(shape):
    rng = np.random.default_rng(7)
    mesh = _mesh(shape)
    samples, _ = trimesh.sample.sample_surface(mesh, 20_000, seed=7)
    local = np.concatenate([mesh.vertices, samples])
    # The tessellated surfaces of balls and cylinders are inscribed: a little inside.
    curved = isinstance(shape, (Ball, Cylinder))
    rtol = 2e-3 if curved else 1e-12
    for q in [np.array([1.0, 0.0, 0.0, 0.0]), *_random_quaternions(rng, 25)]:
        pos = rng.uniform(-0.5, 0.5, size=3)
        obj = SceneObject("o", shape, pos, q)
        world = obj.to_world(local)
        sampled = np.maximum(world.max(0) - pos, pos - world.min(0))
        exact = obj.world_half_extents()
        assert np.all(sampled <= exact * (1 + 1e-12) + 1e-15)
        assert_allclose(sampled, exact, rtol=rtol)
        lo, hi = obj.aabb()
        assert_allclose(lo, pos - exact)
        assert_allclose(hi, pos + exact)
        assert_allclose(obj.bottom_z(), pos[2] - exact[2])
        assert_allclose(obj.top_z(), pos[2] + exact[2])


def test_world_half_extents_axis_aligned():
    b = SceneObject("b", Box((0.2, 0.1, 0.05)), np.zeros(3))
    assert_allclose(b.world_half_extents(), [0.1, 0.05, 0.025])
    q = quat_from_axis_angle([0.0, 0.0, 1.0], math.pi / 2)
    assert_allclose(b.moved(quaternion=q).world_half_extents(), [0.05, 0.1, 0.025], atol=1e-15)
    c = SceneObject(
        "c", Cylinder(0.03, 0.2), np.zeros(3), quat_from_axis_angle([1, 0, 0], math.pi / 2)
    )
    assert_allclose(c.world_half_extents(), [0.03, 0.1, 0.03], atol=1e-15)


# ------------------------------------------------------------------------------ poses
def test_to_world_and_to_local_are_inverse():
    rng = np.random.default_rng(3)
    for q in _random_quaternions(rng, 10):
        obj = SceneObject("o", Box((0.1, 0.2, 0.3)), rng.normal(size=3), q)
        p = rng.normal(size=(50, 3))
        assert_allclose(obj.to_local(obj.to_world(p)), p, atol=1e-12)
        assert_allclose(obj.to_world(p), p @ quat_to_matrix(q).T + obj.position, atol=1e-12)
        assert_allclose(obj.rotation, quat_to_matrix(q), atol=1e-15)


def test_com_and_mass():
    rng = np.random.default_rng(5)
    t = TRAYS[0]
    for q in _random_quaternions(rng, 10):
        obj = SceneObject("t", t, rng.normal(size=3), q)
        assert_allclose(obj.com, obj.to_world(t.com_local()), atol=1e-15)
        assert obj.mass == t.volume()
    ball = SceneObject("b", Ball(0.1), np.array([1.0, 2.0, 3.0]))
    assert_allclose(ball.com, [1.0, 2.0, 3.0])


def test_quaternion_normalised_on_construction():
    obj = SceneObject("o", Ball(0.1), np.zeros(3), np.array([2.0, 0.0, 0.0, 0.0]))
    assert_allclose(obj.quaternion, [1.0, 0.0, 0.0, 0.0])


# ------------------------------------------------------------------------------ main axis
def test_main_axis_undefined():
    rng = np.random.default_rng(9)
    q = _random_quaternions(rng, 1)[0]
    for shape in [
        Ball(0.05),
        Box((0.1, 0.1, 0.1)),  # cube
        Box((0.1, 0.0995, 0.05)),  # longest edge within 1%: not unique
        Box((0.2, 0.2, 0.02)),  # square plate
        TRAYS[0],
    ]:
        obj = SceneObject("o", shape, np.zeros(3), q)
        assert obj.main_axis() is None
        assert obj.tilt() is None


@pytest.mark.parametrize("long_axis", [0, 1, 2])
def test_main_axis_of_elongated_box(long_axis):
    rng = np.random.default_rng(21 + long_axis)
    e = [0.05, 0.03, 0.02]
    e[long_axis] = 0.2
    for q in [np.array([1.0, 0.0, 0.0, 0.0]), *_random_quaternions(rng, 20)]:
        obj = SceneObject("o", Box(tuple(e)), np.zeros(3), q)
        axis = obj.main_axis()
        r = quat_to_matrix(q)
        assert_allclose(axis, r[:, long_axis], atol=1e-12)
        assert_allclose(np.linalg.norm(axis), 1.0, atol=1e-12)
        assert_allclose(obj.tilt(), math.acos(min(1.0, abs(r[2, long_axis]))), atol=1e-12)
        assert 0.0 <= obj.tilt() <= math.pi / 2


def test_main_axis_just_outside_one_percent():
    obj = SceneObject("o", Box((0.1, 0.098, 0.05)), np.zeros(3))
    assert_allclose(obj.main_axis(), [1.0, 0.0, 0.0])


def test_main_axis_of_cylinder():
    rng = np.random.default_rng(33)
    for q in _random_quaternions(rng, 20):
        # Even a flat disc has its axis as main axis.
        for shape in (Cylinder(0.02, 0.2), Cylinder(0.1, 0.01)):
            obj = SceneObject("c", shape, np.zeros(3), q)
            assert_allclose(obj.main_axis(), quat_to_matrix(q)[:, 2], atol=1e-12)


@pytest.mark.parametrize(
    ("axis", "angle", "tilt"),
    [
        ([1.0, 0.0, 0.0], 0.0, 0.0),
        ([1.0, 0.0, 0.0], math.pi / 2, math.pi / 2),
        ([0.0, 1.0, 0.0], math.pi / 6, math.pi / 6),
        ([0.0, 1.0, 0.0], math.pi, 0.0),  # upside down is still upright
        ([1.0, 1.0, 0.0], 2 * math.pi / 3, math.pi / 3),
        ([0.0, 0.0, 1.0], 1.0, 0.0),  # spinning about the vertical
    ],
)
def test_cylinder_tilt(axis, angle, tilt):
    obj = SceneObject("c", Cylinder(0.03, 0.1), np.zeros(3), quat_from_axis_angle(axis, angle))
    assert_allclose(obj.tilt(), tilt, atol=1e-7)
