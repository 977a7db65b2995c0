"""The exceptions of :mod:`kinematics`: one root, built-in types as mixins.

Every error the package raises on purpose for its own reasons derives from
:class:`KinematicsError`, so a caller can catch the family (``except KinematicsError``) or the
kind (``except ValueError``); the command line prints any of them as one line. Modelled on
``botorch/exceptions/errors.py``. A release that cannot be settled raises scenegen's
:class:`scenegen.errors.SettleError` (settling is geometry).
"""

from __future__ import annotations

__all__ = ["KinematicsError", "PlanningError", "RobotDescriptionError"]


class KinematicsError(Exception):
    """The root of kinematics' exceptions."""


class RobotDescriptionError(KinematicsError, ValueError):
    """A robot description is missing, malformed or does not match the names asked for.

    Attributes:
        message: What is wrong, without the source.
        source: The URDF file, or ``"<urdf text>"`` when the description was given as text.
    """

    def __init__(self, message: str, source: str) -> None:
        self.message = message
        self.source = source
        super().__init__(f"{source}: {message}")


class PlanningError(KinematicsError, RuntimeError):
    """The planner had nothing to judge (no grasp or placement candidate was produced).

    A plan that merely fails (no valid trajectory found) is not an error: it comes back with
    ``success`` false and a reason.
    """
