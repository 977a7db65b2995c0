"""The robot plans a grasp and builds a queried scene by noisy pick-and-place (experiment 2).

Writes ``grasp.png`` (the planned grasp of one object with the path of the palm) and
``built.png`` (the scene as built, the robot at its last release) to the folder given (default
``.``)::

    python examples/robot_builds_a_scene.py /tmp/pictures
"""

import sys
import time
from pathlib import Path

import numpy as np

from kinematics import Robot
from kinematics.build import build
from kinematics.execution import NoiseModel
from kinematics.planning import plan_pick_place
from kinematics.render import render_robot
from scenegen.poses import pose_matrix
from scenegen.scene import Query, Scene, SceneObject
from scenegen.shapes import Ball, Box, Cylinder

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
out.mkdir(parents=True, exist_ok=True)
robot = Robot.default()

# the table now, and the arrangement the learner asks about: on(c1,b1), the cylinder on the box
b1 = SceneObject("b1", Box((0.06, 0.06, 0.06)), np.array([0.12, 0.08, 0.03]), color="green")
c1 = SceneObject("c1", Cylinder(0.03, 0.08), np.array([-0.1, 0.0, 0.04]), color="blue")
s1 = SceneObject("s1", Ball(0.03), np.array([0.2, -0.15, 0.03]), color="red")
scene = Scene((b1, c1, s1))
target = Scene((b1, c1.moved(np.array([0.12, 0.08, 0.10])), s1), query=Query("on", ("c1", "b1")))
print("on the table:", ", ".join(f"{o.name} at {np.round(o.position, 2)}" for o in scene))
print("to build:    ", ", ".join(f"{o.name} at {np.round(o.position, 2)}" for o in target))

# one pick-and-place, planned by batched gradient descent and validated with python-fcl
name = target.query.args[0]
t0 = time.perf_counter()
plan = plan_pick_place(robot, scene, name, pose_matrix(target[name]))
print(f"plan for {name}: success={plan.success} {plan.reason} ({time.perf_counter() - t0:.1f} s)")
render_robot(
    robot,
    scene,
    plan.grasp_q,
    out / "grasp.png",
    trajectory=plan.reach,
    highlight=[name],
    title=f"planned grasp of {name} (green: palm path)",
)

# the whole build, with placement, grasp and sensing noise
result = build(robot, scene, target, noise=NoiseModel(), rng=np.random.default_rng(0))
print(
    f"built in {len(result.operations)} operations ({result.failed_operations} failed), "
    f"success={result.success}, {result.seconds:.1f} s"
)
last = [op for op in result.operations if op.plan_success][-1]
render_robot(
    robot,
    result.built,
    last.plan.place[-1],
    out / "built.png",
    highlight=target.query.args,
    title=f"built: {target.query.atom()}",
)
print(f"wrote {out / 'grasp.png'} and {out / 'built.png'}")
