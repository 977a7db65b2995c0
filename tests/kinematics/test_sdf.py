"""Tests of kinematics.sdf against python-fcl, closed forms, finite differences and loops."""

from __future__ import annotations

import fcl
import numpy as np
import pytest
import torch
from torch.testing import assert_close

from kinematics.sdf import SceneSDF, sdf_ball, sdf_box, sdf_cylinder, sdf_table, sdf_tray
from scenegen.samplers import sample_scenes
from scenegen.scene import Scene, SceneObject, Table
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.transforms import quat_to_matrix

F64 = torch.float64
PROBE = 1e-4  # radius of the FCL sphere standing in for a query point


# ------------------------------------------------------------------------------- helpers
def rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def random_pose(g: np.random.Generator, spread: float = 0.3) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(g.normal(size=4))
    m[:3, 3] = g.uniform(-spread, spread, size=3)
    return m


def t64(a) -> torch.Tensor:
    return torch.as_tensor(np.asarray(a), dtype=F64)


def to_world(pose: np.ndarray, q_local: np.ndarray) -> np.ndarray:
    return q_local @ pose[:3, :3].T + pose[:3, 3]


def fcl_distances(parts, points: np.ndarray) -> np.ndarray:
    """Unsigned FCL distance from a tiny sphere at each point to the nearest part (-1: touch).

    ``parts`` is a list of ``(fcl geometry, 4 x 4 pose)``.
    """
    objs = [fcl.CollisionObject(g, fcl.Transform(m[:3, :3], m[:3, 3])) for g, m in parts]
    req = fcl.DistanceRequest()
    out = np.empty(len(points))
    for i, p in enumerate(points):
        probe = fcl.CollisionObject(fcl.Sphere(PROBE), fcl.Transform(np.eye(3), p))
        ds = [fcl.distance(probe, o, req, fcl.DistanceResult()) for o in objs]
        out[i] = -1.0 if min(ds) < 0 else min(ds)
    return out


def tray_part_poses(pose: np.ndarray, tray: Tray) -> list[tuple[np.ndarray, np.ndarray]]:
    """World pose and extents of each of the tray's five boxes."""
    out = []
    for c, e in tray.boxes():
        m = pose.copy()
        m[:3, 3] = pose[:3, 3] + pose[:3, :3] @ c
        out.append((m, e))
    return out


def rect_distance(q: np.ndarray, rects) -> np.ndarray:
    """Distance from points ``N x 3`` to the nearest of some 3D rectangles (exact).

    A rectangle is ``(centre, u, v, a, b)``: unit in-plane axes ``u, v`` and half sizes ``a, b``.
    """
    best = np.full(len(q), np.inf)
    for c, u, v, a, b in rects:
        d = q - c
        s = np.clip(d @ u, -a, a)
        t = np.clip(d @ v, -b, b)
        best = np.minimum(best, np.linalg.norm(d - s[:, None] * u - t[:, None] * v, axis=1))
    return best


EX, EY, EZ = np.eye(3)


def box_rects(centre, half) -> list:
    """The six faces of an axis-aligned box."""
    c = np.asarray(centre, float)
    hx, hy, hz = half
    rects = []
    for s in (-1.0, 1.0):
        rects.append((c + s * hx * EX, EY, EZ, hy, hz))
        rects.append((c + s * hy * EY, EX, EZ, hx, hz))
        rects.append((c + s * hz * EZ, EX, EY, hx, hy))
    return rects


def tray_rects(tray: Tray) -> list:
    """The 14 rectangles of a tray's surface (local frame), built from its dimensions."""
    hx, hy, hz = 0.5 * np.asarray(tray.extents)
    w = tray.wall
    ix, iy = hx - w, hy - w
    zf = -hz + w  # top of the floor
    mz = 0.5 * (zf + hz)  # middle height of the inner walls
    r = [(-hz * EZ, EX, EY, hx, hy)]  # outer bottom
    for s in (-1.0, 1.0):
        r.append((s * hx * EX, EY, EZ, hy, hz))  # outer sides
        r.append((s * hy * EY, EX, EZ, hx, hz))
        r.append((s * 0.5 * (iy + hy) * EY + hz * EZ, EX, EY, hx, 0.5 * w))  # rim along x
        r.append((s * 0.5 * (ix + hx) * EX + hz * EZ, EX, EY, 0.5 * w, iy))  # rim along y
        r.append((s * ix * EX + mz * EZ, EY, EZ, iy, 0.5 * (hz - zf)))  # inner walls
        r.append((s * iy * EY + mz * EZ, EX, EZ, ix, 0.5 * (hz - zf)))
    r.append((zf * EZ, EX, EY, ix, iy))  # cavity floor
    return r


def in_tray(q: np.ndarray, tray: Tray) -> np.ndarray:
    h = 0.5 * np.asarray(tray.extents)
    w = tray.wall
    in_outer = np.all(np.abs(q) < h, axis=1)
    in_cavity = (np.abs(q[:, 0]) < h[0] - w) & (np.abs(q[:, 1]) < h[1] - w) & (q[:, 2] > -h[2] + w)
    return in_outer & ~in_cavity


def fd_grad(f, p: torch.Tensor, h: float = 1e-6) -> torch.Tensor:
    """Central finite differences of ``f: N x 3 -> N`` (pointwise), shape ``N x 3``."""
    cols = []
    for k in range(3):
        e = torch.zeros_like(p)
        e[:, k] = h
        cols.append((f(p + e) - f(p - e)) / (2 * h))
    return torch.stack(cols, -1)


def autograd(f, p: torch.Tensor) -> torch.Tensor:
    x = p.clone().requires_grad_(True)
    (g,) = torch.autograd.grad(f(x).sum(), x)
    return g


# The shapes the primitive tests use, with their python-fcl counterparts.
BOX_HALF = np.array([0.04, 0.1, 0.025])
CYL_R, CYL_HH = 0.035, 0.06
BALL_R = 0.05
TRAY = Tray((0.3, 0.2, 0.08), 0.01)


# ------------------------------------------------------------------- primitives vs python-fcl
def test_ball_matches_fcl_outside_and_closed_form_inside():
    g = rng(0)
    c = g.uniform(-0.2, 0.2, 3)
    p = c + g.uniform(-0.1, 0.1, (400, 3))
    got = sdf_ball(t64(p)[None], t64(c)[None], BALL_R)[0].numpy()
    m = np.eye(4)
    m[:3, 3] = c
    d = fcl_distances([(fcl.Sphere(BALL_R), m)], p)
    out = d > 0
    assert out.sum() > 200
    assert_close(t64(got[out] - PROBE), t64(d[out]), atol=1e-10, rtol=0)
    r = np.linalg.norm(p - c, axis=1)
    inside = r < BALL_R
    assert inside.sum() > 20
    assert_close(t64(got[inside]), t64(r[inside] - BALL_R), atol=1e-12, rtol=0)


def test_box_matches_fcl_outside_and_faces_inside():
    g = rng(1)
    pose = random_pose(g)
    q = g.uniform(-1, 1, (600, 3)) * (BOX_HALF + 0.08)
    p = to_world(pose, q)
    got = sdf_box(t64(p)[None], t64(pose)[None], t64(BOX_HALF)[None])[0].numpy()
    d = fcl_distances([(fcl.Box(*(2 * BOX_HALF)), pose)], p)
    out = d > 0
    assert out.sum() > 300
    assert_close(t64(got[out] - PROBE), t64(d[out]), atol=1e-10, rtol=0)
    inside = np.all(np.abs(q) < BOX_HALF, axis=1)
    assert inside.sum() > 20
    ref = rect_distance(q, box_rects(np.zeros(3), BOX_HALF))
    assert_close(t64(got[inside]), t64(-ref[inside]), atol=1e-12, rtol=0)
    assert_close(t64(got[~inside]), t64(ref[~inside]), atol=1e-12, rtol=0)


def test_cylinder_matches_fcl_outside_and_closed_form_inside():
    g = rng(2)
    pose = random_pose(g)
    q = g.uniform(-1, 1, (600, 3)) * (np.array([CYL_R, CYL_R, CYL_HH]) + 0.06)
    p = to_world(pose, q)
    got = sdf_cylinder(t64(p)[None], t64(pose)[None], CYL_R, CYL_HH)[0].numpy()
    d = fcl_distances([(fcl.Cylinder(CYL_R, 2 * CYL_HH), pose)], p)
    out = d > 0
    assert out.sum() > 300
    assert_close(t64(got[out] - PROBE), t64(d[out]), atol=1e-10, rtol=0)
    r = np.linalg.norm(q[:, :2], axis=1)
    inside = (r < CYL_R) & (np.abs(q[:, 2]) < CYL_HH)
    assert inside.sum() > 20
    depth = np.minimum(CYL_R - r, CYL_HH - np.abs(q[:, 2]))
    assert_close(t64(got[inside]), t64(-depth[inside]), atol=1e-12, rtol=0)


def test_cylinder_inside_against_dense_surface_samples():
    g = rng(3)
    q = g.uniform(-1, 1, (40, 3)) * np.array([CYL_R, CYL_R, CYL_HH]) * 0.7
    n = 400
    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    zs = np.linspace(-CYL_HH, CYL_HH, n)
    side = np.stack([np.repeat(CYL_R * np.cos(th), n), np.repeat(CYL_R * np.sin(th), n)], 1)
    side = np.concatenate([side, np.tile(zs, n)[:, None]], 1)
    rs = np.sqrt(np.linspace(0, 1, n)) * CYL_R
    disc = np.stack([np.outer(rs, np.cos(th)).ravel(), np.outer(rs, np.sin(th)).ravel()], 1)
    caps = [np.concatenate([disc, np.full((len(disc), 1), s * CYL_HH)], 1) for s in (-1, 1)]
    surf = t64(np.concatenate([side, *caps]))
    brute = -torch.cdist(t64(q), surf).amin(1)
    got = sdf_cylinder(t64(q)[None], torch.eye(4, dtype=F64)[None], CYL_R, CYL_HH)[0]
    assert (got < 0).all()
    # the sampled surface is a polygonal approximation: accurate to ~ spacing^2 / radius
    assert_close(got, brute, atol=2e-5, rtol=0)


def test_tray_matches_fcl_five_boxes_outside_and_surface_inside():
    g = rng(4)
    pose = random_pose(g)
    q = g.uniform(-1, 1, (800, 3)) * (0.5 * np.asarray(TRAY.extents) + 0.05)
    p = to_world(pose, q)
    ext, wall = t64(TRAY.extents), torch.tensor(TRAY.wall, dtype=F64)
    got = sdf_tray(t64(p)[None], t64(pose)[None], ext[None], wall[None])[0].numpy()
    parts = [(fcl.Box(*e), m) for m, e in tray_part_poses(pose, TRAY)]
    d = fcl_distances(parts, p)
    out = d > 0
    assert out.sum() > 300
    assert ((q[out, 2] > 0) & (np.abs(q[out, 0]) < 0.1)).sum() > 20  # some inside the opening
    assert_close(t64(got[out] - PROBE), t64(d[out]), atol=1e-10, rtol=0)
    # the exact surface distance from the tray's 14 face rectangles, inside and outside
    ref = rect_distance(q, tray_rects(TRAY))
    inside = in_tray(q, TRAY)
    assert inside.sum() > 30
    assert_close(t64(got[inside]), t64(-ref[inside]), atol=1e-12, rtol=0)
    assert_close(t64(got[~inside]), t64(ref[~inside]), atol=1e-12, rtol=0)


def test_tray_inside_near_the_joints_of_its_boxes_is_exact():
    # in the -x wall just above the floor: the floor/wall joint is 1 mm below, the depth is
    # the distance to the outer side (4 mm), not to the internal face (which would say 1 mm)
    h = 0.5 * np.asarray(TRAY.extents)
    q = np.array([[-h[0] + 0.004, 0.0, -h[2] + TRAY.wall + 0.001]])
    got = sdf_tray(t64(q)[None], torch.eye(4, dtype=F64)[None], t64(TRAY.extents)[None], 0.01)
    assert_close(got[0], t64([-0.004]), atol=1e-15, rtol=0)
    # exactly on the internal face between the floor and that wall: inside, not on the surface
    q[0, 2] = -h[2] + TRAY.wall
    got = sdf_tray(t64(q)[None], torch.eye(4, dtype=F64)[None], t64(TRAY.extents)[None], 0.01)
    assert_close(got[0], t64([-0.004]), atol=1e-15, rtol=0)


def test_table_slab():
    g = rng(5)
    ext = np.array([1.2, 0.8])
    p = g.uniform(-1, 1, (500, 3)) * np.array([0.7, 0.5, 0.1])
    got = sdf_table(t64(p)[None], t64(ext), thickness=0.05)[0].numpy()
    m = np.eye(4)
    m[2, 3] = -0.025
    d = fcl_distances([(fcl.Box(1.2, 0.8, 0.05), m)], p)
    out = d > 0
    assert_close(t64(got[out] - PROBE), t64(d[out]), atol=1e-10, rtol=0)
    ref = rect_distance(p, box_rects([0.0, 0.0, -0.025], [0.6, 0.4, 0.025]))
    sign = np.where(np.all(np.abs(p - [0, 0, -0.025]) < [0.6, 0.4, 0.025], axis=1), -1.0, 1.0)
    assert_close(t64(got), t64(sign * ref), atol=1e-12, rtol=0)
    # above the middle of the top, the distance is the height
    assert_close(sdf_table(t64([[[0.1, 0.2, 0.3]]]), [1.2, 0.8]), t64([[0.3]]))


# ----------------------------------------------------------------------------- gradients
def _fns():
    """Pointwise SDFs ``N x 3 -> N`` at fixed random poses, with a kink-free-region test."""
    g = rng(6)
    pb, pc, pt = random_pose(g), random_pose(g), random_pose(g)
    c = g.uniform(-0.2, 0.2, 3)

    def loc(pose, p):
        return (p - pose[:3, 3]) @ pose[:3, :3]

    def box_ok(p):
        q = np.abs(loc(pb, p))
        gap = np.sort(BOX_HALF - q, axis=1)
        inside = np.all(q < BOX_HALF, axis=1)
        act = np.argmin(BOX_HALF - q, axis=1)
        away = (gap[:, 1] - gap[:, 0] > 1e-4) & (q[np.arange(len(q)), act] > 1e-4)
        return ~inside | away

    def cyl_ok(p):
        q = loc(pc, p)
        r = np.linalg.norm(q[:, :2], axis=1)
        z = np.abs(q[:, 2])
        inside = (r < CYL_R) & (z < CYL_HH)
        dr, dz = CYL_R - r, CYL_HH - z
        away = (np.abs(dr - dz) > 1e-4) & np.where(dr < dz, r > 1e-4, z > 1e-4)
        return ~inside | away

    def tray_ok(p):
        q = loc(pt, p)
        dist = []
        for rect in tray_rects(TRAY):
            dist.append(rect_distance(q, [rect]))
        dist = np.sort(np.stack(dist, 1), axis=1)
        return dist[:, 1] - dist[:, 0] > 1e-4

    ext = t64(TRAY.extents)
    return {
        "ball": (
            lambda p: sdf_ball(p[None], t64(c)[None], BALL_R)[0],
            lambda p: np.linalg.norm(p - c, axis=1) > 1e-3,
            c,
        ),
        "box": (lambda p: sdf_box(p[None], t64(pb)[None], t64(BOX_HALF)[None])[0], box_ok, pb),
        "cylinder": (lambda p: sdf_cylinder(p[None], t64(pc)[None], CYL_R, CYL_HH)[0], cyl_ok, pc),
        "tray": (lambda p: sdf_tray(p[None], t64(pt)[None], ext[None], 0.01)[0], tray_ok, pt),
        "table": (lambda p: sdf_table(p[None], [1.2, 0.8])[0], None, None),
    }


@pytest.mark.parametrize("kind", ["ball", "box", "cylinder", "tray", "table"])
def test_gradients_match_finite_differences_and_have_unit_norm(kind):
    f, ok, where = _fns()[kind]
    g = rng(7)
    u = g.uniform(-1, 1, (600, 3))
    if kind == "table":
        p = u * np.array([0.7, 0.5, 0.1])
        sel = np.abs(np.abs(p) - [0.6, 0.4, 0.0]).min(1) > 1e-4
    elif kind == "ball":
        p = where + 0.1 * u
        sel = ok(p)
    else:
        half = {
            "box": BOX_HALF,
            "cylinder": [CYL_R, CYL_R, CYL_HH],
            "tray": 0.5 * np.asarray(TRAY.extents),
        }[kind]
        p = to_world(where, u * (np.asarray(half) + 0.05))
        sel = ok(p)
    pt = t64(p[sel])
    val = f(pt)
    pt = pt[val.abs() > 2e-3]  # not on the surface, where the SDF has a kink
    assert len(pt) > 200
    ga = autograd(f, pt)
    assert_close(ga, fd_grad(f, pt), atol=1e-6, rtol=0)
    assert_close(ga.norm(dim=1), torch.ones(len(pt), dtype=F64), atol=1e-9, rtol=0)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_gradients_are_finite_at_degenerate_points(dtype):
    h = torch.tensor([0.04, 0.1, 0.025], dtype=dtype)
    eye = torch.eye(4, dtype=dtype)[None]
    special = torch.tensor(
        [
            [0.0, 0.0, 0.0],  # centre, on the axis
            [0.0, 0.0, 0.025],  # centre of a face
            [0.04, 0.1, 0.025],  # a corner
            [0.04, 0.0, 0.025],  # an edge
            [0.0, 0.0, 0.5],  # on the axis, outside
            [0.035, 0.0, 0.06],  # cylinder rim
            [-0.14, 0.0, -0.03],  # tray: on the joint of the floor and the -x wall
            [-0.15, -0.1, -0.04],  # tray: outer corner
            [0.0, 0.0, -0.03],  # tray: top of the floor
        ],
        dtype=dtype,
    )[None]
    fns = [
        lambda p: sdf_ball(p, torch.zeros(1, 3, dtype=dtype), 0.05),
        lambda p: sdf_box(p, eye, h[None]),
        lambda p: sdf_cylinder(p, eye, 0.035, 0.06),
        lambda p: sdf_tray(p, eye, torch.tensor([[0.3, 0.2, 0.08]], dtype=dtype), 0.01),
        lambda p: sdf_table(p, [1.2, 0.8]),
    ]
    for f in fns:
        x = special.clone().requires_grad_(True)
        val = f(x)
        (gx,) = torch.autograd.grad(val.sum(), x)
        assert torch.isfinite(val).all()
        assert torch.isfinite(gx).all()
        assert val.dtype == dtype


def test_gradients_with_respect_to_parameters():
    g = rng(8)
    p = t64(g.uniform(-0.3, 0.3, (1, 20, 3)))
    pose = t64(random_pose(g, 0.05))[None].requires_grad_(True)
    half = t64(BOX_HALF)[None].requires_grad_(True)
    radius = torch.tensor([0.03], dtype=F64, requires_grad=True)
    hh = torch.tensor([0.05], dtype=F64, requires_grad=True)
    ext = t64(TRAY.extents)[None].requires_grad_(True)
    wall = torch.tensor([0.01], dtype=F64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b: sdf_box(p, a, b), (pose, half))
    assert torch.autograd.gradcheck(lambda a, r, z: sdf_cylinder(p, a, r, z), (pose, radius, hh))
    assert torch.autograd.gradcheck(lambda a, e, w: sdf_tray(p, a, e, w), (pose, ext, wall))
    assert torch.autograd.gradcheck(lambda c, r: sdf_ball(p, c, r), (pose[:, :3, 3], radius))


# ------------------------------------------------------------------------------ batching
def test_leading_batch_dims_equal_a_loop():
    g = rng(9)
    pts = t64(g.uniform(-0.3, 0.3, (2, 3, 50, 3)))
    poses = t64(np.stack([[random_pose(g) for _ in range(3)] for _ in range(2)]))
    half = t64(g.uniform(0.01, 0.1, (2, 3, 3)))
    rad = t64(g.uniform(0.01, 0.1, (2, 3)))
    hh = t64(g.uniform(0.01, 0.1, (2, 3)))
    ext = t64(np.array(TRAY.extents) * g.uniform(0.8, 1.2, (2, 3, 3)))
    wall = t64(g.uniform(0.005, 0.02, (2, 3)))
    batched = {
        "ball": sdf_ball(pts, poses[..., :3, 3], rad),
        "box": sdf_box(pts, poses, half),
        "cylinder": sdf_cylinder(pts, poses, rad, hh),
        "tray": sdf_tray(pts, poses, ext, wall),
    }
    for i in range(2):
        for j in range(3):
            p = pts[i, j][None]
            one = {
                "ball": sdf_ball(p, poses[i, j, :3, 3][None], rad[i, j][None]),
                "box": sdf_box(p, poses[i, j][None], half[i, j][None]),
                "cylinder": sdf_cylinder(p, poses[i, j][None], rad[i, j][None], hh[i, j][None]),
                "tray": sdf_tray(p, poses[i, j][None], ext[i, j][None], wall[i, j][None]),
            }
            for k, v in one.items():
                assert_close(batched[k][i, j], v[0], atol=0, rtol=0)
    # points shared by a batch of poses: broadcasting 1 x P x 3 against N x 4 x 4
    shared = sdf_box(pts[0, 0][None], poses[0], half[0])
    assert shared.shape == (3, 50)
    for j in range(3):
        assert_close(shared[j], sdf_box(pts[0, 0][None], poses[0, j][None], half[0, j][None])[0])


# ------------------------------------------------------------------------------- SceneSDF
def obj_pose(o: SceneObject) -> torch.Tensor:
    m = np.eye(4)
    m[:3, :3] = o.rotation
    m[:3, 3] = o.position
    return t64(m)


def per_object(o: SceneObject, p: torch.Tensor) -> torch.Tensor:
    """``P x 3 -> P`` through the primitive functions, one object at a time."""
    s, m = o.shape, obj_pose(o)[None]
    if isinstance(s, Ball):
        return sdf_ball(p[None], t64(o.position)[None], s.radius)[0]
    if isinstance(s, Box):
        return sdf_box(p[None], m, t64(s.half_extents())[None])[0]
    if isinstance(s, Cylinder):
        return sdf_cylinder(p[None], m, s.radius, 0.5 * s.height)[0]
    assert isinstance(s, Tray)
    return sdf_tray(p[None], m, t64(s.extents)[None], s.wall)[0]


def fcl_parts(o: SceneObject) -> list:
    s, r = o.shape, o.rotation
    if isinstance(s, Ball):
        geoms = [(fcl.Sphere(s.radius), np.zeros(3))]
    elif isinstance(s, Cylinder):
        geoms = [(fcl.Cylinder(s.radius, s.height), np.zeros(3))]
    else:
        geoms = [(fcl.Box(*e), c) for c, e in s.boxes()]
    out = []
    for geom, c in geoms:
        m = np.eye(4)
        m[:3, :3] = r
        m[:3, 3] = o.position + r @ c
        out.append((geom, m))
    return out


SCENES = [*sample_scenes("cleanup", 5, seed=0), *sample_scenes("inside", 5, seed=0)]


def scene_points(scene: Scene, g: np.random.Generator, n: int = 200) -> np.ndarray:
    """Points around the objects (near each object and above the table)."""
    near = [o.position + g.uniform(-0.12, 0.12, (n // len(scene), 3)) for o in scene]
    return np.concatenate([*near, g.uniform([-0.6, -0.4, -0.03], [0.6, 0.4, 0.3], (n, 3))])


@pytest.mark.parametrize("i", range(len(SCENES)))
def test_scene_sdf_equals_per_object_evaluation(i):
    scene = SCENES[i]
    sdf = SceneSDF.from_scene(scene)
    assert sdf.names == (*scene.names, "table")
    g = rng(10 + i)
    p = t64(scene_points(scene, g))
    d = sdf(p)
    assert d.shape == (len(p), len(scene) + 1)
    for m, o in enumerate(scene):
        assert_close(d[:, m], per_object(o, p), atol=1e-15, rtol=0)
    assert_close(d[:, -1], sdf_table(p[None], list(scene.table.extents))[0], atol=0, rtol=0)
    # leading batch dimensions
    pb = p.reshape(2, -1, 3)
    assert_close(sdf(pb), d.reshape(2, -1, len(scene) + 1), atol=0, rtol=0)


@pytest.mark.parametrize("i", [0, 2, 5, 6])
def test_scene_sdf_matches_fcl(i):
    scene = SCENES[i]
    sdf = SceneSDF.from_scene(scene, include_table=False)
    g = rng(20 + i)
    pn = scene_points(scene, g, 100)
    d = sdf(t64(pn)).numpy()
    for m, o in enumerate(scene):
        ref = fcl_distances(fcl_parts(o), pn)
        out = ref > 0
        assert out.sum() > 30
        assert_close(t64(d[out, m] - PROBE), t64(ref[out]), atol=1e-10, rtol=0)


def test_min_with_exclude():
    scene = SCENES[2]
    sdf = SceneSDF.from_scene(scene)
    p = t64(scene_points(scene, rng(30)))
    d = sdf(p)
    assert_close(sdf.min(p), d.amin(-1), atol=0, rtol=0)
    drop = [scene.names[1], "table"]
    keep = [m for m, n in enumerate(sdf.names) if n not in drop]
    assert_close(sdf.min(p, exclude=drop), d[:, keep].amin(-1), atol=0, rtol=0)
    assert sdf.min(p[None].expand(3, -1, -1), exclude=drop).shape == (3, len(p))


def test_with_pose_moves_exactly_one_object_and_keeps_gradients():
    scene = SCENES[5]
    sdf = SceneSDF.from_scene(scene)
    p = t64(scene_points(scene, rng(31)))
    before = sdf(p)
    for name in scene.names:
        o = scene[name]
        new_pose = obj_pose(o).clone()
        new_pose[:3, 3] += t64([0.05, -0.02, 0.03])
        moved = sdf.with_pose(name, new_pose)
        after = moved(p)
        m = sdf.index(name)
        others = [k for k in range(len(sdf)) if k != m]
        assert_close(after[:, others], before[:, others], atol=0, rtol=0)
        shifted = SceneObject(o.name, o.shape, new_pose[:3, 3].numpy(), o.quaternion)
        assert_close(after[:, m], per_object(shifted, p), atol=1e-15, rtol=0)
        assert not torch.equal(after[:, m], before[:, m])
        if o.kind == "ball":  # a ball's pose carries its centre only
            assert_close(moved.pose(name)[:3, 3], new_pose[:3, 3], atol=1e-15, rtol=0)
        else:
            assert_close(moved.pose(name), new_pose, atol=1e-15, rtol=0)
    assert_close(sdf(p), before, atol=0, rtol=0)  # the original is unchanged
    # batched poses broadcast with the points' batch dims; gradients reach the pose
    name = next(o.name for o in scene if o.kind != "ball")
    g = rng(32)
    poses = t64(np.stack([random_pose(g, 0.2) for _ in range(4)])).requires_grad_(True)
    moved = sdf.with_pose(name, poses)
    pts = p[None].expand(4, -1, -1)
    d = moved(pts)
    assert d.shape == (4, len(p), len(sdf))
    assert moved(p).shape == (4, len(p), len(sdf))  # unbatched points broadcast too
    m = sdf.index(name)
    for b in range(4):
        assert_close(d[b], sdf.with_pose(name, poses[b].detach())(p), atol=0, rtol=0)
    (gp,) = torch.autograd.grad(moved.min(pts).sum(), poses)
    assert torch.isfinite(gp).all() and gp.abs().sum() > 0
    assert d[:, :, m].requires_grad


def test_scene_sdf_float32_and_empty_kinds():
    scene = Scene(
        (SceneObject("c1", Cylinder(0.03, 0.1), np.array([0.1, 0.0, 0.05])),), Table((1.0, 0.6))
    )
    sdf32 = SceneSDF.from_scene(scene, dtype=torch.float32)
    p = torch.tensor([[0.1, 0.0, 0.3], [0.0, 0.0, 0.2]])
    d = sdf32(p)
    assert d.dtype == torch.float32 and d.shape == (2, 2)
    assert_close(d, SceneSDF.from_scene(scene)(p.double()).float())
    assert_close(sdf32.to(dtype=F64)(p.double()), SceneSDF.from_scene(scene)(p.double()))
    nothing = SceneSDF.from_scene(Scene(()), include_table=False)
    assert nothing(p.double()).shape == (2, 0)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_matches_cpu():
    scene = SCENES[0]
    p = t64(scene_points(scene, rng(33)))
    cpu = SceneSDF.from_scene(scene)
    gpu = SceneSDF.from_scene(scene, device="cuda")
    assert_close(gpu(p.cuda()).cpu(), cpu(p))
    assert_close(gpu.min(p.cuda(), exclude=["t1"]).cpu(), cpu.min(p, exclude=["t1"]))
    x = p.cuda().requires_grad_(True)
    (gx,) = torch.autograd.grad(gpu.min(x).sum(), x)
    y = p.clone().requires_grad_(True)
    (gy,) = torch.autograd.grad(cpu.min(y).sum(), y)
    assert_close(gx.cpu(), gy)
    moved = gpu.with_pose("b1", torch.eye(4, dtype=F64, device="cuda").expand(3, 4, 4))
    assert moved(p.cuda()).shape == (3, len(p), len(cpu))


# -------------------------------------------------------------------------------- errors
def test_bad_input_raises_naming_the_argument():
    eye = torch.eye(4, dtype=F64)[None]
    p = torch.zeros(1, 5, 3, dtype=F64)
    with pytest.raises(ValueError, match="points"):
        sdf_box(torch.zeros(1, 5, 2, dtype=F64), eye, t64([[0.1, 0.1, 0.1]]))
    with pytest.raises(ValueError, match="points"):
        sdf_ball(torch.zeros(3, dtype=F64), torch.zeros(3, dtype=F64), 0.1)
    bad = p.clone()
    bad[0, 2, 1] = float("nan")
    for f in (
        lambda x: sdf_ball(x, torch.zeros(1, 3, dtype=F64), 0.1),
        lambda x: sdf_cylinder(x, eye, 0.1, 0.1),
        lambda x: sdf_table(x, [1.0, 1.0]),
    ):
        with pytest.raises(ValueError, match=r"points.*non-finite"):
            f(bad)
    with pytest.raises(ValueError, match="non-finite"):
        sdf_tray(p + float("inf"), eye, t64([[0.3, 0.2, 0.1]]), 0.01)
    with pytest.raises(ValueError, match="pose"):
        sdf_box(p, torch.eye(3, dtype=F64)[None], t64([[0.1, 0.1, 0.1]]))
    with pytest.raises(ValueError, match="half_extents"):
        sdf_box(p, eye, t64([[0.1, 0.1]]))
    with pytest.raises(ValueError, match="centre"):
        sdf_ball(p, torch.zeros(1, 2, dtype=F64), 0.1)
    with pytest.raises(ValueError, match="extents"):
        sdf_tray(p, eye, t64([[0.3, 0.2]]), 0.01)
    with pytest.raises(ValueError, match="extents"):
        sdf_table(p, [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="thickness"):
        sdf_table(p, [1.0, 1.0], thickness=0.0)

    scene = SCENES[0]
    sdf = SceneSDF.from_scene(scene)
    with pytest.raises(KeyError, match="nope"):
        sdf.with_pose("nope", torch.eye(4, dtype=F64))
    with pytest.raises(KeyError, match="exclude"):
        sdf.min(p[0], exclude=["nope"])
    with pytest.raises(ValueError, match="sequence"):
        sdf.min(p[0], exclude="t1")
    with pytest.raises(ValueError, match="no body"):
        sdf.min(p[0], exclude=sdf.names)
    with pytest.raises(ValueError, match="table"):
        sdf.with_pose("table", torch.eye(4, dtype=F64))
    with pytest.raises(ValueError, match="pose"):
        sdf.with_pose("t1", torch.eye(3, dtype=F64))
    with pytest.raises(ValueError, match="pose"):
        sdf.with_pose("t1", torch.eye(4, dtype=torch.float32))
    with pytest.raises(ValueError, match="pose"):
        sdf.with_pose("t1", torch.full((4, 4), float("nan"), dtype=F64))
    with pytest.raises(ValueError, match="points"):
        sdf(p.float())
    with pytest.raises(ValueError, match="points"):
        sdf(torch.zeros(4, 4, dtype=F64))
