"""scenegen: steady tabletop scenes of balls, boxes, cylinders and trays.

Geometry only: shapes, :class:`Scene` and its JSON-lines files, collision (python-fcl), the
analytic steadiness check, samplers of steady scenes for each symbol, the symbol oracles and an
optional MuJoCo settle check. It imports numpy, trimesh and fcl, never ``torchsym`` or
``kinematics``.
"""

from scenegen.io import SceneWriter, iter_scenes, load_scenes, save_scenes
from scenegen.scene import Query, Scene, SceneFormatError, SceneObject, Table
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
