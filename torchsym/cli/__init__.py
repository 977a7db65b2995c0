"""The ``torchsym`` command.

::

    torchsym learn on [--strategy global|local|random] [--queries 20] [--seed 0]
                      [-o on.learned.pt] [--force] [--workers 1] [--robot]
                      # also on.learned.queries.jsonl, on.learned.png
                      [--teacher-noise P] [--label-noise EPS|learn]   # a teacher who errs
                      [--stop-when-gain-below G]   # stop when no question is worth asking
                      [--questions-per-build Q|all]   # several questions per chosen scene
    torchsym experiment [--symbols upright,on,close] [--runs 1000] [--queries 20] -o DIR
                        [--overwrite | --resume] [--block-runs N]
                        [--executor local [--workers N] | --executor ray [--address auto]]
    torchsym state scenes.jsonl [--index I] [--symbols on,close]   # the oracles' symbolic state
    torchsym calibrate close [-n 400] [--seed 777]   # a symbol's kernel hyperparameters
    torchsym teach on [--teacher web|terminal] [--queries 20] [--session FILE] [--resume]
    torchsym cleanup [--groundings active,random,oracle] [--queries 10,20] [--runs 30] -o DIR
                     [--overwrite | --resume] [--executor local|ray] [--workers N]
    torchsym --version
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence

from scenegen.cli import OneLineParser, whole_number
from torchsym import threads
from torchsym.threads import COMMAND_THREADS, torch_threads

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    from torchsym import __version__
    from torchsym.acquisition import STRATEGIES
    from torchsym.cli.experiments import add_executor_options
    from torchsym.cli.learn import questions_per_build
    from torchsym.seeds import CALIBRATION_SEED
    from torchsym.symbols.registry import SYMBOLS

    symbols = sorted(SYMBOLS)

    p = OneLineParser(
        prog="torchsym", description="Active learning of grounded relational symbols."
    )
    p.add_argument("--version", action="version", version=f"torchsym {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    s = sub.add_parser("state", help="print the symbolic state of scenes, by the oracles")
    s.add_argument("file", help="a scene file (JSON lines), '-' for standard input")
    s.add_argument("--index", type=int, default=None, help="only this 0-based scene")
    s.add_argument("--symbols", default=None, help="comma-separated (default: all)")
    s.add_argument("--json", action="store_true", help="one JSON list of atoms per line")
    lp = sub.add_parser("learn", help="learn a symbol with the simulated teacher (the main job)")
    lp.add_argument("symbol", choices=symbols)
    lp.add_argument("--strategy", choices=sorted(STRATEGIES), default="global")
    lp.add_argument("--queries", type=_count, default=20, help="queries after the first example")
    lp.add_argument("--seed", type=int, default=0)
    lp.add_argument("--pool", type=_count, default=2000, help="situations in the bank")
    lp.add_argument("--candidates", type=_count, default=200, help="fresh candidates per query")
    lp.add_argument("--reference", type=_count, default=200, help="reference situations (global)")
    lp.add_argument("--test", type=_count, default=5000, help="test situations for the rate")
    lp.add_argument(
        "-o",
        "--output",
        default=None,
        help="where to save the symbol (SYMBOL.learned.pt); the queried scenes go beside it "
        "(SYMBOL.learned.queries.jsonl) and the rate curve (SYMBOL.learned.png)",
    )
    lp.add_argument("--force", action="store_true", help="replace outputs that exist")
    lp.add_argument(
        "--workers",
        type=_count,
        default=1,
        help="processes that sample the situations (each one starts by importing torch, about "
        "2 s; worth it where cores are idle); any number samples the same ones",
    )
    lp.add_argument(
        "--robot", action="store_true", help="the robot builds each query (experiment 2)"
    )
    lp.add_argument(
        "--keep-faces",
        action="store_true",
        help="with --robot: only re-arrangements that keep each object on its face",
    )
    lp.add_argument(
        "--teacher-noise", type=_noise_option(False), default=0.0, metavar="P",
        help="the simulated teacher flips each answer with probability P (seeded by --seed)",
    )  # fmt: skip
    lp.add_argument(
        "--label-noise", type=_noise_option(True), default=None, metavar="EPS|learn",
        help="the flip rate the model assumes, or learn to estimate it (default: P)",
    )  # fmt: skip
    lp.add_argument(
        "--stop-when-gain-below", type=_gain, default=None, metavar="G",
        help="stop once the best next question would gain less than G; prints the learner's "
        "estimate of its own test rate after each answer",
    )  # fmt: skip
    lp.add_argument(
        "--questions-per-build", type=questions_per_build, default=1, metavar="Q",
        help="ask up to Q questions (an integer or 'all') about each chosen scene, the set "
        "chosen by its joint gain (global only); each query is then a build",
    )  # fmt: skip
    _add_threads(lp)
    ep = sub.add_parser("experiment", help="the paper's experiment 1: curves.csv and fig2.png")
    ep.add_argument(
        "--symbols",
        default=None,
        help="comma-separated: default upright,on,close",
    )
    ep.add_argument("--strategies", default=",".join(STRATEGIES), help="comma-separated")
    ep.add_argument("--runs", type=_count, default=None, help="default 1000 (3 with --robot)")
    ep.add_argument("--queries", type=_count, default=20)
    ep.add_argument("--test", type=_count, default=5000, help="test situations per symbol")
    ep.add_argument("--bank", type=_count, default=5000, help="candidate bank per symbol")
    ep.add_argument(
        "--candidates", type=_count, default=None, help="per query: default 100 (30 with --robot)"
    )
    ep.add_argument("--robot", action="store_true", help="experiment 2: the robot builds queries")
    ep.add_argument(
        "--keep-faces",
        action="store_true",
        help="with --robot: only re-arrangements that keep each object on its face",
    )
    ep.add_argument("--references", type=_count, default=100, help="references (global)")
    ep.add_argument("--seed", type=int, default=0)
    ep.add_argument("-o", "--output", required=True, help="output folder")
    ep.add_argument("--overwrite", action="store_true", help="replace an earlier run there")
    ep.add_argument(
        "--block-runs",
        type=_count,
        default=None,
        metavar="N",
        help="experiment 1: runs per unit, one batched learner each (default: all runs; "
        "the numbers depend on it, not on the executor)",
    )
    add_executor_options(ep, "units")
    _add_threads(ep)
    cp = sub.add_parser("calibrate", help="a symbol's kernel hyperparameters, by type-II ML")
    cp.add_argument("symbol", choices=symbols)
    cp.add_argument("-n", type=whole_number(2), default=400, help="calibration set size")
    cp.add_argument("--seed", type=int, default=CALIBRATION_SEED)
    cp.add_argument("--iterations", type=_count, default=300, help="Adam steps")
    tp = sub.add_parser("teach", help="teach a symbol yourself: answer the robot's questions")
    tp.add_argument("symbol", choices=symbols)
    tp.add_argument("--teacher", choices=["web", "terminal"], default="web")
    tp.add_argument("--strategy", choices=sorted(STRATEGIES), default="global")
    tp.add_argument("--queries", type=_count, default=20, help="labels after the first example")
    tp.add_argument("--session", default=None, help="session file (default SYMBOL-session.jsonl)")
    tp.add_argument("--resume", action="store_true", help="continue the session file")
    tp.add_argument("--port", type=whole_number(0), default=8765, help="web page port (0: any)")
    tp.add_argument("--host", default="127.0.0.1", help="address to bind (default: this machine)")
    tp.add_argument(
        "--demo",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="the oracle picks the first example and scores a test set (default: on)",
    )
    tp.add_argument("--robot", action="store_true", help="the robot builds each query")
    tp.add_argument("--seed", type=int, default=0)
    tp.add_argument("--pool", type=_count, default=500, help="situations in the bank")
    tp.add_argument("--candidates", type=_count, default=100, help="fresh candidates per query")
    tp.add_argument("--reference", type=_count, default=100, help="reference situations (global)")
    tp.add_argument("--test", type=_count, default=1000, help="test situations (demo mode)")
    tp.add_argument("-o", "--output", default=None, help="where to save the symbol (SYMBOL.pt)")
    _add_threads(tp)
    kp = sub.add_parser("cleanup", help="the paper's experiment 3: rewards.csv and fig5.png")
    kp.add_argument("--groundings", default="active,random,oracle", help="comma-separated")
    kp.add_argument("--queries", default="10,20", help="comma-separated query counts")
    kp.add_argument("--runs", type=_count, default=30)
    kp.add_argument("--actions", type=_count, default=15, help="planned actions per run")
    kp.add_argument("--seed", type=int, default=0)
    kp.add_argument("--transitions", type=_count, default=300, help="explored per run")
    kp.add_argument("--episode", type=_count, default=20, help="actions per exploration table")
    kp.add_argument("--pool", type=_count, default=1000, help="inside situations in the bank")
    kp.add_argument("--candidates", type=_count, default=200, help="fresh candidates per query")
    kp.add_argument("--horizon", type=_count, default=4, help="PRADA's horizon")
    kp.add_argument("--samples", type=_count, default=3000, help="PRADA's sampled sequences")
    kp.add_argument("--discount", type=float, default=0.95, help="of reward and planner")
    kp.add_argument("-o", "--output", required=True, help="output folder")
    kp.add_argument("--overwrite", action="store_true", help="replace an earlier run there")
    add_executor_options(kp, "runs")
    _add_threads(kp)
    return p


def _default_threads(a: argparse.Namespace) -> int | None:
    """A command's threads without ``--threads`` (``None``: a command that has no such option)."""
    if not hasattr(a, "threads"):
        return None
    if a.command == "experiment" and not a.robot:
        return threads.idle_cores()
    return COMMAND_THREADS


def _add_threads(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--threads",
        type=_count,
        default=None,
        help=f"torch threads for this command (default {COMMAND_THREADS}; for experiment 1 one "
        "per idle core: more pays only on idle cores with big batched tensors; see "
        "docs/performance.md)",
    )


_count = whole_number(1)


def _gain(text: str) -> float:
    """An argparse type: an information gain in nats, finite and not negative."""
    try:
        g = float(text)
    except ValueError:
        g = math.nan
    if not 0.0 <= g < math.inf:
        raise argparse.ArgumentTypeError(f"must be a gain in nats >= 0, got {text!r}")
    return g


def _noise_option(learn: bool) -> Callable[[str], float | str]:
    """An argparse type: a flip rate in ``[0, 0.5)`` (or ``learn``), with a one-line error."""

    def parse(text: str) -> float | str:
        from torchsym.models.noise import LEARN, check_label_noise

        if learn or text != LEARN:
            try:
                return check_label_noise(text)
            except ValueError:
                pass
        also = " or 'learn'" if learn else ""
        raise argparse.ArgumentTypeError(f"must be a flip rate in [0, 0.5){also}, got {text!r}")

    return parse


def _cmd_experiment(a: argparse.Namespace) -> int:
    """``torchsym experiment``: experiment 1, or 2 with ``--robot`` (in ``cli.experiments``)."""
    from torchsym.acquisition import STRATEGIES
    from torchsym.cli.experiments import run_experiment
    from torchsym.symbols.registry import oracle_symbols

    symbols = _names(a.symbols or "upright,on,close", oracle_symbols(), "--symbols")
    strategies = _names(a.strategies, list(STRATEGIES), "--strategies")
    if symbols is None or strategies is None:
        return 2
    return run_experiment(a, symbols, strategies)


def _cmd_calibrate(a: argparse.Namespace) -> int:
    import dataclasses

    from torchsym.symbols.calibration import calibrate

    hp = calibrate(a.symbol, a.n, a.seed, a.iterations)
    print(json.dumps({a.symbol: dataclasses.asdict(hp)}))
    return 0


def _cmd_learn(a: argparse.Namespace) -> int:
    """``torchsym learn SYMBOL`` (:mod:`torchsym.cli.learn`, imported when it runs)."""
    from torchsym.cli.learn import run_learn

    return run_learn(a)


def _names(
    text: str, known: Sequence[str], flag: str, problem: str = "unknown"
) -> list[str] | None:
    """The comma-separated names of an option, or ``None`` after a one-line error."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    bad = [n for n in names if n not in known]
    if bad or not names:
        print(
            f"torchsym: error: {flag}: {problem} {bad or names}; known: {', '.join(known)}",
            file=sys.stderr,
        )
        return None
    return names


def _cmd_teach(a: argparse.Namespace) -> int:
    """``torchsym teach SYMBOL``: a person answers the learner's questions (issue 6)."""
    from torchsym.teach.session import TeachingConfig, open_session

    if a.port > 65535:
        raise ValueError(f"--port: must be at most 65535, got {a.port}")
    config = TeachingConfig(
        symbol=a.symbol, strategy=a.strategy, queries=a.queries, seed=a.seed, pool=a.pool,
        candidates=a.candidates, reference=a.reference, test=a.test, demo=a.demo, robot=a.robot,
    )  # fmt: skip
    path = a.session or f"{a.symbol}-session.jsonl"
    config, previous = open_session(path, config, a.resume)
    out = a.output or f"{a.symbol}.pt"
    if a.teacher == "terminal":
        from torchsym.teach.terminal import run_terminal

        return run_terminal(config, path, previous, out)
    from torchsym.teach.web import serve

    return serve(
        config, path, previous, out, a.host, a.port, lambda m: print(m, file=sys.stderr, flush=True)
    )


def _cmd_state(a: argparse.Namespace) -> int:
    from scenegen.io import iter_scenes
    from torchsym.symbols import oracle_symbols, symbolic_state

    symbols = None
    if a.symbols:
        symbols = _names(a.symbols, oracle_symbols(), "--symbols", "no oracle for")
        if symbols is None:
            return 2
    found = False
    for i, scene in enumerate(iter_scenes(a.file)):
        if a.index is not None and i != a.index:
            continue
        found = True
        atoms = sorted(symbolic_state(scene, symbols))
        print(json.dumps(atoms) if a.json else f"{i}: {' '.join(atoms)}")
    if a.index is not None and not found:
        print(f"torchsym: error: --index {a.index}: no such scene in {a.file}", file=sys.stderr)
        return 2
    return 0


def _cmd_cleanup(a: argparse.Namespace) -> int:
    """``torchsym cleanup``: experiment 3 (``torchsym.cli.experiments``)."""
    from torchsym.cli.experiments import run_cleanup
    from torchsym.experiments.cleanup import GROUNDINGS

    groundings = _names(a.groundings, list(GROUNDINGS), "--groundings")
    if groundings is None:
        return 2
    try:
        queries = [int(q) for q in a.queries.split(",") if q.strip()]
    except ValueError:
        queries = []
    if not queries or min(queries) < 1:
        print(
            f"torchsym: error: --queries: expected whole numbers >= 1 like 10,20, got "
            f"{a.queries!r}",
            file=sys.stderr,
        )
        return 2
    return run_cleanup(a, groundings, queries)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``torchsym`` command line; returns the exit status."""
    from scenegen.errors import SceneFormatError
    from torchsym.errors import TorchsymError

    args = sys.argv[1:] if argv is None else list(argv)
    if args[:1] == ["learn"] and not {"-h", "--help"} & set(args):
        # the first line within the first second: loading torch and the models takes seconds
        print("torchsym learn: loading torch and the models ...", file=sys.stderr, flush=True)
    a = _parser().parse_args(args)
    try:
        n = getattr(a, "threads", None) or _default_threads(a)
        with torch_threads(n):
            return _COMMANDS[a.command](a)
    except SceneFormatError as e:
        print(f"torchsym: error: {e}", file=sys.stderr)
        return 2
    except FileNotFoundError as e:
        print(f"torchsym: error: no such file: {e.filename}", file=sys.stderr)
        return 2
    except (TorchsymError, ValueError, KeyError, OSError, OverflowError, RecursionError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"torchsym {a.command}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\ntorchsym {a.command}: interrupted", file=sys.stderr)
        return 130


_COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "state": _cmd_state,
    "learn": _cmd_learn,
    "experiment": _cmd_experiment,
    "calibrate": _cmd_calibrate,
    "teach": _cmd_teach,
    "cleanup": _cmd_cleanup,
}


if __name__ == "__main__":
    sys.exit(main())
