"""Shared fixtures of the kinematics tests."""

from collections.abc import Iterator

import pytest
import torch

from kinematics.robot import Robot


@pytest.fixture(autouse=True, scope="module")
def one_thread() -> Iterator[None]:
    """pytorch-kinematics' small indexing ops run much faster on one thread on a busy machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def robot() -> Robot:
    """The shipped robot, float64."""
    return Robot.default()
