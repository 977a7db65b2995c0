"""kinematics' exceptions: one root, built-in types as mixins."""

import pytest

import kinematics
from kinematics.errors import KinematicsError, PlanningError, RobotDescriptionError
from kinematics.robot import Robot


@pytest.mark.parametrize(
    ("error", "builtin"), [(RobotDescriptionError, ValueError), (PlanningError, RuntimeError)]
)
def test_every_error_is_a_kinematics_error_and_its_builtin_kind(error, builtin):
    assert issubclass(error, KinematicsError) and issubclass(error, builtin)


def test_the_package_exports_the_root():
    assert kinematics.KinematicsError is KinematicsError
    assert kinematics.RobotDescriptionError is RobotDescriptionError


def test_a_bad_description_is_caught_as_the_family(tmp_path):
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(KinematicsError, match="not a valid URDF"):
        Robot.from_urdf(broken, arm_joints=["j"], hand_joints=["h"], fingertips=["a"], palm="a")
