"""A hand-made clean-up table shared by the clean-up tests."""

import numpy as np

from scenegen import Ball, Box, Scene, SceneObject, Tray
from scenegen.stability import check_steady
from torchsym.cleanup import CleanupNoise

EXACT = CleanupNoise.none()


def table() -> Scene:
    """Hand-made: red tray t1 (right), blue tray t2 (left), box b2 on box b1, a red ball s1."""
    tray = Tray((0.3, 0.22, 0.06), 0.01)
    objs = (
        SceneObject("t1", tray, np.array([0.3, 0.0, 0.03]), color="red"),
        SceneObject("t2", tray, np.array([-0.3, 0.0, 0.03]), color="blue"),
        SceneObject("b1", Box((0.06, 0.06, 0.05)), np.array([0.0, 0.25, 0.025]), color="green"),
        SceneObject("b2", Box((0.05, 0.05, 0.04)), np.array([0.0, 0.25, 0.07]), color="grey"),
        SceneObject("s1", Ball(0.03), np.array([0.0, -0.25, 0.03]), color="red"),
    )
    scene = Scene(objs)
    assert check_steady(scene).steady
    return scene
