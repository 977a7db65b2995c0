"""Fake builders for the robot's candidate source: what a build returns, without the robot."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np


def perfect_builder(robot, scene, target, noise=None, rng=None):
    """Builds and senses exactly the target."""
    return SimpleNamespace(built=target, sensed=target, operations=[1, 2], failed_operations=0)


def shifted_builder(dx):
    """A builder whose result has every object moved by ``dx`` along x (and senses it so)."""

    def build(robot, scene, target, noise=None, rng=None):
        objs = tuple(
            dataclasses.replace(o, position=o.position + np.array([dx, 0.0, 0.0]))
            for o in target.objects
        )
        moved = dataclasses.replace(target, objects=objs)
        return SimpleNamespace(built=moved, sensed=moved, operations=[1], failed_operations=1)

    return build


def noisy_builder(robot, scene, target, noise=None, rng=None):
    """A builder that uses the noise generator: built and sensed both jitter by a few mm."""

    def jitter(s, scale):
        objs = tuple(
            dataclasses.replace(o, position=o.position + rng.normal(0.0, scale, 3))
            for o in s.objects
        )
        return dataclasses.replace(s, objects=objs)

    built = jitter(target, 0.003)
    return SimpleNamespace(
        built=built, sensed=jitter(built, 0.002), operations=[1, 2, 3], failed_operations=1
    )
