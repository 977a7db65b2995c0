"""The ``scenegen`` command: sample, check and render scene files.

::

    scenegen sample --task on -n 500 --seed 0 -o on.jsonl      # '-o -' writes to stdout
    scenegen check on.jsonl [--physics]
    scenegen render on.jsonl --index 3 -o scene.png
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from scenegen.errors import SceneFormatError, ScenegenError
from scenegen.io import SceneWriter, iter_scenes, prepare_output
from scenegen.scene import Scene

__all__ = ["OneLineParser", "main", "whole_number"]


def whole_number(minimum: int = 0) -> Callable[[str], int]:
    """An argparse type: a whole number of at least ``minimum``, with a one-line error."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {v}")
        return v

    return parse


_positive_int = whole_number(0)


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (no usage block), exit status 2."""

    def error(self, message: str) -> None:  # noqa: D102
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    from scenegen.samplers import TASKS

    p = OneLineParser(prog="scenegen", description="Steady tabletop scenes: sample, check, render.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    s = sub.add_parser("sample", help="sample steady scenes for a symbol task")
    s.add_argument("--task", default="on", choices=sorted(TASKS), help="default: on")
    s.add_argument("-n", type=whole_number(1), default=100, help="number of scenes (default 100)")
    s.add_argument("--seed", type=_positive_int, default=0, help="random seed (default 0)")
    s.add_argument("-o", "--output", default="-", help="output JSON-lines file, '-' = stdout")
    s.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    s.add_argument(
        "--workers",
        type=whole_number(1),
        default=1,
        help="processes to sample with (the output is the same for any number)",
    )
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.add_argument(
        "--objects",
        metavar="FILE[:INDEX]",
        default=None,
        help="re-arrange exactly the objects of scene INDEX (default 0) of FILE",
    )
    c = sub.add_parser("check", help="check the scenes of a file: penetration, steadiness, query")
    c.add_argument("file")
    c.add_argument("--physics", action="store_true", help="also settle each scene in MuJoCo")
    c.add_argument("--json", action="store_true", help="one JSON record per line")
    r = sub.add_parser("render", help="draw one scene of a file to a PNG")
    r.add_argument("file")
    r.add_argument("--index", type=_positive_int, default=0, help="0-based scene index")
    r.add_argument("-o", "--output", required=True, help="PNG file")
    r.add_argument("--overwrite", action="store_true", help="replace an existing PNG file")
    r.add_argument("--elev", type=float, default=25.0)
    r.add_argument("--azim", type=float, default=-60.0)
    return p


def _sample_one(args: tuple[str, int, int, Scene | None]) -> str:
    from scenegen.io import dumps_scene
    from scenegen.samplers import sample_scene, scene_rng

    task, seed, i, base = args
    objects = base.objects if base is not None else None
    table = base.table if base is not None else None
    return dumps_scene(sample_scene(task, scene_rng(seed, task, i), table, objects))


def _base_scene(spec: str) -> Scene:
    path, _, idx = spec.rpartition(":") if ":" in spec else (spec, "", "0")
    try:
        index = int(idx)
    except ValueError:
        raise SceneFormatError(f"--objects: scene index must be a number, got {idx!r}") from None
    for i, scene in enumerate(iter_scenes(path)):
        if i == index:
            return scene
    raise SceneFormatError(f"--objects: {path} has no scene with index {index}")


def _sample_lines(
    task: str, n: int, seed: int, workers: int, base: Scene | None = None
) -> Iterator[str]:
    jobs = [(task, seed, i, base) for i in range(n)]
    if workers <= 1:
        yield from map(_sample_one, jobs)
        return
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        yield from pool.imap(_sample_one, jobs, chunksize=16)


def _cmd_sample(a: argparse.Namespace) -> int:
    from tqdm import tqdm

    show = not a.quiet and a.n >= 200
    base = _base_scene(a.objects) if a.objects else None
    if base is not None:  # fail early, with the sampler's reason, before writing anything
        from scenegen.samplers import sample_scene, scene_rng

        sample_scene(a.task, scene_rng(a.seed, a.task, 0), base.table, base.objects)
    with SceneWriter(a.output, overwrite=a.overwrite) as w:
        lines = _sample_lines(a.task, a.n, a.seed, a.workers, base)
        try:
            for line in tqdm(lines, total=a.n, disable=not show, unit="scene", file=sys.stderr):
                w.write_line(line)
        except KeyboardInterrupt:
            w.close(complete=False)
            kept = f", kept in {w.partial}" if w.partial else ""
            print(f"scenegen: interrupted; {w.count} of {a.n} done{kept}", file=sys.stderr)
            return 130
    if a.output != "-":
        print(f"wrote {a.n} {a.task} scenes to {a.output}", file=sys.stderr)
    return 0


def check_scene(scene: Scene, physics: bool = False) -> dict[str, object]:
    """Everything ``scenegen check`` reports about one scene, as a JSON-able dict."""
    from scenegen.collision import penetrations
    from scenegen.oracles import OracleError, holds
    from scenegen.stability import check_steady

    rep = check_steady(scene)
    out: dict[str, object] = {
        "penetrations": [str(p) for p in penetrations(scene)],
        "steady": rep.steady,
        "issues": [str(i) for i in rep.issues],
    }
    if scene.query is not None:
        try:
            out["query"] = scene.query.atom()
            out["holds"] = holds(scene.query.symbol, scene, *scene.query.args)
        except OracleError as e:
            out["holds"] = None
            out["oracle_error"] = str(e)
    if physics:
        from scenegen.physics import settle

        s = settle(scene)
        out["physics_steady"] = s.steady()
        out["moved"] = s.moved()
        out["max_translation_mm"] = round(1000 * s.max_translation, 3)
        out["max_rotation_deg"] = round(math.degrees(float(s.max_rotation)), 3)
        out["initial_penetration_mm"] = round(1000 * s.initial_penetration, 3)
        out["motions"] = {
            m.name: {
                "translation_mm": round(1000 * m.translation, 3),
                "rotation_deg": round(math.degrees(m.rotation), 3),
            }
            for m in s.motions
        }
    return out


def _cmd_check(a: argparse.Namespace) -> int:
    bad = total = 0
    for i, scene in enumerate(iter_scenes(a.file)):
        total += 1
        r = check_scene(scene, a.physics)
        ok = r["steady"] and not r["penetrations"] and r.get("physics_steady", True)
        ok = ok and "oracle_error" not in r
        bad += not ok
        if a.json:
            print(json.dumps({"line": i + 1, **r}))
            continue
        parts = [f"line {i + 1}:", "steady" if r["steady"] else "NOT STEADY"]
        if "query" in r:
            parts.append(f"{r['query']}={r.get('holds')}")
        if a.physics:
            parts.append(
                f"physics={'steady' if r['physics_steady'] else 'MOVED ' + ','.join(r['moved'])}"
                f" (max {r['max_translation_mm']} mm, {r['max_rotation_deg']} deg)"
            )
        print(" ".join(parts))
        for msg in [*r["issues"], *([r["oracle_error"]] if "oracle_error" in r else [])]:
            print(f"    {msg}")
    print(f"{total} scenes, {total - bad} ok, {bad} with problems", file=sys.stderr)
    return 1 if bad else 0


def _cmd_render(a: argparse.Namespace) -> int:
    from scenegen.render import render_scene

    out = Path(a.output)
    prepare_output(out, a.overwrite)
    count = 0
    for i, scene in enumerate(iter_scenes(a.file)):
        count += 1
        if i == a.index:
            hl = scene.query.args if scene.query else ()
            tmp = out.with_name(f".{out.name}.{os.getpid()}.png")
            try:
                render_scene(scene, tmp, elev=a.elev, azim=a.azim, highlight=hl)
                os.replace(tmp, out)
            finally:
                tmp.unlink(missing_ok=True)
            print(f"wrote {a.output}", file=sys.stderr)
            return 0
    print(
        f"scenegen: error: --index {a.index}: {a.file} has only {count} scenes",
        file=sys.stderr,
    )
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``scenegen`` command line; returns the exit status."""
    a = _parser().parse_args(argv)
    try:
        return {"sample": _cmd_sample, "check": _cmd_check, "render": _cmd_render}[a.command](a)
    except ScenegenError as e:  # a malformed scene file, no steady scene within the budget
        print(f"scenegen: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0
    except FileNotFoundError as e:
        print(f"scenegen: error: no such file: {e.filename}", file=sys.stderr)
        return 2
    except OSError as e:  # an output that is a folder, read-only, or under a file
        print(f"scenegen: error: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return 2
    except (ValueError, ImportError) as e:  # a sampler that cannot use the given objects
        print(f"scenegen: error: {e}", file=sys.stderr)
        return 2
    except (OverflowError, RecursionError) as e:  # numbers or nesting beyond what is checked
        print(f"scenegen: error: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("scenegen: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
