"""Settling a released scene: what the table looks like once everything has come to rest.

The robot's noisy placements (:mod:`kinematics.execution`) and the clean-up world's motor
primitives (:mod:`torchsym.cleanup`) both release objects where they may not stay: floating a
little above a surface, overhanging a support, tilted, sunk into a neighbour. This module is
the pure geometry both share; it knows nothing of robots.

The analytic check of :mod:`scenegen.stability` decides. With the MuJoCo extra installed
(``method="auto"`` or ``"mujoco"``) the released scene is first simulated for
:attr:`SettleConfig.duration` seconds (the MJCF model of :func:`scenegen.physics.scene_to_mjcf`);
if nothing moved more than ``still_translation`` / ``still_rotation`` and the analytic check
finds the scene steady, the poses are kept exactly; otherwise the simulated poses are taken.
Whatever the analytic check still rejects (always the case without MuJoCo,
``method="analytic"``) is resolved by two rules, one object at a time, until the scene is steady
and free of penetration:

1. *Drop* (:func:`drop`): the lowest floating object (and, once, an object that penetrates
   something) falls straight down, orientation unchanged, onto the highest surface below it (the
   table, a top face of a box or standing cylinder, a tray's floor or rim; the top of a ball or
   lying cylinder, which then fails the check), or is lifted onto one by at most
   :attr:`SettleConfig.max_lift`, at the first height where it penetrates nothing.
2. *Fall*: any other unsteady object (off its support, tilted, balanced on a ball, still
   penetrating, or floating with nothing below it), the one just released first and otherwise
   the highest, topples onto the table: turned to its nearest flat resting orientation
   (:func:`flattened`) and put at the free table spot nearest to where it was
   (:func:`nearest_free_spot`, clear of every other object by :attr:`SettleConfig.clearance`).
   What it carried then floats and drops by rule 1.

A scene that these rules cannot make steady raises :class:`~scenegen.errors.SettleError`; a
settled scene is never left floating or penetrating.

Shapes: ``G`` candidate spots, ``K`` footprints to keep clear of. Metres, radians, seconds.

Example:
    >>> import numpy as np
    >>> from scenegen.scene import Scene, SceneObject
    >>> from scenegen.shapes import Box
    >>> floating = SceneObject("b1", Box((0.05, 0.05, 0.05)), np.array([0.0, 0.0, 0.045]))
    >>> scene, outcome = settle_scene(Scene((floating,)), config=SettleConfig(method="analytic"))
    >>> float(scene["b1"].bottom_z()), outcome.moved
    (0.0, ('b1',))
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from scenegen.collision import penetrates, penetrations, table_penetration
from scenegen.errors import SettleError
from scenegen.physics import import_mujoco, mujoco_available, scene_to_mjcf
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball, Cylinder, Tray
from scenegen.stability import TABLE, check_steady, top_surfaces
from scenegen.tolerance import tol
from scenegen.transforms import quat_between, quat_multiply, rotation_angle

__all__ = [
    "SETTLE_METHODS",
    "SettleConfig",
    "SettleOutcome",
    "drop",
    "flattened",
    "nearest_free_spot",
    "settle_scene",
]

Array = NDArray[np.float64]

SETTLE_METHODS = ("auto", "analytic", "mujoco")
"""The values of :attr:`SettleConfig.method`."""

_MISSING_MUJOCO = (
    "settling with MuJoCo needs the 'physics' extra: pip install 'torchsym[physics]' "
    "(or use SettleConfig(method='analytic'))"
)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SettleConfig:
    """How a released scene is settled (see the module docstring).

    Attributes:
        method: ``"auto"`` (MuJoCo where installed, else analytic), ``"analytic"`` or
            ``"mujoco"`` (fails if MuJoCo is missing).
        duration: Simulated time of the MuJoCo settle, seconds.
        still_translation: Below this translation (metres) MuJoCo counts an object as still;
            an analytically steady scene in which every object stays still keeps its poses.
        still_rotation: Below this rotation (radians) MuJoCo counts an object as still.
        max_lift: The furthest (metres) the drop rule lifts an object that sinks into a surface.
        clearance: Gap (metres) between a fallen object and everything else on the table.
        edge_margin: Distance (metres) a fallen object keeps from the table's edge.
        grid: Spacing (metres) of the candidate spots searched for a fallen object.
    """

    method: str = "auto"
    duration: float = 1.0
    still_translation: float = 2e-3
    still_rotation: float = math.radians(2.0)
    max_lift: float = 5e-3
    clearance: float = 3e-3
    edge_margin: float = 0.01
    grid: float = 5e-3

    def __post_init__(self) -> None:
        if self.method not in SETTLE_METHODS:
            raise ValueError(
                f"SettleConfig.method must be one of {list(SETTLE_METHODS)}, got {self.method!r}"
            )
        for f in dataclasses.fields(self):
            if f.name == "method":
                continue
            v = getattr(self, f.name)
            if not math.isfinite(v) or v < 0 or (f.name == "grid" and v == 0):
                raise ValueError(f"SettleConfig.{f.name} must be a finite number >= 0, got {v!r}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class SettleOutcome:
    """What settling did to a released scene.

    Attributes:
        method: ``"analytic"`` or ``"mujoco"`` (the method used).
        steady_on_release: Whether the released scene was already steady (analytic check).
        moved: Names of the objects whose poses settling changed, in the scene's order.
        events: What happened, in words, in order (empty when nothing moved).
    """

    method: str
    steady_on_release: bool
    moved: tuple[str, ...]
    events: tuple[str, ...]


# --------------------------------------------------------------------------- MuJoCo
def _simulate(scene: Scene, duration: float) -> Scene | None:
    """The scene after ``duration`` seconds of MuJoCo from rest (``None`` if it diverged)."""
    mujoco = import_mujoco(_MISSING_MUJOCO)
    model = mujoco.MjModel.from_xml_string(scene_to_mjcf(scene))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    n_steps = round(duration / model.opt.timestep)
    if n_steps > 0:
        mujoco.mj_step(model, data, nstep=n_steps)
    if int(data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number) > 0:
        return None
    objs = []
    for o in scene.objects:
        body = model.body(o.name).id
        adr = int(model.jnt_qposadr[model.body_jntadr[body]])
        qpos = np.array(data.qpos[adr : adr + 7], dtype=np.float64)  # position, (w, x, y, z)
        if not np.all(np.isfinite(qpos)):
            return None
        objs.append(o.moved(qpos[:3], qpos[3:]))
    return scene.replace(objects=tuple(objs))


# --------------------------------------------------------------------------- the rules
def _penetrates(scene: Scene, name: str) -> bool:
    """Whether the named object overlaps the table or another object beyond ``tol.contact``."""
    o = scene[name]
    if table_penetration(o, scene.table) > tol.contact:
        return True
    return any(penetrates(o, s) for s in scene.objects if s.name != name)


def drop(scene: Scene, name: str, max_lift: float) -> Scene | None:
    """Rule 1: the object straight down (or up by at most ``max_lift``) onto a surface.

    The candidate heights are the table (where the object's centre of mass is over it) and the
    top surfaces of the objects whose bounding boxes overlap its footprint; the highest at most
    ``max_lift`` above the object's bottom at which it penetrates nothing is taken.

    Args:
        scene: The scene.
        name: The object to move.
        max_lift: The furthest (metres) the object may be lifted.

    Returns:
        The scene with the object moved vertically, or ``None`` when no height is free.
    """
    o = scene[name]
    bottom = o.bottom_z()
    lo, hi = o.aabb()
    heights = []
    if bool(scene.table.contains_xy(o.com[:2])):
        heights.append(0.0)
    for s in scene.objects:
        if s.name == name:
            continue
        slo, shi = s.aabb()
        if np.any(slo[:2] >= hi[:2]) or np.any(lo[:2] >= shi[:2]):
            continue  # not under or over it
        heights.extend([z for z, _ in top_surfaces(s)] or [s.top_z()])
    for h in sorted({h for h in heights if h <= bottom + max_lift}, reverse=True):
        if abs(h - bottom) < 1e-9:
            continue
        cand = scene.with_object(o.moved(o.position + np.array([0.0, 0.0, h - bottom])))
        if not _penetrates(cand, name):
            return cand
    return None


def flattened(obj: SceneObject) -> SceneObject:
    """The object turned by the smallest rotation into a flat resting orientation.

    A ball stays as it is; a cylinder stands (axis within 60 degrees of the vertical) or lies;
    a tray turns upright; a box lies on the face whose normal is nearest the vertical.

    Args:
        obj: The object.

    Returns:
        The object in place, turned.
    """
    s = obj.shape
    if isinstance(s, Ball):
        return obj
    r = obj.rotation
    if isinstance(s, Cylinder):
        a = r[:, 2]
        if abs(a[2]) >= 0.5:
            source, target = a, np.array([0.0, 0.0, math.copysign(1.0, a[2])])
        else:
            source, target = a, np.array([a[0], a[1], 0.0]) / math.hypot(a[0], a[1])
    elif isinstance(s, Tray):
        source, target = r[:, 2], np.array([0.0, 0.0, 1.0])
    else:
        k = int(np.argmax(np.abs(r[2, :])))
        source, target = r[:, k], np.array([0.0, 0.0, math.copysign(1.0, r[2, k])])
    q = quat_multiply(quat_between(source, target), obj.quaternion)
    return obj.moved(quaternion=q / np.linalg.norm(q))


def nearest_free_spot(
    scene: Scene,
    obj: SceneObject,
    near: Array,
    clearance: float,
    edge_margin: float,
    grid: float,
    avoid: list[tuple[Array, Array]] | None = None,
) -> SceneObject | None:
    """The object (in its current orientation) on the table at the free spot nearest ``near``.

    Free: its bounding box lies ``edge_margin`` inside the table and keeps ``clearance`` (in
    xy) from the bounding boxes of the other objects of ``scene`` and from ``avoid``. The
    candidates are the ``G`` points of a square grid of spacing ``grid`` centred on the table;
    deterministic (the random free spot of the samplers is
    :func:`scenegen.samplers.placement.free_spot`).

    Args:
        scene: The scene (an object of the same name as ``obj`` is ignored).
        obj: The object to put down.
        near: The point to be near, shape ``2`` or ``3`` (its x and y are used).
        clearance: Gap (metres) to keep from the other footprints.
        edge_margin: Distance (metres) to keep from the table's edge.
        grid: Spacing of the candidate spots (metres, positive).
        avoid: More footprints to keep clear of: ``K`` pairs of xy corners ``(lower, upper)``.

    Returns:
        The object resting on the table at the spot, or ``None`` when no spot is free.
    """
    h = obj.world_half_extents()
    room = 0.5 * np.asarray(scene.table.extents, dtype=np.float64) - edge_margin - h[:2]
    if np.any(room < 0):
        return None
    axes = [np.arange(-math.floor(r / grid), math.floor(r / grid) + 1) * grid for r in room]
    xy = np.stack(np.meshgrid(axes[0], axes[1], indexing="ij"), axis=-1).reshape(-1, 2)
    boxes = [
        (o.aabb()[0][:2], o.aabb()[1][:2]) for o in scene.objects if o.name != obj.name
    ] + list(avoid or [])
    if boxes:
        lo_b = np.array([b[0] for b in boxes])  # K x 2
        hi_b = np.array([b[1] for b in boxes])
        gap = np.max(
            np.maximum(lo_b[None] - (xy[:, None] + h[:2]), (xy[:, None] - h[:2]) - hi_b[None]),
            axis=-1,
        )  # G x K
        xy = xy[np.all(gap >= clearance, axis=1)]
    if not len(xy):
        return None
    best = xy[int(np.argmin(np.sum((xy - near[:2]) ** 2, axis=1)))]
    return obj.moved(np.array([best[0], best[1], h[2]]))


def _resolve(scene: Scene, prefer: str | None, cfg: SettleConfig, events: list[str]) -> Scene:
    """Apply the drop and fall rules until the scene is steady and free of penetration."""
    tried_lift: set[str] = set()
    for _ in range(4 * len(scene) + 4):
        report = check_steady(scene)
        if report.steady:
            return scene
        bad: dict[str, set[str]] = {}
        for issue in report.issues:
            bad.setdefault(issue.object, set()).add(issue.code)
        for p in penetrations(scene):
            for n in (p.a, p.b):
                if n != TABLE:
                    bad.setdefault(n, set()).add("penetration")
        floating = [n for n, codes in bad.items() if codes == {"floating"}]
        if floating:
            name = min(floating, key=lambda n: (scene[n].bottom_z(), scene.index(n)))
            dropped = drop(scene, name, cfg.max_lift)
            if dropped is not None:
                dz = scene[name].bottom_z() - dropped[name].bottom_z()
                events.append(f"{name} dropped {1e3 * dz:.1f} mm")
                scene = dropped
                continue
        else:
            name = max(
                bad,
                key=lambda n: (n == prefer, scene[n].bottom_z(), scene[n].top_z(), -scene.index(n)),
            )
            if "penetration" in bad[name] and name not in tried_lift:
                tried_lift.add(name)
                dropped = drop(scene, name, cfg.max_lift)
                if dropped is not None:
                    dz = dropped[name].bottom_z() - scene[name].bottom_z()
                    events.append(f"{name} settled vertically by {1e3 * dz:+.1f} mm")
                    scene = dropped
                    continue
        o = scene[name]
        spot = nearest_free_spot(
            scene, flattened(o), o.position, cfg.clearance, cfg.edge_margin, cfg.grid
        )
        if spot is None:
            raise SettleError(
                f"{name} fell ({', '.join(sorted(bad[name]))}) and no free spot is left on the "
                "table"
            )
        events.append(
            f"{name} fell ({', '.join(sorted(bad[name]))}) to the table at "
            f"({spot.position[0]:.3f}, {spot.position[1]:.3f})"
        )
        scene = scene.with_object(spot)
    report = check_steady(scene)
    if report.steady:
        return scene
    raise SettleError(f"the settle rules could not make the scene steady: {report.issues}")


def settle_scene(
    scene: Scene, released: str | None = None, config: SettleConfig | None = None
) -> tuple[Scene, SettleOutcome]:
    """Settle a released scene: MuJoCo where installed, then the analytic rules.

    See the module docstring for the rules.

    Args:
        scene: The scene just after a release.
        released: The object just released: the first to fall when several are unsteady.
        config: Settle options (default :class:`SettleConfig`).

    Returns:
        ``(settled scene, outcome)``; the settled scene is steady and free of penetration.

    Raises:
        ValueError: For a ``released`` name that is not in the scene.
        ImportError: For ``method="mujoco"`` without MuJoCo.
        SettleError: If the rules find no steady arrangement.
    """
    cfg = config or SettleConfig()
    if released is not None and released not in scene:
        raise ValueError(f"released: no object named {released!r} in the scene ({scene.names})")
    method = cfg.method
    if method == "auto":
        method = "mujoco" if mujoco_available() else "analytic"
    start = scene
    steady = check_steady(scene).steady
    events: list[str] = []
    if method == "mujoco":
        sim = _simulate(scene, cfg.duration)
        if sim is None:
            events.append("MuJoCo diverged: analytic rules only")
        else:
            dpos = np.array(
                [np.linalg.norm(a.position - b.position) for a, b in zip(scene, sim, strict=True)]
            )
            drot = np.array(
                [
                    float(rotation_angle(a.quaternion, b.quaternion))
                    for a, b in zip(scene, sim, strict=True)
                ]
            )
            still = (dpos <= cfg.still_translation) & (drot <= cfg.still_rotation)
            if not steady or not np.all(still):
                # an analytically unsteady scene always takes the simulated poses, even when
                # the motion was small (a leaning box tipping 1 degree onto its wall)
                names = [o.name for o, ok in zip(scene, still, strict=True) if not ok]
                events.append(f"MuJoCo moved {', '.join(names) or 'nothing far'}")
                scene = sim
    if not (steady and scene is start):
        scene = _resolve(scene, released, cfg, events)
    moved = tuple(
        a.name
        for a, b in zip(start.objects, scene.objects, strict=True)
        if not (
            np.array_equal(a.position, b.position) and np.array_equal(a.quaternion, b.quaternion)
        )
    )
    return scene, SettleOutcome(
        method=method, steady_on_release=steady, moved=moved, events=tuple(events)
    )
