"""Pins of the planner's and the builder's outcomes on fixed queries (guards pure re-cuts).

The numbers in ``data/recut_pins.json`` were recorded from the code as it stood before the
planning, execution and robot modules were split; a change of module layout must leave every
success, reason, placed pose and trajectory as it was. Re-record them only when the behaviour
is meant to change: ``KINEMATICS_RECORD_PINS=1 pytest -q -p no:randomly
tests/kinematics/test_recut_pins.py`` (:func:`record_pins`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from kinematics.build import BuildConfig, build
from kinematics.execution import NoiseModel
from kinematics.planning import MotionPlan, PlannerConfig, plan_pick_place
from kinematics.robot import Robot
from scenegen.poses import pose_matrix
from scenegen.scene import Scene, SceneObject
from scenegen.settle import SettleConfig
from scenegen.shapes import Ball, Box

PINS = Path(__file__).parent / "data" / "recut_pins.json"
RECORD = "KINEMATICS_RECORD_PINS"
TOL = {"rtol": 0.0, "atol": 1e-6}
"""Tight: a re-cut runs the same float operations in the same order."""


def _scene() -> Scene:
    return Scene(
        (
            SceneObject("b1", Box((0.05, 0.04, 0.06)), np.array([0.15, 0.0, 0.03])),
            SceneObject("s1", Ball(0.03), np.array([-0.25, 0.2, 0.03])),
        )
    )


QUERIES = {
    "box": ("b1", (-0.1, 0.1, 0.03)),
    "ball": ("s1", (0.0, 0.25, 0.03)),
    "clash": ("b1", (-0.25, 0.2, 0.03)),  # inside the ball: fails before planning
}


def _plan(robot: Robot, name: str) -> MotionPlan:
    obj, xyz = QUERIES[name]
    scene = _scene()
    return plan_pick_place(robot, scene, obj, pose_matrix(scene[obj].moved(np.array(xyz))))


def _plan_record(plan: MotionPlan) -> dict[str, Any]:
    return {
        "success": plan.success,
        "reason": plan.reason,
        "placed_pose": plan.placed_pose.tolist(),
        "reach": plan.reach.tolist(),
        "grasp_q": plan.grasp_q.tolist(),
        "place": plan.place.tolist(),
    }


def _build_record(robot: Robot) -> dict[str, Any]:
    start = Scene(
        (
            SceneObject("b1", Box((0.05, 0.05, 0.05)), np.array([0.05, 0.0, 0.025])),
            SceneObject("s1", Ball(0.03), np.array([-0.1, 0.1, 0.03])),
        )
    )
    target = start.replace(objects=(start["b1"], start["s1"].moved(np.array([0.15, 0.15, 0.03]))))
    r = build(
        robot,
        start,
        target,
        noise=NoiseModel.none(),
        config=BuildConfig(settle=SettleConfig(method="analytic")),
        planner_config=PlannerConfig(seeds=8, trajectory_seeds=2),
    )
    return {
        "success": r.success,
        "operations": [[op.object, op.purpose, op.success] for op in r.operations],
        "built": {o.name: pose_matrix(o).tolist() for o in r.built.objects},
        "plans": [_plan_record(op.plan) for op in r.operations],
    }


def record_pins(robot: Robot) -> dict[str, Any]:
    """Today's outcomes of every pinned query (written to :data:`PINS` when recording)."""
    out = {name: _plan_record(_plan(robot, name)) for name in QUERIES}
    out["build"] = _build_record(robot)
    return out


@pytest.fixture(scope="module")
def pins(robot: Robot) -> dict[str, Any]:
    if os.environ.get(RECORD):
        PINS.parent.mkdir(exist_ok=True)
        PINS.write_text(json.dumps(record_pins(robot), indent=1) + "\n", encoding="utf-8")
    return json.loads(PINS.read_text(encoding="utf-8"))


def _check_plan(got: dict[str, Any], want: dict[str, Any]) -> None:
    assert got["success"] == want["success"]
    assert got["reason"] == want["reason"]
    for key in ("placed_pose", "reach", "grasp_q", "place"):
        g = torch.tensor(got[key], dtype=torch.float64)
        w = torch.tensor(want[key], dtype=torch.float64)
        torch.testing.assert_close(g, w, equal_nan=True, **TOL, msg=key)


@pytest.mark.parametrize("name", sorted(QUERIES))
def test_pick_place_is_pinned(robot: Robot, pins: dict[str, Any], name: str) -> None:
    _check_plan(_plan_record(_plan(robot, name)), pins[name])


def test_build_is_pinned(robot: Robot, pins: dict[str, Any]) -> None:
    got, want = _build_record(robot), pins["build"]
    assert got["success"] == want["success"]
    assert got["operations"] == want["operations"]
    assert sorted(got["built"]) == sorted(want["built"])
    for name, pose in want["built"].items():
        torch.testing.assert_close(
            torch.tensor(got["built"][name]), torch.tensor(pose), **TOL, msg=name
        )
    assert len(got["plans"]) == len(want["plans"])
    for g, w in zip(got["plans"], want["plans"], strict=True):
        _check_plan(g, w)
