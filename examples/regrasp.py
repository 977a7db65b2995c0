"""The robot stands a lying cylinder up through an intermediate placement (a regrasp).

``plan_regrasp`` puts the object down at a free table spot with the goal's face down, grasps it
again and places it at the goal; every step is planned and validated. The direct move is
skipped here (``RegraspConfig(direct=False)``) so that both grasps are drawn. Writes
``regrasp_first.png`` (the first grasp, with the intermediate placement in grey) and
``regrasp_second.png`` (the second grasp at the intermediate placement, with the goal in grey)::

    python examples/regrasp.py /tmp/pictures
"""

import math
import sys
import time
from pathlib import Path

import numpy as np

from kinematics import Robot
from kinematics.planning.regrasp import RegraspConfig, plan_regrasp
from kinematics.render import render_robot
from scenegen.poses import with_pose
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Box, Cylinder
from scenegen.transforms import quat_from_axis_angle

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
out.mkdir(parents=True, exist_ok=True)
robot = Robot.default()

lying = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), math.pi / 2)
c1 = SceneObject("c1", Cylinder(0.03, 0.12), np.array([0.05, 0.0, 0.03]), lying, color="blue")
b1 = SceneObject("b1", Box((0.06, 0.06, 0.06)), np.array([-0.2, 0.15, 0.03]), color="green")
scene = Scene((c1, b1))
goal = np.eye(4)
goal[:3, 3] = [0.2, 0.15, 0.06]  # standing, 15 cm away

t = time.perf_counter()
plan = plan_regrasp(robot, scene, "c1", goal, regrasp=RegraspConfig(direct=False))
seconds = time.perf_counter() - t
print(f"regrasp planned: {plan.success} in {seconds:.1f} s ({len(plan.steps)} steps)")
if not plan.success:
    sys.exit(f"no regrasp found: {plan.reason}")
first, second = plan.steps
spot = plan.intermediate
print("intermediate placement at", np.round(spot[:3, 3], 3).tolist())
for k, step in enumerate(plan.steps, 1):
    print(f"step {k}: placement error {1000 * step.placement_error:.2f} mm, validated")


def ghost(name: str, pose: np.ndarray) -> SceneObject:
    return SceneObject(name, c1.shape, pose[:3, 3], with_pose(c1, pose).quaternion, color="gray")


there = scene.replace(objects=(with_pose(c1, first.placed_pose), b1))
render_robot(
    robot,
    scene.replace(objects=(*scene.objects, ghost("c1 placed", spot))),
    first.grasp_q,
    out / "regrasp_first.png",
    trajectory=first.reach,
    title="first grasp (grey: the intermediate placement)",
)
render_robot(
    robot,
    there.replace(objects=(*there.objects, ghost("c1 goal", goal))),
    second.grasp_q,
    out / "regrasp_second.png",
    trajectory=second.reach,
    title="second grasp (grey: the goal)",
)
print("wrote", out / "regrasp_first.png", "and", out / "regrasp_second.png")
