"""torchsym: a robot learns grounded relational symbols from a teacher by active learning.

The learning side of the project. This release ships the symbolic state of a scene as the
oracles define it (:func:`torchsym.state.oracle_state`); the GP symbol classifiers, the
acquisition functions and the active-learning loop build on it. Geometry lives in
:mod:`scenegen`, the robot in :mod:`kinematics`.
"""

from torchsym.state import ground_atoms, oracle_state

__version__ = "0.1.0"

__all__ = ["__version__", "ground_atoms", "oracle_state"]
