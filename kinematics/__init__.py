"""kinematics: the robot that builds the queried scenes (issue #4).

A shipped URDF of a 7-DoF arm with a three-finger hand (:mod:`kinematics.robot`: batched,
differentiable forward kinematics through pytorch-kinematics, sphere proxies), torch signed
distances of the scene primitives (:mod:`kinematics.sdf`) and independent validation of
trajectories on exact geometry with python-fcl (:mod:`kinematics.validate`). Imports torch,
pytorch_kinematics and scenegen, never torchsym. Every error it raises on purpose derives from
:class:`KinematicsError` (:mod:`kinematics.errors`).
"""

from kinematics.errors import KinematicsError, PlanningError, RobotDescriptionError
from kinematics.robot import CollisionPrimitive, Robot
from kinematics.sdf import SceneSDF
from kinematics.validate import TrajectoryValidator, Validation

__all__ = [
    "CollisionPrimitive",
    "KinematicsError",
    "PlanningError",
    "Robot",
    "RobotDescriptionError",
    "SceneSDF",
    "TrajectoryValidator",
    "Validation",
]
