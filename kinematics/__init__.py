"""kinematics: the robot that builds the queried scenes (issue #4).

A shipped URDF of a 7-DoF arm with a three-finger hand (:mod:`kinematics.robot`: batched,
differentiable forward kinematics through pytorch-kinematics, sphere proxies; the URDF is read by
:mod:`kinematics.urdf`), torch signed distances of the scene primitives (:mod:`kinematics.sdf`),
the batched optimisers (:mod:`kinematics.optim`) and inverse kinematics (:mod:`kinematics.ik`)
of the pick-and-place planner (:mod:`kinematics.planning`), noisy execution of its plans
(:mod:`kinematics.execution`), building a target arrangement from them (:mod:`kinematics.build`)
and independent validation of trajectories on exact geometry with python-fcl
(:mod:`kinematics.validate`). Imports torch, pytorch_kinematics and scenegen, never torchsym.
Every error it raises on purpose derives from :class:`KinematicsError` (:mod:`kinematics.errors`).
"""

from kinematics.errors import KinematicsError, PlanningError, RobotDescriptionError
from kinematics.robot import Robot
from kinematics.sdf import SceneSDF
from kinematics.urdf import CollisionPrimitive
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
