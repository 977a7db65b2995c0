"""Seed offsets: the one home of how torchsym derives independent random streams.

Every sampled set of a run is drawn from the sampler with the run's seed plus an offset, so
that the bank, the test set, the references and the robot's scenes are independent streams of
one seed and never overlap. The offsets are odd and far apart.
"""

from __future__ import annotations

__all__ = [
    "CALIBRATION_SEED",
    "CANDIDATE_SEED_STRIDE",
    "REFERENCE_SEED_OFFSET",
    "START_SEED_OFFSET",
    "TEST_SEED_OFFSET",
    "robot_candidate_seed",
]

TEST_SEED_OFFSET = 1_000_003
"""A test set is sampled with ``seed + TEST_SEED_OFFSET``: a stream independent of the bank's."""

START_SEED_OFFSET = 5_000_011
"""The robot's default start scenes are sampled with ``seed + START_SEED_OFFSET``."""

REFERENCE_SEED_OFFSET = 7_000_001
"""The robot's default references (``"global"``) are sampled with
``seed + REFERENCE_SEED_OFFSET``."""

CANDIDATE_SEED_STRIDE = 100_003
"""The robot's candidate draws: build ``b`` of a run with seed ``s`` samples with
:func:`robot_candidate_seed` ``(s, b) = s * CANDIDATE_SEED_STRIDE + b + 1``."""

CALIBRATION_SEED = 777
"""Sampler seed of the calibration sets of the symbols' kernel hyperparameters."""


def robot_candidate_seed(seed: int, build: int) -> int:
    """The sampler seed of the robot's candidate re-arrangements for one build.

    Args:
        seed: The run's seed.
        build: 0-based number of the build.

    Returns:
        ``seed * CANDIDATE_SEED_STRIDE + build + 1``.
    """
    return seed * CANDIDATE_SEED_STRIDE + build + 1
