"""kinematics: the robot that builds the queried scenes (issue #4).

A shipped URDF of a 7-DoF arm with a dexterous hand, differentiable forward kinematics through
pytorch-kinematics, torch signed distances of the scene primitives and batched pick-and-place
trajectory optimisation. It imports torch, pytorch_kinematics and scenegen. Nothing is
exported yet: the package is reserved in the distribution so the import direction
(``scenegen`` <- ``kinematics`` <- ``torchsym``) is fixed from the start.
"""

__all__: list[str] = []
