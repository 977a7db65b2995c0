"""Package data of :mod:`kinematics`: the shipped robot description ``arm_hand.urdf``."""

__all__: list[str] = []
