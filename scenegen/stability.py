"""The analytic steadiness check: would anything move if the scene were released at rest?

A scene is *steady* when

1. no object penetrates another object or the table by more than ``tol.contact``;
2. every object rests on the table or on other objects: its lowest face, line or point lies on
   a horizontal, upward-facing surface (the table top, the top face of a box lying flat or of a
   standing cylinder, the floor or the rim of an upright tray), or it leans (see below);
3. every stack is statically stable: the centre of mass of an object *and everything it
   carries* (directly or through other objects) lies inside its support region, the convex
   hull of its contact regions with its supports, by at least ``tol.support_margin``.

How each object rests is decided from its orientation (its *rest mode*, :class:`RestMode`):

- ``FLAT``: a box with a face down, a standing cylinder, an upright tray. Its support region is
  the convex hull of the intersections of its bottom face with the top surfaces it lies on.
- ``POINT``: a ball. It rests on one point, which must lie on a top surface (at least
  ``tol.support_margin`` inside its edge). A ball carries nothing: anything on a ball falls.
- ``LINE``: a lying cylinder (axis horizontal). It rests on a line; its centre must lie inside
  the supported part of that line. It rolls only if pushed sideways, so it is steady on a flat
  surface, but it carries nothing.
- ``LEAN``: a box tilted about one horizontal edge, with that edge on the table and its upper
  edge against the vertical face of a box or an upright tray. With the pivot edge on the table,
  the centre of mass a horizontal distance ``x`` beyond the pivot (towards the wall) and the wall
  contact at height ``h``, the box leans when ``x >= tol.lean_margin`` (else it would fall back
  onto its face) and holds when the friction it needs at the pivot, ``x / h`` times its weight
  (a frictionless wall is assumed: conservative), is at most ``tol.friction`` times its weight.
  A leaning box carries nothing.
- ``TILTED``: anything else (a box balanced on an edge, a leaning cylinder, a tilted tray): not
  steady, reported as such.

Objects carried by several supports (a bridge) are counted in full in the load of each support,
which is conservative. The check runs in about a millisecond for six objects; it is the check
the samplers use. :mod:`scenegen.physics` provides the independent MuJoCo check.
"""

from __future__ import annotations

import dataclasses
import enum
import itertools
import math

import numpy as np
from numpy.typing import NDArray

from scenegen.collision import CollisionBackend, default_backend, penetrations
from scenegen.geometry2d import (
    clip_polygon,
    clip_segment,
    convex_hull,
    inside_distance,
    rectangle,
    regular_polygon,
)
from scenegen.scene import Scene, SceneObject, Table
from scenegen.shapes import Ball, Cylinder, Tray
from scenegen.tolerance import tol

__all__ = [
    "TABLE",
    "Issue",
    "RestMode",
    "SteadyReport",
    "check_steady",
    "is_steady",
    "rest_mode",
    "supported_by_table_alone",
    "top_surfaces",
]

Array = NDArray[np.float64]
DISC_SIDES = 16
"""A cylinder's end face is this regular polygon, inscribed (conservative by 2% of the radius)."""
TABLE = "table"
"""The name under which the table appears among supports."""


class RestMode(enum.Enum):
    """How an object can rest, decided from its shape and orientation."""

    FLAT = "flat"
    POINT = "point"
    LINE = "line"
    LEAN = "lean"
    TILTED = "tilted"


@dataclasses.dataclass(frozen=True)
class Issue:
    """One reason why a scene is not steady.

    Attributes:
        object: Name of the object concerned.
        code: Machine-readable kind: ``penetration``, ``floating``, ``tilted``, ``off_support``,
            ``carried_by_unstable``, ``lean``.
        message: A sentence for people.
    """

    object: str
    code: str
    message: str

    def __str__(self) -> str:
        return f"{self.object}: {self.message}"


@dataclasses.dataclass(frozen=True)
class SteadyReport:
    """The result of :func:`check_steady`.

    Attributes:
        issues: Every reason found (empty when steady).
        supports: For each object, the names of what it rests on (``"table"`` for the table).
        modes: For each object, its rest mode.
        margins: For each object that rests, how far (metres) the centre of mass of its load
            lies inside its support region (negative: outside).
    """

    issues: tuple[Issue, ...]
    supports: dict[str, tuple[str, ...]]
    modes: dict[str, RestMode]
    margins: dict[str, float]

    @property
    def steady(self) -> bool:
        """Whether nothing would move."""
        return not self.issues

    def __bool__(self) -> bool:
        return self.steady

    def unsteady_objects(self) -> list[str]:
        """Names of the objects with an issue, in order of first mention."""
        return list(dict.fromkeys(i.object for i in self.issues))

    def __str__(self) -> str:
        if self.steady:
            return "steady"
        return "not steady: " + "; ".join(str(i) for i in self.issues)


# --------------------------------------------------------------------------- geometry helpers
def _corners(center: Array, rot: Array, half: Array) -> Array:
    s = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
    return center + (s * half) @ rot.T


_FACE_SIGNS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def _flat_face(center: Array, rot: Array, half: Array, top: bool) -> tuple[float, Array]:
    """Height and counter-clockwise xy polygon of the top (or bottom) face of a flat box."""
    k = int(np.argmax(np.abs(rot[2, :])))
    i, j = (a for a in range(3) if a != k)
    up = 1.0 if (rot[2, k] > 0) == top else -1.0
    c = center + up * half[k] * rot[:, k]
    e = np.stack([half[i] * rot[:, i], half[j] * rot[:, j]])  # 2 x 3
    pts = c + _FACE_SIGNS @ e  # 4 x 3
    xy = pts[:, :2]
    d1, d2 = xy[1] - xy[0], xy[2] - xy[1]
    if d1[0] * d2[1] - d1[1] * d2[0] < 0:
        xy = xy[::-1]
    z = pts[:, 2]
    return float(z.max() if top else z.min()), np.ascontiguousarray(xy)


def rest_mode(obj: SceneObject) -> RestMode:
    """How an object rests, from its shape and orientation.

    Args:
        obj: The object.

    Returns:
        Its :class:`RestMode`.
    """
    s = obj.shape
    if isinstance(s, Ball):
        return RestMode.POINT
    r = obj.rotation
    up = np.abs(r[2, :])  # |cos| of each local axis with the vertical
    c, sn = math.cos(tol.axis_angle), math.sin(tol.axis_angle)
    if isinstance(s, Cylinder):
        if up[2] >= c:
            return RestMode.FLAT
        if up[2] <= sn:
            return RestMode.LINE
        return RestMode.TILTED
    if isinstance(s, Tray):
        return RestMode.FLAT if r[2, 2] >= c else RestMode.TILTED
    if np.any(up >= c):
        return RestMode.FLAT
    if np.any(up <= sn):
        return RestMode.LEAN
    return RestMode.TILTED


def _footprint(obj: SceneObject, mode: RestMode) -> tuple[float, Array]:
    """Height and xy shape of what the object rests on: polygon, segment or point."""
    s = obj.shape
    r = obj.rotation
    if mode is RestMode.POINT:
        return obj.bottom_z(), obj.position[None, :2].copy()
    if isinstance(s, Cylinder):
        a = r[:, 2]
        if mode is RestMode.FLAT:
            end = obj.position - np.sign(a[2]) * 0.5 * s.height * a
            return obj.bottom_z(), regular_polygon(end[:2], s.radius, DISC_SIDES)
        ends = np.stack([obj.position - 0.5 * s.height * a, obj.position + 0.5 * s.height * a])
        return obj.bottom_z(), ends[:, :2]
    corners = _corners(obj.position, r, s.half_extents())
    if mode is RestMode.LEAN:
        idx = np.argsort(corners[:, 2], kind="stable")[:2]
        return float(corners[idx, 2].min()), corners[idx, :2]
    return _flat_face(obj.position, r, s.half_extents(), top=False)


def top_surfaces(obj: SceneObject) -> list[tuple[float, Array]]:
    """The horizontal, upward-facing surfaces an object offers to others.

    Args:
        obj: The object.

    Returns:
        ``(height, polygon)`` pairs, polygons of shape ``M x 2`` (counter-clockwise). Empty for
        objects that carry nothing (balls, lying cylinders, tilted or leaning objects).
    """
    mode = rest_mode(obj)
    if mode is not RestMode.FLAT:
        return []
    s = obj.shape
    r = obj.rotation
    if isinstance(s, Cylinder):
        a = r[:, 2]
        end = obj.position + np.sign(a[2]) * 0.5 * s.height * a
        return [(obj.top_z(), regular_polygon(end[:2], s.radius, DISC_SIDES))]
    if isinstance(s, Tray):
        parts = s.boxes()
        out = []
        floor_c, floor_e = parts[0]
        inner = np.array([0.5 * floor_e[0] - s.wall, 0.5 * floor_e[1] - s.wall, 0.5 * floor_e[2]])
        c = obj.position + r @ floor_c
        z, poly = _flat_face(c, r, inner, top=True)
        out.append((z, poly))
        for pc, pe in parts[1:]:
            out.append(_flat_face(obj.position + r @ pc, r, 0.5 * pe, top=True))
        return out
    return [_flat_face(obj.position, r, s.half_extents(), top=True)]


def _table_surface(table: Table) -> tuple[float, Array]:
    half = 0.5 * np.asarray(table.extents, dtype=np.float64)
    return 0.0, rectangle(np.zeros(2), half, np.array([1.0, 0.0]))


def _clip(footprint: Array, poly: Array) -> Array:
    if len(footprint) == 1:
        p = footprint[0]
        return footprint.copy() if inside_distance(p, poly) >= 0 else np.zeros((0, 2))
    if len(footprint) == 2:
        return clip_segment(footprint[0], footprint[1], poly)
    return clip_polygon(footprint, poly)


def _outward_normal(obj: SceneObject, p: Array) -> Array:
    """Approximate outward surface normal of an object at a world point near its surface."""
    q = obj.to_local(p)
    s = obj.shape
    if isinstance(s, Ball):
        n = q
    elif isinstance(s, Cylinder):
        radial = np.array([q[0], q[1], 0.0])
        rr = float(np.linalg.norm(radial))
        cap = abs(q[2]) - 0.5 * s.height
        side = rr - s.radius
        n = np.array([0.0, 0.0, np.sign(q[2])]) if cap > side else radial
    else:
        half = s.half_extents()
        k = int(np.argmax(np.abs(q) - half))
        n = np.zeros(3)
        n[k] = np.sign(q[k])
    n = obj.rotation @ n
    return n / max(float(np.linalg.norm(n)), 1e-12)


# --------------------------------------------------------------------------- the check
def check_steady(scene: Scene, backend: CollisionBackend | None = None) -> SteadyReport:
    """Decide whether a scene is steady, and why not.

    Args:
        scene: The scene.
        backend: Collision backend (python-fcl by default).

    Returns:
        A :class:`SteadyReport`; ``bool(report)`` is whether the scene is steady.
    """
    backend = backend or default_backend()
    objs = scene.objects
    n = len(objs)
    issues: list[Issue] = [Issue(p.a, "penetration", str(p)) for p in penetrations(scene, backend)]
    modes = {o.name: rest_mode(o) for o in objs}
    surfaces = [top_surfaces(o) for o in objs]
    feet = [_footprint(o, modes[o.name]) for o in objs]
    aabbs = [tuple(map(tuple, o.aabb())) for o in objs]
    table_z, table_poly = _table_surface(scene.table)

    supports: dict[str, list[str]] = {o.name: [] for o in objs}
    regions: dict[str, list[Array]] = {o.name: [] for o in objs}
    carried_by: list[list[int]] = [[] for _ in range(n)]  # i -> indices it rests on
    lean_walls: dict[int, list[tuple[int, Array]]] = {}
    point_margin: dict[str, float] = {}

    def touch(name: str, foot: Array, poly: Array) -> Array:
        piece = _clip(foot, poly)
        if len(foot) == 1 and len(piece):
            m = inside_distance(foot[0], poly)
            point_margin[name] = max(point_margin.get(name, -math.inf), m)
        return piece

    for i, o in enumerate(objs):
        z_i, foot = feet[i]
        mode = modes[o.name]
        if mode is RestMode.TILTED:
            issues.append(Issue(o.name, "tilted", "is tilted with no stable way to rest"))
        if abs(z_i - table_z) <= tol.contact:
            piece = touch(o.name, foot, table_poly)
            if len(piece):
                supports[o.name].append(TABLE)
                regions[o.name].append(piece)
        lo_i, hi_i = aabbs[i]
        for j, s in enumerate(objs):
            if j == i:
                continue
            lo_j, hi_j = aabbs[j]
            c = tol.contact
            if any(a - b > c for a, b in zip(lo_j, hi_i, strict=True)) or any(
                a - b > c for a, b in zip(lo_i, hi_j, strict=True)
            ):
                continue
            # resting on a flat top surface of s
            on_s = False
            for z_s, poly in surfaces[j]:
                if abs(z_i - z_s) <= tol.contact:
                    piece = touch(o.name, foot, poly)
                    if len(piece):
                        on_s = True
                        regions[o.name].append(piece)
            if on_s:
                supports[o.name].append(s.name)
                carried_by[i].append(j)
                continue
            if not surfaces[j] or mode is RestMode.LEAN:
                d, _, p_s = backend.nearest_points(o, s)
                if d > tol.contact:
                    continue
                n_s = _outward_normal(s, p_s)
                if mode is RestMode.LEAN and surfaces[j] and abs(n_s[2]) <= 0.1:
                    lean_walls.setdefault(i, []).append((j, p_s))
                    continue
                if surfaces[j]:
                    continue
                # s carries nothing: is o resting on it from above?
                # balls and lying cylinders have reliable normals; for a leaning or tilted s
                # only a contact at the very bottom of o means o rests on it
                tipped = modes[s.name] in (RestMode.LEAN, RestMode.TILTED)
                if (tipped and p_s[2] > s.com[2] and p_s[2] <= o.bottom_z() + tol.on_touch) or (
                    not tipped and n_s[2] >= 0.5 and p_s[2] < o.com[2]
                ):
                    supports[o.name].append(s.name)
                    carried_by[i].append(j)
                    issues.append(
                        Issue(
                            o.name,
                            "carried_by_unstable",
                            f"rests on {s.name} ({_describe(s, modes[s.name])}), "
                            "which cannot carry anything",
                        )
                    )

    # loads: every object with everything it carries, transitively
    carries: list[set[int]] = [set() for _ in range(n)]
    for i in range(n):
        for j in carried_by[i]:
            carries[j].add(i)
    load: list[set[int]] = []
    for i in range(n):
        seen, stack = {i}, [i]
        while stack:
            k = stack.pop()
            for m in carries[k]:
                if m not in seen:
                    seen.add(m)
                    stack.append(m)
        load.append(seen)
    for i, o in enumerate(objs):
        mode = modes[o.name]
        if mode in (RestMode.POINT, RestMode.LINE, RestMode.LEAN) and len(load[i]) > 1:
            others = sorted(objs[k].name for k in load[i] - {i})
            if not any(x.object in others and x.code == "carried_by_unstable" for x in issues):
                issues.append(
                    Issue(
                        o.name,
                        "carried_by_unstable",
                        f"carries {', '.join(others)} but, {_describe(o, mode)}, cannot",
                    )
                )

    margins: dict[str, float] = {}
    for i, o in enumerate(objs):
        mode = modes[o.name]
        if mode is RestMode.TILTED:
            continue
        masses = np.array([objs[k].mass for k in load[i]])
        coms = np.stack([objs[k].com for k in load[i]])
        com = (masses[:, None] * coms).sum(0) / masses.sum()
        if mode is RestMode.LEAN:
            _check_lean(scene, i, feet[i], supports, lean_walls.get(i, []), com, issues, margins)
            continue
        pieces = regions[o.name]
        if not pieces and supports[o.name]:
            continue  # rests on something that cannot carry it: reported above
        if not pieces:
            issues.append(
                Issue(
                    o.name,
                    "floating",
                    f"does not rest on anything (bottom at z = {feet[i][0]:.4f} m)",
                )
            )
            continue
        if mode is RestMode.POINT:
            margin = point_margin[o.name]
        else:
            margin = _region_margin(np.concatenate(pieces), com[:2], mode, feet[i][1])
        margins[o.name] = margin
        if margin < tol.support_margin:
            what = "its centre of mass" if len(load[i]) == 1 else "the centre of mass of its stack"
            issues.append(
                Issue(
                    o.name,
                    "off_support",
                    f"{what} lies {1000 * margin:.1f} mm inside its support region "
                    f"(needs {1000 * tol.support_margin:.1f} mm): it tips over",
                )
            )
    return SteadyReport(
        tuple(issues),
        {k: tuple(v) for k, v in supports.items()},
        modes,
        margins,
    )


def _describe(obj: SceneObject, mode: RestMode) -> str:
    return {
        RestMode.POINT: "a ball",
        RestMode.LINE: "a lying cylinder",
        RestMode.LEAN: "a leaning object",
        RestMode.TILTED: "a tilted object",
        RestMode.FLAT: f"a {obj.kind}",
    }[mode]


def _region_margin(pts: Array, com_xy: Array, mode: RestMode, foot: Array) -> float:
    """How far the load's centre lies inside the support region (negative: outside).

    Not for balls, whose margin is the distance of their contact point from the edge of the
    surface they rest on (computed where the surface is known).
    """
    if mode is RestMode.LINE:
        a, b = foot[0], foot[1]
        u = b - a
        length = float(np.linalg.norm(u))
        u = u / length
        t = (pts - a) @ u
        tc = float((com_xy - a) @ u)
        return min(tc - float(t.min()), float(t.max()) - tc)
    hull = convex_hull(pts)
    if len(hull) < 3:
        return -math.inf
    return inside_distance(com_xy, hull)


def _check_lean(
    scene: Scene,
    i: int,
    foot: tuple[float, Array],
    supports: dict[str, list[str]],
    walls: list[tuple[int, Array]],
    com: Array,
    issues: list[Issue],
    margins: dict[str, float],
) -> None:
    o = scene.objects[i]
    z, edge = foot
    if TABLE not in supports[o.name] or abs(z) > tol.contact:
        issues.append(Issue(o.name, "tilted", "is tilted but its lower edge is not on the table"))
        return
    if not all(scene.table.contains_xy(p, tol.support_margin) for p in edge):
        issues.append(Issue(o.name, "off_support", "its lower edge is not on the table"))
        return
    e = edge[1] - edge[0]
    e = e / np.linalg.norm(e)
    nrm = np.array([-e[1], e[0]])
    xc = float((com[:2] - edge[0]) @ nrm)
    d = nrm if xc >= 0 else -nrm  # the side the centre of mass is on: the box falls that way
    x = abs(xc)
    ok_walls = [
        (j, p)
        for j, p in walls
        if float((p[:2] - edge[0]) @ d) > 0
        and tol.lean_margin < p[2] <= scene.objects[j].top_z() - tol.lean_margin
    ]
    if x < tol.lean_margin:
        issues.append(
            Issue(
                o.name,
                "lean",
                f"is balanced on an edge (centre of mass {1000 * x:.1f} mm from the pivot "
                f"line, needs {1000 * tol.lean_margin:.1f} mm towards a wall): it falls",
            )
        )
        return
    if not ok_walls:
        other = any(float((p[:2] - edge[0]) @ d) < 0 for _, p in walls)
        msg = (
            "leans the wrong way: its centre of mass lies away from its support, it falls "
            "back onto its face"
            if other
            else "is tilted and leans on nothing: it falls"
        )
        issues.append(Issue(o.name, "lean", msg))
        return
    h = max(float(p[2]) for _, p in ok_walls)
    need = x / h
    margins[o.name] = tol.friction - need
    if need > tol.friction:
        issues.append(
            Issue(
                o.name,
                "lean",
                f"leans too far: needs friction {need:.2f} at its pivot, "
                f"more than {tol.friction:.2f}: it slides",
            )
        )
    else:
        supports[o.name].extend(scene.objects[j].name for j, _ in ok_walls)


def is_steady(scene: Scene, backend: CollisionBackend | None = None) -> bool:
    """Whether a scene is steady (see :func:`check_steady` for the reasons)."""
    return check_steady(scene, backend).steady


def supported_by_table_alone(scene: Scene, name: str) -> bool:
    """Whether an object would rest steadily on the table if everything else were removed.

    Args:
        scene: The scene.
        name: The object's name.

    Returns:
        True when its lowest face, line or point touches the table (within ``tol.contact``)
        and its own centre of mass lies inside its contact region with the table (strictly;
        no margin). Leaning and tilted objects are never supported by the table alone.
    """
    o = scene[name]
    mode = rest_mode(o)
    if mode in (RestMode.LEAN, RestMode.TILTED):
        return False
    z, foot = _footprint(o, mode)
    if abs(z) > tol.contact:
        return False
    _, poly = _table_surface(scene.table)
    piece = _clip(foot, poly)
    if not len(piece):
        return False
    com = o.com[:2]
    if mode is RestMode.POINT:
        return inside_distance(com, poly) >= 0
    return _region_margin(piece, com, mode, foot) >= 0
