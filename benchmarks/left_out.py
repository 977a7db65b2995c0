"""How much of the learner's default candidate distribution the robot leaves out, per symbol.

For each symbol, the tables are the first ``--tables`` sampled scenes where the symbol holds
(as ``RobotSource`` starts); from each, ``--draws`` candidate re-arrangements are drawn as the
robot's candidate source draws them (the sampler with ``objects=``, any face down; what the
hand cannot grasp stays where it is) and judged by
:func:`kinematics.planning.goals.goal_problems`. Prints the share left out and the reasons
by kind, and how many objects of the tables stay where they are because the hand does not
grasp them there (leaning, wider than the hand, no face for both fingers). No planning: this
is the filter only. Run::

    python benchmarks/left_out.py --symbols upright,on,close --tables 10 --draws 50
"""

from __future__ import annotations

import argparse
import collections
import sys

from kinematics.planning.goals import goal_problems, graspable, keep_ungraspable
from kinematics.robot import Robot
from scenegen.oracles import holds
from scenegen.samplers import sample_scenes
from torchsym.seeds import START_SEED_OFFSET, robot_candidate_seed

KINDS = (
    ("off the table", "off the table"),
    ("out of reach", "reach of"),
    ("inside another object", "is inside"),
    ("leaning", "leans"),
    ("wider than the hand", "wider than the hand"),
    ("no face for both fingers", "holds both fingers"),
    ("a tray", "a tray"),
    ("no room for the fingers", "no room for the fingers"),
    ("not steady", "not steady"),
    ("turn onto another face too low", "turning it onto another face"),
)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--symbols", default="upright,on,close")
    ap.add_argument("--tables", type=int, default=10)
    ap.add_argument("--draws", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    robot = Robot.default()
    for sym in args.symbols.split(","):
        tables = []
        for scene in sample_scenes(sym, 200, seed=args.seed + START_SEED_OFFSET):
            if holds(sym, scene, *scene.query.args):
                tables.append(scene)
                if len(tables) == args.tables:
                    break
        kinds: collections.Counter[str] = collections.Counter()
        left = total = 0
        objects = sum(len(t.objects) for t in tables)
        kept = collections.Counter(o.kind for t in tables for o in t.objects if not graspable(o))
        for t, table in enumerate(tables):
            seed = robot_candidate_seed(args.seed + t, 0)
            for scene in sample_scenes(sym, args.draws, seed=seed, objects=table.objects):
                scene = keep_ungraspable(table, scene)  # what the hand cannot grasp stays
                total += 1
                problems = goal_problems(robot, table, scene)
                if problems:
                    left += 1
                    reason = next(iter(problems.values()))
                    kinds[next((k for k, key in KINDS if key in reason), "other")] += 1
        share = left / max(total, 1)
        detail = ", ".join(f"{k} {v}" for k, v in kinds.most_common())
        print(f"{sym:8s} left out {left}/{total} = {100 * share:.1f}%  ({detail or 'none'})")
        still = ", ".join(f"{k} {v}" for k, v in kept.most_common()) or "none"
        print(
            f"{'':8s} objects the hand does not grasp where they are, kept in place: "
            f"{sum(kept.values())}/{objects} ({still})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
