"""Reading a URDF: the kinematic tree, its joints and the collision primitives of its links.

:func:`parse_urdf` parses URDF text with pytorch-kinematics' ``urdf_parser_py`` and checks it
(one root link, joints of the supported types ``revolute``, ``continuous``, ``prismatic`` and
``fixed`` between known links, each link with one parent) into a :class:`UrdfTree`; the
parser's warnings go to this module's logger, not to stderr (:func:`urdf_warnings_to_log`).
:func:`find_base`, :func:`descendants` and :func:`resolve_mimic` read the tree,
:func:`link_primitives` the boxes, cylinders and spheres of a link as
:class:`CollisionPrimitive` records. :class:`~kinematics.robot.Robot` is built from a tree.

Conventions: metres and radians; a ``<origin>`` is the fixed-axis roll-pitch-yaw rotation
``Rz(yaw) Ry(pitch) Rx(roll)`` and a translation, as a ``4 x 4`` matrix. Every error names the
URDF's source (:class:`~kinematics.errors.RobotDescriptionError`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pytorch_kinematics.urdf_parser_py import urdf as urdf_model
from pytorch_kinematics.urdf_parser_py import xml_reflection

from kinematics.errors import RobotDescriptionError

__all__ = [
    "CollisionPrimitive",
    "UrdfTree",
    "descendants",
    "find_base",
    "link_primitives",
    "parse_urdf",
    "resolve_mimic",
    "sphere_cover",
    "urdf_warnings_to_log",
]

logger = logging.getLogger(__name__)

_SUPPORTED_JOINTS = ("revolute", "continuous", "prismatic", "fixed")
_MAX_SPHERES_PER_AXIS = 8


@dataclasses.dataclass(frozen=True, eq=False, kw_only=True)
class CollisionPrimitive:
    """One collision primitive of a link, as written in the URDF.

    Attributes:
        link: Name of the link carrying it.
        kind: ``"box"``, ``"cylinder"`` or ``"sphere"``.
        size: Box: full extents ``(x, y, z)``; cylinder: ``(radius, length)``, axis along the
            local z axis; sphere: ``(radius,)`` (python-fcl's ``Box``, ``Cylinder`` and ``Sphere``
            take the same numbers).
        pose: Pose of the primitive in the link frame, read-only float64 array, shape ``4 x 4``.
    """

    link: str
    kind: Literal["box", "cylinder", "sphere"]
    size: tuple[float, ...]
    pose: NDArray[np.float64]


@dataclasses.dataclass(frozen=True, kw_only=True)
class UrdfTree:
    """What the robot needs from a parsed URDF.

    Attributes:
        source: The file it was read from, or ``"<urdf text>"``; errors name it.
        text: The URDF text.
        name: The robot's name.
        root: The root link.
        parent: Child link -> ``(joint, parent link)`` (the joint an ``urdf_parser_py`` Joint).
        children: Link -> its child links.
        joints: Joint name -> ``urdf_parser_py`` Joint.
        links: Link name -> ``urdf_parser_py`` Link.
    """

    source: str
    text: str
    name: str
    root: str
    parent: Mapping[str, tuple[Any, str]]  # child link -> (joint, parent link)
    children: Mapping[str, tuple[str, ...]]  # link -> child links
    joints: Mapping[str, Any]  # joint name -> urdf_parser_py Joint
    links: Mapping[str, Any]  # link name -> urdf_parser_py Link


@contextlib.contextmanager
def urdf_warnings_to_log() -> Iterator[None]:
    """Send the URDF parser's warnings (written to stderr by default) to the logger.

    Yields:
        Nothing; the parser's error handlers are restored after the block.
    """
    saved = (xml_reflection.core.on_error, xml_reflection.on_error)

    def warn(message: str) -> None:
        logger.warning("URDF: %s", message)

    xml_reflection.core.on_error = warn
    xml_reflection.on_error = warn
    try:
        yield
    finally:
        xml_reflection.core.on_error, xml_reflection.on_error = saved


def parse_urdf(text: str, source: str) -> UrdfTree:
    """Parse and check URDF text.

    Args:
        text: The URDF.
        source: What it is (a path, ``"<urdf text>"``), named in errors.

    Returns:
        The tree.

    Raises:
        RobotDescriptionError: The text does not parse, a joint has an unsupported type or
            refers to an unknown link, a link has two parents, or there is not one root.
    """
    with urdf_warnings_to_log():
        try:
            robot = urdf_model.URDF.from_xml_string(text)
        except Exception as err:
            raise RobotDescriptionError(f"not a valid URDF: {err}", source) from err
    links = {link.name: link for link in robot.links}
    joints = {joint.name: joint for joint in robot.joints}
    if not joints:
        raise RobotDescriptionError("the URDF has no joints", source)
    parent: dict[str, tuple[Any, str]] = {}
    children: dict[str, list[str]] = {name: [] for name in links}
    for joint in robot.joints:
        if joint.type not in _SUPPORTED_JOINTS:
            raise RobotDescriptionError(
                f"joint '{joint.name}' has unsupported type '{joint.type}'", source
            )
        for end in (joint.parent, joint.child):
            if end not in links:
                raise RobotDescriptionError(
                    f"joint '{joint.name}' refers to the unknown link '{end}'", source
                )
        if joint.child in parent:
            raise RobotDescriptionError(f"link '{joint.child}' has two parent joints", source)
        parent[joint.child] = (joint, joint.parent)
        children[joint.parent].append(joint.child)
    roots = [name for name in links if name not in parent]
    if len(roots) != 1:
        raise RobotDescriptionError(f"the URDF must have one root link, found {roots}", source)
    return UrdfTree(
        source=source,
        text=text,
        name=str(robot.name),
        root=roots[0],
        parent=parent,
        children={k: tuple(v) for k, v in children.items()},
        joints=joints,
        links=links,
    )


def descendants(tree: UrdfTree, link: str) -> list[str]:
    """All links below ``link`` (not itself), breadth first.

    Args:
        tree: The tree.
        link: A link of it.

    Returns:
        The link names.
    """
    out: list[str] = []
    todo = list(tree.children[link])
    while todo:
        name = todo.pop(0)
        out.append(name)
        todo.extend(tree.children[name])
    return out


def find_base(tree: UrdfTree) -> str:
    """The root, or, below a bare root frame, the first link reached through fixed joints.

    Args:
        tree: The tree.

    Returns:
        The base link's name.
    """
    link = tree.root
    while not tree.links[link].collisions and len(tree.children[link]) == 1:
        child = tree.children[link][0]
        if tree.parent[child][0].type != "fixed":
            break
        link = child
    return link


def resolve_mimic(tree: UrdfTree, joint: str) -> tuple[str, float, float]:
    """``(master, m, c)`` with ``q_joint = m * q_master + c`` (identity for a plain joint).

    Args:
        tree: The tree.
        joint: A joint of it, possibly a ``<mimic>`` of another (chains are followed).

    Returns:
        The master joint, the multiplier ``m`` and the offset ``c``.

    Raises:
        RobotDescriptionError: The joint mimics an unknown joint, or mimics form a cycle.
    """
    m, c, seen = 1.0, 0.0, {joint}
    while tree.joints[joint].mimic is not None:
        mimic = tree.joints[joint].mimic
        mult = 1.0 if mimic.multiplier is None else float(mimic.multiplier)
        off = 0.0 if mimic.offset is None else float(mimic.offset)
        m, c = m * mult, m * off + c
        if mimic.joint not in tree.joints:
            raise RobotDescriptionError(
                f"joint '{joint}' mimics the unknown joint '{mimic.joint}'", tree.source
            )
        joint = mimic.joint
        if joint in seen:
            raise RobotDescriptionError(f"mimic joints form a cycle through '{joint}'", tree.source)
        seen.add(joint)
    return joint, m, c


def _rpy_matrix(rpy: Sequence[float]) -> NDArray[np.float64]:
    """URDF fixed-axis roll-pitch-yaw to a rotation matrix, ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = (float(a) for a in rpy)
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _origin_matrix(origin: Any) -> NDArray[np.float64]:
    """4 x 4 matrix of a URDF ``<origin>`` (identity if absent)."""
    pose = np.eye(4)
    if origin is not None:
        if origin.rpy is not None:
            pose[:3, :3] = _rpy_matrix(origin.rpy)
        if origin.xyz is not None:
            pose[:3, 3] = [float(v) for v in origin.xyz]
    return pose


def link_primitives(tree: UrdfTree, link: str) -> tuple[CollisionPrimitive, ...]:
    """The collision primitives of a link.

    Args:
        tree: The tree.
        link: A link of it.

    Returns:
        Its boxes, cylinders and spheres, in the order of the URDF.

    Raises:
        RobotDescriptionError: Other geometry (a mesh), or a primitive of non-positive size.
    """
    prims = []
    for collision in tree.links[link].collisions:
        geom = collision.geometry
        pose = _origin_matrix(collision.origin)
        pose.setflags(write=False)
        if isinstance(geom, urdf_model.Box):
            kind, size = "box", tuple(float(s) for s in geom.size)
        elif isinstance(geom, urdf_model.Cylinder):
            kind, size = "cylinder", (float(geom.radius), float(geom.length))
        elif isinstance(geom, urdf_model.Sphere):
            kind, size = "sphere", (float(geom.radius),)
        else:
            raise RobotDescriptionError(
                f"link '{link}' has collision geometry {type(geom).__name__}; only box, "
                "cylinder and sphere are supported",
                tree.source,
            )
        if min(size) <= 0.0:
            raise RobotDescriptionError(
                f"link '{link}' has a {kind} of non-positive size {size}", tree.source
            )
        prims.append(CollisionPrimitive(link=link, kind=kind, size=size, pose=pose))
    return tuple(prims)


def sphere_cover(prim: CollisionPrimitive) -> tuple[NDArray[np.float64], float]:
    """Spheres of one radius covering a primitive (the robot's proxies for planning).

    A sphere is itself; a cylinder is a row of spheres along its axis; a box a grid of
    spheres, about cubic cells, at most 8 along an axis.

    Args:
        prim: The primitive.

    Returns:
        Centres in the link frame, ``n x 3``, and the radius.
    """
    if prim.kind == "sphere":
        local, radius = np.zeros((1, 3)), prim.size[0]
    elif prim.kind == "cylinder":
        r, length = prim.size
        n = min(max(math.ceil(length / r), 1), _MAX_SPHERES_PER_AXIS)
        step = length / n
        local = np.zeros((n, 3))
        local[:, 2] = -0.5 * length + step * (np.arange(n) + 0.5)
        radius = math.hypot(r, 0.5 * step)
    else:
        sides = np.asarray(prim.size)
        counts = np.clip(np.round(sides / sides.min()), 1, _MAX_SPHERES_PER_AXIS)
        cell = sides / counts
        axes = [
            -0.5 * s + c * (np.arange(int(k)) + 0.5)
            for s, c, k in zip(sides, cell, counts, strict=True)
        ]
        local = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        radius = 0.5 * float(np.linalg.norm(cell))
    centres = local @ prim.pose[:3, :3].T + prim.pose[:3, 3]
    return centres, float(radius)
