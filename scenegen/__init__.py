"""scenegen: steady tabletop scenes of balls, boxes, cylinders and trays.

Geometry only: shapes, :class:`Scene` and its JSON-lines files, collision (python-fcl), the
analytic steadiness check, settling a released scene (drop, fall, free spot; optionally
MuJoCo), poses up to a shape's symmetries, samplers of steady scenes for each symbol and the
symbol oracles. Every error it raises on purpose derives from :class:`ScenegenError`
(:mod:`scenegen.errors`). It imports numpy, trimesh and fcl (MuJoCo lazily), never
``torchsym`` or ``kinematics``.
"""

from scenegen.errors import SceneFormatError, ScenegenError
from scenegen.io import SceneWriter, iter_scenes, load_scenes, save_scenes
from scenegen.scene import Query, Scene, SceneObject, Table
from scenegen.shapes import Ball, Box, Cylinder, Shape, Tray
from scenegen.tolerance import Tolerance, tol, tolerances

__version__ = "0.1.0"

__all__ = [
    "Ball",
    "Box",
    "Cylinder",
    "Query",
    "Scene",
    "SceneFormatError",
    "SceneObject",
    "SceneWriter",
    "ScenegenError",
    "Shape",
    "Table",
    "Tolerance",
    "Tray",
    "__version__",
    "iter_scenes",
    "load_scenes",
    "save_scenes",
    "tol",
    "tolerances",
]
