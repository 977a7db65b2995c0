"""Pick-and-place planning on random feasible queries from the scene samplers (issue #4).

Each query is a scene of ``sample_scenes("cleanup" | "on" | "close" | "inside", ...)``, a random
movable object of it (not a tray, nothing resting on it, lying flat; wherever the sampler put it)
and a target pose: the same object, turned by a random yaw, resting free on the table at a random
spot of the reachable workspace (``|x| <= 0.45``, ``-0.3 <= y <= 0.3`` and within 0.9 m of the
robot's base axis, where the hand can still be held near upright) clear of the other objects,
or (two queries in five, where there is one) on the floor of a tray or on the top of a box of the
scene. ``plan_pick_place`` plans it from the home
configuration; the script reports:

- the share of queries planned successfully (target: at least 95%);
- collisions among the validated plans, re-checked here on exact geometry with the
  validator (target: 0), and swept configurations beyond the joint limits (target: 0);
- planning time per pick-and-place, wall clock and CPU (median, 95th percentile; target: median
  under 2 s on 2 cores);
- the placement error of the successful plans (target: below 5 mm);
- the speed-up of the batched seeds over the same seeds optimised one at a time, measured side
  by side on the first ``--speedup-queries`` queries (same plan, same seeds);
- with ``--compare SETTINGS``, every query planned again right after with other
  :class:`~kinematics.planning.PlannerConfig` settings, and the ratio of the median times.

Run::

    python benchmarks/pick_place.py --queries 100 --seed 0 --csv /tmp/pick_place.csv
    python benchmarks/pick_place.py --queries 100 --seed 0 --compare "budgets=(1.0,)"
"""

from __future__ import annotations

import argparse
import ast
import csv
import logging
import math
import os
import platform
import statistics
import sys
import time
from collections.abc import Iterator

import numpy as np
import torch

from kinematics.planning import MotionPlan, PlannerConfig, plan_pick_place
from kinematics.robot import Robot
from kinematics.validate import TrajectoryValidator
from scenegen.poses import pose_matrix
from scenegen.samplers import sample_scene, scene_rng
from scenegen.scene import Scene, SceneObject
from scenegen.shapes import Box, Cylinder, Tray
from scenegen.transforms import quat_from_axis_angle, quat_multiply

TASKS = ("cleanup", "on", "close", "inside")
REACH_X = 0.45
REACH_Y = (-0.3, 0.3)
REACH_R = 0.9  # targets within this horizontal distance of the robot's base axis (m)
BASE_XY = np.array([0.0, -0.55])
FINGER_ROOM = 0.06  # free space kept around a target footprint for the fingers (m)


def _on_top(obj: SceneObject, other: SceneObject) -> bool:
    """Whether ``other`` rests on (or leans against the top of) ``obj``."""
    if other.bottom_z() < obj.top_z() - 0.01:
        return False
    lo, hi = obj.aabb()
    lo2, hi2 = other.aabb()
    return bool(np.all(lo2[:2] < hi[:2]) and np.all(lo[:2] < hi2[:2]))


def _flat(obj: SceneObject) -> bool:
    """Resting flat: a box face, a cylinder's cap or side, a ball (within 2 degrees)."""
    if isinstance(obj.shape, Cylinder):
        z = abs(float(obj.rotation[2, 2]))
        return z > math.cos(math.radians(2)) or z < math.sin(math.radians(2))
    if isinstance(obj.shape, Box):
        return float(np.abs(obj.rotation[2]).max()) > math.cos(math.radians(2))
    return True


def movable(scene: Scene) -> list[str]:
    """Objects a query may move: not trays, lying flat, nothing on top of them."""
    out = []
    for o in scene.objects:
        if isinstance(o.shape, Tray) or not _flat(o):
            continue
        if any(_on_top(o, p) for p in scene.objects if p.name != o.name):
            continue
        out.append(o.name)
    return out


def _footprint_gap(a: SceneObject, b: SceneObject) -> float:
    la, ua = a.aabb()
    lb, ub = b.aabb()
    return float(np.max(np.maximum(lb[:2] - ua[:2], la[:2] - ub[:2])))


def _target_on_table(
    rng: np.random.Generator, scene: Scene, obj: SceneObject, quat: np.ndarray
) -> SceneObject | None:
    probe = obj.moved(np.zeros(3), quat)
    h = probe.world_half_extents()
    others = [o for o in scene.objects if o.name != obj.name]
    for _ in range(200):
        xy = np.array([rng.uniform(-REACH_X, REACH_X), rng.uniform(*REACH_Y)])
        if np.linalg.norm(xy - obj.position[:2]) < 0.1 or np.linalg.norm(xy - BASE_XY) > REACH_R:
            continue
        cand = probe.moved(np.array([xy[0], xy[1], h[2]]))
        if all(_footprint_gap(cand, o) > FINGER_ROOM for o in others) and (
            _footprint_gap(cand, obj) > 0.0
        ):
            return cand
    return None


def _target_on_support(
    rng: np.random.Generator, scene: Scene, obj: SceneObject, quat: np.ndarray
) -> SceneObject | None:
    probe = obj.moved(np.zeros(3), quat)
    h = probe.world_half_extents()
    supports = []
    for s in scene.objects:
        if s.name == obj.name or not _flat(s):
            continue
        if any(_on_top(s, p) for p in scene.objects if p.name not in (s.name, obj.name)):
            continue
        if isinstance(s.shape, Tray):
            inner = 0.5 * np.asarray(s.shape.extents[:2]) - s.shape.wall - FINGER_ROOM * 0.5
            room = inner - h[:2]  # in the tray's frame (trays stand upright, yawed)
            if np.all(room > 0):
                z = s.bottom_z() + s.shape.wall
                supports.append((s, room, z))
        elif isinstance(s.shape, Box):
            k = int(np.argmax(np.abs(s.rotation[2])))
            half = s.shape.half_extents()[[i for i in range(3) if i != k]]
            if np.all(half >= h[:2] * 0.8):
                supports.append((s, np.zeros(2), s.top_z()))
    if not supports:
        return None
    s, room, z = supports[int(rng.integers(len(supports)))]
    others = [o for o in scene.objects if o.name not in (s.name, obj.name)]
    for _ in range(20):
        local = rng.uniform(-room, room) if np.any(room > 0) else np.zeros(2)
        xy = s.position[:2] + s.rotation[:2, :2] @ local
        if not (abs(xy[0]) <= REACH_X + 0.05 and REACH_Y[0] - 0.05 <= xy[1] <= REACH_Y[1] + 0.05):
            continue
        if np.linalg.norm(xy - BASE_XY) > REACH_R:
            continue
        cand = probe.moved(np.array([xy[0], xy[1], z + h[2]]))
        if all(_footprint_gap(cand, o) > FINGER_ROOM for o in others):
            return cand
    return None


def queries(n: int, seed: int) -> Iterator[tuple[str, Scene, str, np.ndarray, str]]:
    """``n`` random feasible queries: ``(task, scene, object, target pose 4 x 4, kind)``."""
    rng = np.random.default_rng(seed)
    i = 0
    made = 0
    while made < n:
        task = TASKS[i % len(TASKS)]
        scene = sample_scene(task, scene_rng(seed, task, i))
        i += 1
        names = movable(scene)
        if not names:
            continue
        obj = scene[names[int(rng.integers(len(names)))]]
        yaw = quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), rng.uniform(-math.pi, math.pi))
        quat = quat_multiply(yaw, obj.quaternion)
        target = None
        kind = "table"
        if rng.random() < 0.4:
            target = _target_on_support(rng, scene, obj, quat)
            kind = "support"
        if target is None:
            target = _target_on_table(rng, scene, obj, quat)
            kind = "table"
        if target is None:
            continue
        made += 1
        yield task, scene, obj.name, pose_matrix(target), kind


def recheck(robot: Robot, scene: Scene, obj: str, plan: MotionPlan) -> tuple[int, int]:
    """Independent re-validation of a plan: ``(collisions, limit violations)``."""
    v = TrajectoryValidator(robot, scene)
    reach = v.validate(torch.cat([plan.reach, plan.grasp_q[None]]), grasped=obj, substeps=8)
    place = v.validate(plan.place, held=(obj, plan.palm_T_object), substeps=8)
    return (
        len(reach.collisions) + len(place.collisions),
        reach.limit_violations + place.limit_violations,
    )


def _settings(text: str) -> dict[str, object]:
    """``'budgets=(1.0,),seeds=8'`` -> ``{"budgets": (1.0,), "seeds": 8}`` (Python literals)."""
    tree = ast.parse(f"dict({text})", mode="eval").body
    if not isinstance(tree, ast.Call) or tree.args or any(k.arg is None for k in tree.keywords):
        raise SystemExit(f"pick_place: --compare: expected NAME=VALUE,..., got {text!r}")
    try:
        return {str(k.arg): ast.literal_eval(k.value) for k in tree.keywords}
    except ValueError as e:
        raise SystemExit(f"pick_place: --compare: {e} in {text!r}") from None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--queries", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    ap.add_argument("--speedup-queries", type=int, default=10)
    ap.add_argument("--csv", type=str, default=None, help="write one row per query here")
    ap.add_argument("--seeds", type=int, default=None, help="first-stage seeds per phase")
    ap.add_argument("--iterations", type=int, default=None, help="first-stage iterations")
    ap.add_argument("--trajectory-iterations", type=int, default=None)
    ap.add_argument("--verbose", action="store_true")
    ap.add_argument(
        "--compare",
        default=None,
        metavar="SETTINGS",
        help="also plan every query, right after, with these PlannerConfig settings (e.g. "
        "'budgets=(1.0,)' or 'seeds=16,ik_iterations=30') and print the ratio of the medians",
    )
    ap.add_argument(
        "--symbols",
        default=None,
        help="comma-separated (e.g. upright,on,close): instead of single pick-and-places, let "
        "the robot build --queries re-arrangements per symbol drawn from the learner's default "
        "candidate distribution (any face down), one after another from the last built scene",
    )
    args = ap.parse_args(argv)
    if args.symbols:
        torch.set_num_threads(args.threads)
        return build_queries(args.symbols.split(","), args.queries, args.seed, args.csv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)
    torch.set_num_threads(args.threads)
    robot = Robot.default()
    overrides = {
        k: v
        for k, v in (
            ("seeds", args.seeds),
            ("iterations", args.iterations),
            ("trajectory_iterations", args.trajectory_iterations),
        )
        if v is not None
    }
    config = PlannerConfig(**overrides)
    other = PlannerConfig(**{**overrides, **_settings(args.compare)}) if args.compare else None
    other_rows: list[tuple[float, bool, int]] = []
    print(
        f"pick_place: {args.queries} queries, seed {args.seed}, torch {torch.__version__}, "
        f"{args.threads} thread(s), {os.cpu_count()} CPUs, "
        f"{platform.processor() or platform.machine()}, "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    fields = [
        "query",
        "task",
        "object",
        "kind",
        "target_kind",
        "success",
        "reason",
        "seconds",
        "cpu_seconds",
        "placement_error_mm",
        "rotation_error_deg",
        "collisions",
        "limit_violations",
        "sequential_seconds",
        "sequential_same_plan",
    ]
    out = None
    writer = None
    if args.csv:
        out = open(args.csv, "w", newline="")  # noqa: SIM115 - closed below
        writer = csv.DictWriter(out, fieldnames=fields)
        writer.writeheader()
    plan_pick_place(robot, *_warmup())  # builds the cached float32 copy and hand table
    rows = []
    seq_pairs = []
    for q, (task, scene, name, target, kind) in enumerate(queries(args.queries, args.seed)):
        t0, c0 = time.perf_counter(), time.process_time()
        plan = plan_pick_place(robot, scene, name, target, config=config)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        coll, lim = recheck(robot, scene, name, plan) if plan.success else (0, 0)
        row = {
            "query": q,
            "task": task,
            "object": name,
            "kind": scene[name].kind,
            "target_kind": kind,
            "success": plan.success,
            "reason": plan.reason,
            "seconds": round(wall, 4),
            "cpu_seconds": round(cpu, 4),
            "placement_error_mm": round(1000 * plan.placement_error, 4),
            "rotation_error_deg": round(math.degrees(plan.rotation_error), 4),
            "collisions": coll,
            "limit_violations": lim,
            "sequential_seconds": "",
            "sequential_same_plan": "",
        }
        if other is not None:
            t1 = time.perf_counter()
            alt = plan_pick_place(robot, scene, name, target, config=other)
            alt_wall = time.perf_counter() - t1
            alt_bad = sum(recheck(robot, scene, name, alt)) if alt.success else 0
            other_rows.append((alt_wall, alt.success, alt_bad))
        if q < args.speedup_queries:
            seq_cfg = PlannerConfig(**overrides, batched=False)
            t1 = time.perf_counter()
            seq = plan_pick_place(robot, scene, name, target, config=seq_cfg)
            seq_wall = time.perf_counter() - t1
            same = seq.success == plan.success and (
                not plan.success or bool(torch.allclose(seq.place, plan.place, atol=1e-3))
            )
            row["sequential_seconds"] = round(seq_wall, 4)
            row["sequential_same_plan"] = same
            seq_pairs.append((wall, seq_wall, same))
        rows.append(row)
        if writer is not None:
            writer.writerow(row)
            assert out is not None
            out.flush()
        status = "ok" if plan.success else f"FAILED: {plan.reason}"
        print(
            f"[{q:3d}] {task:8s} {name:3s} ({scene[name].kind:8s}) -> {kind:7s} "
            f"{wall:5.2f} s  err {1000 * plan.placement_error:6.2f} mm  {status}",
            flush=True,
        )
    if out is not None:
        out.close()
    n = len(rows)
    ok = [r for r in rows if r["success"]]
    walls = sorted(r["seconds"] for r in rows)
    cpus = sorted(r["cpu_seconds"] for r in rows)

    def pct(v: list[float], p: float) -> float:
        return float(np.percentile(v, p)) if v else math.nan

    print("\n== summary ==")
    print(
        f"success rate            {len(ok)}/{n} = {100 * len(ok) / max(n, 1):.1f}%  (target >= 95%)"
    )
    print(f"collisions in validated {sum(r['collisions'] for r in ok)}  (target 0)")
    print(f"limit violations        {sum(r['limit_violations'] for r in ok)}  (target 0)")
    print(f"planning time (wall)    median {pct(walls, 50):.2f} s, p95 {pct(walls, 95):.2f} s")
    print(
        f"planning time (CPU)     median {pct(cpus, 50):.2f} s, p95 {pct(cpus, 95):.2f} s"
        "  (target: median < 2 s)"
    )
    errs = [r["placement_error_mm"] for r in ok]
    if errs:
        print(
            f"placement error         median {statistics.median(errs):.4f} mm, "
            f"max {max(errs):.4f} mm  (target < 5 mm)"
        )
    if seq_pairs:
        b = sum(p[0] for p in seq_pairs)
        s = sum(p[1] for p in seq_pairs)
        same = sum(p[2] for p in seq_pairs)
        print(
            f"batched vs sequential   {s:.2f} s / {b:.2f} s = {s / b:.2f}x speed-up on "
            f"{len(seq_pairs)} queries ({config.seeds} + {config.trajectory_seeds} seeds per "
            f"phase); same plan in {same}/{len(seq_pairs)}"
        )
    if other_rows:
        mine, theirs = pct(walls, 50), pct(sorted(r[0] for r in other_rows), 50)
        print(
            f"compared with {args.compare}: median {mine:.3f} s vs {theirs:.3f} s = "
            f"{mine / theirs:.2f}x the time; success {len(ok)}/{n} vs "
            f"{sum(r[1] for r in other_rows)}/{n}; collisions and limit violations "
            f"{sum(r['collisions'] + r['limit_violations'] for r in ok)} vs "
            f"{sum(r[2] for r in other_rows)} (measured query by query, interleaved)"
        )
    fails = [r for r in rows if not r["success"]]
    for r in fails:
        print(
            f"  failed [{r['query']}] {r['task']} {r['object']} -> {r['target_kind']}: "
            f"{r['reason']}"
        )
    return 0


BUILD_FIELDS = (
    "symbol",
    "query",
    "built",
    "final_failed",
    "operations",
    "failed_operations",
    "regrasps",
    "feature_error",
    "seconds",
    "planning_seconds",
    "left_out",
    "collisions",
    "failures",
)


def _recheck_build(robot: Robot, result: object) -> int:
    """Table and self-collisions of every executed trajectory, re-checked at 8 substeps.

    Collisions with objects need the scene each plan was made in, which the build does not
    keep; the planner's validator checked those (4 substeps). Table, self-collision and joint
    limits do not depend on the objects, so they are re-checked here against an empty table.
    """
    empty = TrajectoryValidator(robot, Scene(()))
    bad = 0
    for op in result.operations:  # type: ignore[attr-defined]
        if op.execution is None or op.plan is None:
            continue
        steps = getattr(op.plan, "steps", (op.plan,))[:1]  # the step that was executed
        for plan in steps:
            for traj in (plan.reach, plan.place):
                if len(traj) > 1:
                    v = empty.validate(traj, substeps=8)
                    bad += len(v.collisions) + len(getattr(v, "self_collisions", ()))
    return bad


def build_queries(symbols: list[str], n: int, seed: int, csv_path: str | None) -> int:
    """Build ``n`` re-arrangements per symbol from the default candidates; print the figures."""
    from torchsym.active.robot import RobotSource
    from torchsym.active.teachers import OracleTeacher
    from torchsym.symbols.registry import symbol_spec

    robot = Robot.default()
    out = open(csv_path, "w", newline="") if csv_path else None  # noqa: SIM115 - closed below
    writer = csv.DictWriter(out, fieldnames=BUILD_FIELDS) if out else None
    if writer is not None:
        writer.writeheader()
    summary = []
    for sym in symbols:
        spec = symbol_spec(sym)
        # the learner's candidate source with one candidate per query: a random draw of the
        # default distribution (no model is fitted: only the builds are measured)
        source = RobotSource(sym, spec.feature_map(), robot=robot, candidates=1, seed=seed)
        teacher = OracleTeacher(sym)
        for offer in source.initial(None):  # the first scene where the symbol holds
            if offer.situation is not None and teacher.label(offer.situation):
                source.commit(offer, torch.tensor(True))
                break
        rows = []
        for q in range(n):
            _, handle = source.draw(None)
            offer = source.realise(handle, torch.tensor(0))
            source.commit(offer, None)
            b = offer.build
            result = source.last_result
            if b is None or result is None:
                raise RuntimeError("the robot source returned no build")
            final = [op for op in result.operations if op.purpose == "place"]
            row = {
                "symbol": sym,
                "query": q,
                "built": bool(result.success),
                "final_failed": sum(not op.success for op in final),
                "operations": b.operations,
                "failed_operations": b.failed_operations,
                "regrasps": b.regrasps,
                "feature_error": round(b.feature_error, 4),
                "seconds": round(b.seconds, 3),
                "planning_seconds": round(result.planning_seconds, 3),
                "left_out": b.left_out,
                "collisions": _recheck_build(robot, result),
                "failures": " | ".join(b.failures),
            }
            rows.append(row)
            if writer is not None and out is not None:
                writer.writerow(row)
                out.flush()
            print(
                f"[{sym} {q:3d}] {'built' if row['built'] else 'NOT BUILT'} "
                f"{b.operations} ops ({b.failed_operations} failed, {b.regrasps} regrasps) "
                f"err {b.feature_error:.3f}  {b.seconds:.1f} s  left out {b.left_out}"
                + (f"  [{row['failures']}]" if row["failures"] else ""),
                flush=True,
            )
        summary.append((sym, rows))
    if out is not None:
        out.close()
    print("\n== summary (targets: >= 90% built, median feature error <= 0.5, 0 collisions) ==")
    for sym, rows in summary:
        k = len(rows)
        built = sum(r["built"] for r in rows)
        clean = sum(r["built"] and r["final_failed"] == 0 for r in rows)
        errs = [r["feature_error"] for r in rows]
        print(
            f"{sym:8s} built {built}/{k}, with no failed final placement {clean}/{k}; "
            f"median feature error {statistics.median(errs):.3f}; "
            f"collisions {sum(r['collisions'] for r in rows)}; "
            f"regrasps {sum(r['regrasps'] for r in rows)}; "
            f"median time per query {statistics.median(r['seconds'] for r in rows):.1f} s "
            f"(planning {statistics.median(r['planning_seconds'] for r in rows):.1f} s); "
            f"candidates left out per query {statistics.mean(r['left_out'] for r in rows):.2f}"
        )
    return 0


def _warmup() -> tuple[Scene, str, np.ndarray]:
    """A small query, planned once before timing (it builds the planner's cached tables)."""
    scene = Scene((SceneObject("b1", Box((0.05, 0.05, 0.05)), np.array([0.1, 0.0, 0.025])),))
    target = np.eye(4)
    target[:3, 3] = [-0.1, 0.05, 0.025]
    return scene, "b1", target


if __name__ == "__main__":
    sys.exit(main())
