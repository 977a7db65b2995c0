"""Fixtures of the PRADA tests: the gripper rules and an uncertain belief over them."""

import pytest

from torchsym.relational import parse_rules

GRIPPER = """
grab(X): -inhand(Y), clear(X) -> 0.9: inhand(X) | 0.1: noise

putin(X): inhand(Y), tray(X) -> 0.9: inside(Y,X), -inhand(Y) | 0.1: noise
"""


@pytest.fixture
def gripper():
    """Grab a clear object with an empty hand; put the held one into a tray."""
    return parse_rules(GRIPPER)


@pytest.fixture
def uncertain_belief():
    """A belief over two balls and two trays, every atom uncertain."""
    return {
        "clear(b1)": 0.8,
        "clear(b2)": 0.5,
        "inhand(b2)": 0.3,
        "tray(t1)": 0.9,
        "tray(t2)": 0.6,
        "inside(b2,t2)": 0.2,
    }
