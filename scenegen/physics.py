"""An optional MuJoCo "settle" check: release a scene at rest and see whether anything moves.

The analytic steadiness check of :mod:`scenegen.stability` is the authority; this module is an
independent second opinion. It writes the scene as an MJCF model (:func:`scene_to_mjcf`): the
table top is a static box whose upper face is the plane ``z = 0``, every object a free body
built from exact MuJoCo primitives (``sphere``, ``box``, ``cylinder``; a tray is its five boxes
in one body), all of one uniform density. :func:`settle` simulates the model for a while,
starting at rest, and reports how far each object's centre of mass travelled and by how much
it turned (:class:`SettleReport`).

MuJoCo is an optional dependency (``pip install 'torchsym[physics]'``). It is imported only
when :func:`settle` runs; :func:`scene_to_mjcf` only writes text and works without it.

Simulation choices (see :data:`DEFAULT_OPTIONS` and the arguments of :func:`settle`):

- ``timestep`` 1 ms with the ``implicitfast`` integrator and the Newton solver: small enough
  for stiff contacts between centimetre-sized objects of a few dozen grams.
- Stiff contacts, ``solref = (0.004, 1)`` (a 4 ms time constant, twice the timestep's safety
  floor of ``2 * timestep``, critically damped) and ``solimp = (0.95, 0.99, 0.001)``: a body
  resting on another sinks by well under a millimetre.
- The elliptic friction cone with ``impratio = 10``, so that friction constraints are nearly
  hard and a leaning object does not creep; friction coefficient 0.8 by default (the analytic
  check assumes 0.4, so the simulator is the more permissive one). Contacts have ``condim 4``:
  a little torsional friction (0.005 m) so that touching objects do not spin freely about the
  contact normal; no rolling friction (``condim 6``) unless asked for.
- Multiple contact points per convex pair (MuJoCo's ``multiccd`` flag, on by default since
  MuJoCo 3.8 and set explicitly here): a cylinder standing on the table, on a box or on another
  cylinder gets up to four contact points instead of one and stands still instead of wobbling.
  Box-box pairs use MuJoCo's primitive collider (up to eight points) and sphere pairs need one.

All lengths are metres, masses kilograms, times seconds and angles radians.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping, Sequence
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Ball, Box, Cylinder, Tray
from scenegen.transforms import rotation_angle

__all__ = [
    "DEFAULT_DENSITY",
    "DEFAULT_FRICTION",
    "DEFAULT_OPTIONS",
    "ObjectMotion",
    "SettleReport",
    "import_mujoco",
    "mujoco_available",
    "scene_to_mjcf",
    "settle",
]

logger = logging.getLogger(__name__)

DEFAULT_FRICTION = 0.8
"""Sliding friction coefficient of every geom (MuJoCo takes the larger of a contact's two)."""

DEFAULT_DENSITY = 500.0
"""Density of every object in kg/m^3 (wood-like); only ratios of masses matter to steadiness."""

DEFAULT_OPTIONS: Mapping[str, Any] = {
    "timestep": 0.001,
    "integrator": "implicitfast",
    "solver": "Newton",
    "cone": "elliptic",
    "impratio": 10.0,
    "iterations": 100,
    "ls_iterations": 50,
    "tolerance": 1e-10,
    "solref": (0.004, 1.0),
    "solimp": (0.95, 0.99, 0.001, 0.5, 2.0),
    "torsional_friction": 0.005,
    "rolling_friction": 0.0,
    "multiccd": True,
    "table_thickness": 0.05,
}
"""Simulation defaults of :func:`scene_to_mjcf` and :func:`settle` (see the module docstring).

``solref`` is ``(time constant in s, damping ratio)``; ``solimp`` is MuJoCo's
``(dmin, dmax, width in m, midpoint, power)``; ``torsional_friction`` and ``rolling_friction``
are MuJoCo's second and third friction coefficients (metres; ``condim`` is 6 if rolling
friction is positive, else 4 if torsional friction is, else 3); ``table_thickness`` is in
metres.
"""

_MISSING_MUJOCO = (
    "the MuJoCo settle check needs the 'physics' extra: pip install 'torchsym[physics]'"
)


def mujoco_available() -> bool:
    """Whether the MuJoCo extra (``torchsym[physics]``) can be imported."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def import_mujoco(missing: str = _MISSING_MUJOCO) -> ModuleType:
    """Import MuJoCo, or fail with an :class:`ImportError` that says how to install it.

    Args:
        missing: The message of the ``ImportError`` (what needs MuJoCo, how to install it).

    Returns:
        The ``mujoco`` module.

    Raises:
        ImportError: If MuJoCo is not installed.
    """
    try:
        import mujoco
    except ImportError as err:
        raise ImportError(missing) from err
    return mujoco


# --------------------------------------------------------------------------- report


@dataclasses.dataclass(frozen=True)
class ObjectMotion:
    """How one object moved while the scene settled.

    Attributes:
        name: The object's name.
        translation: Distance (metres) between the initial and final centre of mass.
        rotation: Angle (radians, in ``[0, pi]``) of the rotation from the initial to the final
            orientation.
    """

    name: str
    translation: float
    rotation: float

    @property
    def rotation_degrees(self) -> float:
        """:attr:`rotation` in degrees."""
        return math.degrees(self.rotation)

    def exceeds(self, max_translation: float, max_rotation: float) -> bool:
        """Whether the object moved more than the thresholds (or its motion is undefined).

        Args:
            max_translation: Largest accepted translation, metres.
            max_rotation: Largest accepted rotation, radians.

        Returns:
            True if the translation or the rotation is above its threshold or not finite.
        """
        return not (self.translation <= max_translation and self.rotation <= max_rotation)


@dataclasses.dataclass(frozen=True)
class SettleReport:
    """The outcome of :func:`settle`.

    Attributes:
        motions: One entry per object, in the scene's order.
        duration: Simulated time, seconds.
        friction: Sliding friction coefficient used.
        initial_penetration: The deepest overlap (metres, ``>= 0``) between two geoms that
            MuJoCo found in the released scene at ``t = 0``.
        diverged: True if the simulation became numerically unstable (MuJoCo reported a bad
            acceleration or a state became non-finite); then no object counts as steady.
    """

    motions: tuple[ObjectMotion, ...]
    duration: float
    friction: float
    initial_penetration: float
    diverged: bool = False

    def __getitem__(self, name: str) -> ObjectMotion:
        for m in self.motions:
            if m.name == name:
                return m
        names = [m.name for m in self.motions]
        raise KeyError(f"no object named {name!r} in the settle report (names: {names})")

    def __iter__(self) -> Iterator[ObjectMotion]:
        return iter(self.motions)

    def __len__(self) -> int:
        return len(self.motions)

    @property
    def max_translation(self) -> float:
        """The largest translation of any object, metres (0 for an empty scene)."""
        return max((m.translation for m in self.motions), default=0.0)

    @property
    def max_rotation(self) -> float:
        """The largest rotation of any object, radians (0 for an empty scene)."""
        return max((m.rotation for m in self.motions), default=0.0)

    def moved(
        self, max_translation: float = 0.01, max_rotation: float = math.radians(5.0)
    ) -> list[str]:
        """Names of the objects that moved beyond the thresholds.

        Args:
            max_translation: Largest accepted translation of the centre of mass, metres.
            max_rotation: Largest accepted rotation, radians.

        Returns:
            The names, in the scene's order (all names if the simulation diverged).
        """
        if self.diverged:
            return [m.name for m in self.motions]
        return [m.name for m in self.motions if m.exceeds(max_translation, max_rotation)]

    def steady(
        self, max_translation: float = 0.01, max_rotation: float = math.radians(5.0)
    ) -> bool:
        """Whether no object moved beyond the thresholds (and the simulation did not diverge).

        Args:
            max_translation: Largest accepted translation of the centre of mass, metres.
            max_rotation: Largest accepted rotation, radians.

        Returns:
            True if the scene is steady.
        """
        return not self.diverged and not self.moved(max_translation, max_rotation)

    def __str__(self) -> str:
        head = (
            f"SettleReport: {len(self.motions)} object(s), {self.duration:g} s, "
            f"friction {self.friction:g}, initial penetration "
            f"{1e3 * self.initial_penetration:.3f} mm" + (", DIVERGED" if self.diverged else "")
        )
        width = max((len(m.name) for m in self.motions), default=4)
        lines = [head]
        for m in self.motions:
            lines.append(
                f"  {m.name:<{width}}  moved {1e3 * m.translation:9.3f} mm  "
                f"turned {m.rotation_degrees:8.3f} deg"
            )
        return "\n".join(lines)


# --------------------------------------------------------------------------- MJCF


def _fmt(values: float | Sequence[float] | NDArray[np.float64]) -> str:
    """Space-separated floats at full precision (``repr``), as MJCF attributes want them."""
    arr = np.atleast_1d(np.asarray(values, dtype=np.float64))
    return " ".join(repr(float(v)) for v in arr)


def _object_geoms(obj: SceneObject) -> list[dict[str, str]]:
    """MJCF geom attributes (without names and materials) of one object's shape."""
    s = obj.shape
    if isinstance(s, Ball):
        return [{"type": "sphere", "size": _fmt(s.radius)}]
    if isinstance(s, Cylinder):
        return [{"type": "cylinder", "size": _fmt([s.radius, 0.5 * s.height])}]
    if isinstance(s, (Box, Tray)):
        return [
            {"type": "box", "pos": _fmt(c), "size": _fmt(0.5 * np.asarray(e))} for c, e in s.boxes()
        ]
    raise TypeError(f"object {obj.name!r}: no MuJoCo geometry for shape {type(s).__name__}")


def scene_to_mjcf(
    scene: Scene,
    friction: float = DEFAULT_FRICTION,
    density: float = DEFAULT_DENSITY,
    *,
    options: Mapping[str, Any] | None = None,
    model_name: str = "scene",
) -> str:
    """The scene as a MuJoCo MJCF model (XML text).

    The table is a static box geom in the world body, its top face the plane ``z = 0`` with
    the table's extents, ``table_thickness`` thick. Every object is a body with a free joint
    at the object's pose (``pos`` = :attr:`SceneObject.position`, ``quat`` =
    :attr:`SceneObject.quaternion`, both MuJoCo's conventions) and exact primitive geoms in
    its local frame; inertias follow from the geoms at the uniform ``density``. Body names are
    the object names; geoms are named ``"<object>/<k>"`` and the table geom ``"table"``.

    This function only writes text and does not need MuJoCo.

    Args:
        scene: The scene.
        friction: Sliding friction coefficient of every geom (dimensionless).
        density: Density of every object, kg/m^3.
        options: Overrides of :data:`DEFAULT_OPTIONS` (unknown keys raise).
        model_name: The ``model`` attribute of the root element.

    Returns:
        The MJCF document.

    Raises:
        TypeError: If ``options`` has an unknown key or an object has an unknown shape.
        ValueError: If ``friction`` is negative or ``density`` is not positive.
    """
    if not friction >= 0.0:
        raise ValueError(f"friction must be >= 0, got {friction}")
    if not density > 0.0:
        raise ValueError(f"density must be > 0, got {density}")
    opt = _options(options)

    root = ET.Element("mujoco", model=model_name)
    ET.SubElement(root, "compiler", angle="radian")
    option = ET.SubElement(
        root,
        "option",
        timestep=_fmt(opt["timestep"]),
        integrator=str(opt["integrator"]),
        solver=str(opt["solver"]),
        cone=str(opt["cone"]),
        impratio=_fmt(opt["impratio"]),
        iterations=str(int(opt["iterations"])),
        ls_iterations=str(int(opt["ls_iterations"])),
        tolerance=_fmt(opt["tolerance"]),
    )
    # multiccd: several contact points for convex pairs (cylinders); native CCD, needed for the
    # single-shot multi-contact, is MuJoCo's default since 3.3 and is not named here so that
    # older versions still parse the model.
    ET.SubElement(option, "flag", multiccd="enable" if opt["multiccd"] else "disable")
    default = ET.SubElement(root, "default")
    ET.SubElement(
        default,
        "geom",
        friction=_fmt([friction, opt["torsional_friction"], opt["rolling_friction"]]),
        density=_fmt(density),
        condim=_condim(opt),
        solref=_fmt(opt["solref"]),
        solimp=_fmt(opt["solimp"]),
    )
    world = ET.SubElement(root, "worldbody")
    half_t = 0.5 * float(opt["table_thickness"])
    tx, ty = (0.5 * float(v) for v in scene.table.extents)
    ET.SubElement(
        world,
        "geom",
        name="table",
        type="box",
        pos=_fmt([0.0, 0.0, -half_t]),
        size=_fmt([tx, ty, half_t]),
    )
    for obj in scene.objects:
        body = ET.SubElement(
            world, "body", name=obj.name, pos=_fmt(obj.position), quat=_fmt(obj.quaternion)
        )
        ET.SubElement(body, "freejoint", name=f"{obj.name}/free")
        for k, attrs in enumerate(_object_geoms(obj)):
            ET.SubElement(body, "geom", name=f"{obj.name}/{k}", **attrs)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def _condim(opt: Mapping[str, Any]) -> str:
    """The contact dimensionality implied by the torsional and rolling friction options."""
    if opt["rolling_friction"] > 0:
        return "6"
    return "4" if opt["torsional_friction"] > 0 else "3"


def _options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """:data:`DEFAULT_OPTIONS` updated by ``options``, rejecting unknown keys."""
    opt = dict(DEFAULT_OPTIONS)
    if options:
        unknown = sorted(set(options) - set(opt))
        if unknown:
            raise TypeError(f"unknown option(s) {unknown}; known: {sorted(opt)}")
        opt.update(options)
    return opt


# --------------------------------------------------------------------------- simulation


def settle(
    scene: Scene,
    duration: float = 1.5,
    friction: float = DEFAULT_FRICTION,
    density: float = DEFAULT_DENSITY,
    *,
    options: Mapping[str, Any] | None = None,
) -> SettleReport:
    """Release the scene at rest, simulate it and report how much each object moved.

    Args:
        scene: The scene.
        duration: Simulated time, seconds.
        friction: Sliding friction coefficient of every geom (dimensionless).
        density: Density of every object, kg/m^3.
        options: Overrides of :data:`DEFAULT_OPTIONS`, e.g. ``{"timestep": 0.002}``.

    Returns:
        The report: per object the distance its centre of mass travelled (metres) and the
        angle it turned (radians), and the initial penetration.

    Raises:
        ImportError: If MuJoCo is not installed.
        ValueError: If ``duration`` is negative (or see :func:`scene_to_mjcf`).
    """
    if not duration >= 0.0:
        raise ValueError(f"duration must be >= 0, got {duration}")
    mujoco = import_mujoco()
    xml = scene_to_mjcf(scene, friction, density, options=options)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)

    body_ids = np.array([model.body(o.name).id for o in scene.objects], dtype=np.int64)
    # qpos of a free joint: position (3), then the quaternion (w, x, y, z)
    adr = np.array([model.jnt_qposadr[model.body_jntadr[b]] for b in body_ids], dtype=np.int64)
    quat_idx = (adr[:, None] + np.arange(3, 7)).reshape(-1, 4)

    mujoco.mj_forward(model, data)  # poses and contacts at t = 0, velocities zero
    penetration = max(0.0, -float(np.min(data.contact.dist[: data.ncon], initial=0.0)))
    com0 = data.xipos[body_ids].copy()
    quat0 = data.qpos[quat_idx].copy()

    n_steps = round(duration / model.opt.timestep)
    if n_steps > 0:
        mujoco.mj_step(model, data, nstep=n_steps)
        mujoco.mj_kinematics(model, data)  # xipos of the final qpos
    bad = int(data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)
    com1 = data.xipos[body_ids].copy()
    quat1 = data.qpos[quat_idx].copy()
    diverged = bad > 0 or not (np.all(np.isfinite(com1)) and np.all(np.isfinite(quat1)))
    if diverged:
        logger.warning(
            "MuJoCo settle of %d objects diverged (%d bad-acceleration warnings)",
            len(scene),
            bad,
        )

    translation = np.linalg.norm(com1 - com0, axis=-1)
    rotation = rotation_angle(quat0, quat1) if len(scene) else np.zeros(0)
    motions = tuple(
        ObjectMotion(o.name, float(t), float(r))
        for o, t, r in zip(scene.objects, translation, rotation, strict=True)
    )
    report = SettleReport(
        motions=motions,
        duration=n_steps * float(model.opt.timestep),
        friction=float(friction),
        initial_penetration=penetration,
        diverged=bool(diverged),
    )
    logger.debug("%s", report)
    return report
