"""The ``torchsym`` command.

::

    torchsym learn on [--strategy global|local|random] [--queries 20] [--seed 0] [-o on.pt]
    torchsym experiment [--symbols upright,on,close] [--runs 1000] [--queries 20] -o DIR
    torchsym state scenes.jsonl [--index I] [--symbols on,close]   # the oracles' symbolic state
    torchsym calibrate close [-n 400] [--seed 777]   # a symbol's kernel hyperparameters
    torchsym teach on [--teacher web|terminal] [--queries 20] [--session FILE] [--resume]
    torchsym --version
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from scenegen.cli import OneLineParser, whole_number

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    from torchsym import __version__
    from torchsym.calibration import CALIBRATION_SEED
    from torchsym.data import SYMBOL_FEATURES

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
    lp.add_argument("symbol", choices=sorted(SYMBOL_FEATURES))
    lp.add_argument("--strategy", choices=["global", "local", "random"], default="global")
    lp.add_argument("--queries", type=_count, default=20, help="queries after the first example")
    lp.add_argument("--seed", type=int, default=0)
    lp.add_argument("--pool", type=_count, default=2000, help="situations in the bank")
    lp.add_argument("--candidates", type=_count, default=200, help="fresh candidates per query")
    lp.add_argument("--reference", type=_count, default=200, help="reference situations (global)")
    lp.add_argument("--test", type=_count, default=5000, help="test situations for the rate")
    lp.add_argument("-o", "--output", default=None, help="where to save the symbol (SYMBOL.pt)")
    lp.add_argument(
        "--robot", action="store_true", help="the robot builds each query (experiment 2)"
    )
    ep = sub.add_parser("experiment", help="the paper's experiment 1: curves.csv and fig2.png")
    ep.add_argument(
        "--symbols",
        default=None,
        help="comma-separated: default upright,on,close (on,close with --robot: the hand "
        "cannot grasp the thin and large boxes that upright scenes hold)",
    )
    ep.add_argument("--strategies", default="random,local,global", help="comma-separated")
    ep.add_argument("--runs", type=_count, default=None, help="default 1000 (3 with --robot)")
    ep.add_argument("--queries", type=_count, default=20)
    ep.add_argument("--test", type=_count, default=5000, help="test situations per symbol")
    ep.add_argument("--bank", type=_count, default=5000, help="candidate bank per symbol")
    ep.add_argument(
        "--candidates", type=_count, default=None, help="per query: default 100 (30 with --robot)"
    )
    ep.add_argument("--robot", action="store_true", help="experiment 2: the robot builds queries")
    ep.add_argument("--references", type=_count, default=100, help="references (global)")
    ep.add_argument("--seed", type=int, default=0)
    ep.add_argument("-o", "--output", required=True, help="output folder")
    cp = sub.add_parser("calibrate", help="a symbol's kernel hyperparameters, by type-II ML")
    cp.add_argument("symbol", choices=sorted(SYMBOL_FEATURES))
    cp.add_argument("-n", type=whole_number(2), default=400, help="calibration set size")
    cp.add_argument("--seed", type=int, default=CALIBRATION_SEED)
    cp.add_argument("--iterations", type=_count, default=300, help="Adam steps")
    tp = sub.add_parser("teach", help="teach a symbol yourself: answer the robot's questions")
    tp.add_argument("symbol", choices=sorted(SYMBOL_FEATURES))
    tp.add_argument("--teacher", choices=["web", "terminal"], default="web")
    tp.add_argument("--strategy", choices=["global", "local", "random"], default="global")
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
    return p


_count = whole_number(1)


def _cmd_experiment(a: argparse.Namespace) -> int:
    from tqdm import tqdm

    from torchsym.data import SYMBOL_FEATURES
    from torchsym.experiments import run_experiment

    names = a.symbols or ("on,close" if a.robot else "upright,on,close")
    symbols = [s.strip() for s in names.split(",") if s.strip()]
    strategies = [s.strip() for s in a.strategies.split(",") if s.strip()]
    bad = [s for s in symbols if s not in SYMBOL_FEATURES]
    if bad or not symbols:
        print(
            f"torchsym: error: --symbols: unknown {bad or symbols}; known: "
            f"{sorted(SYMBOL_FEATURES)}",
            file=sys.stderr,
        )
        return 2
    bad = [s for s in strategies if s not in ("random", "local", "global")]
    if bad or not strategies:
        print(
            f"torchsym: error: --strategies: unknown {bad or strategies}; known: "
            "random, local, global",
            file=sys.stderr,
        )
        return 2
    bars: list[tqdm] = []  # made at the first query, after the arguments are checked

    def progress(sym: str, strat: str, q: int) -> None:
        if not bars:
            # the robot's runs go one after the other; experiment 1 batches them
            runs = (a.runs or 3) if a.robot else 1
            total = len(symbols) * len(strategies) * a.queries * runs
            bars.append(tqdm(total=total, unit="query", file=sys.stderr))
        bars[0].set_description(f"{sym}/{strat}")
        bars[0].update(1)

    try:
        if a.robot:
            from torchsym.experiments import run_robot_experiment

            out = run_robot_experiment(
                a.output,
                symbols,
                strategies,
                a.runs or 3,
                a.queries,
                a.test,
                a.candidates or 30,
                a.seed,
                progress=progress,
            )
            files = ("builds.csv", "curves.csv", "fig3.png", "config.json")
        else:
            out = run_experiment(
                a.output,
                symbols,
                strategies,
                a.runs or 1000,
                a.queries,
                a.test,
                a.bank,
                a.candidates or 100,
                a.references,
                a.seed,
                progress,
            )
            files = ("curves.csv", "fig2.png", "config.json")
    finally:
        for bar in bars:
            bar.close()
    print(f"wrote {', '.join(str(out / f) for f in files)}", file=sys.stderr)
    return 0


def _cmd_calibrate(a: argparse.Namespace) -> int:
    import dataclasses

    from torchsym.calibration import calibrate

    hp = calibrate(a.symbol, a.n, a.seed, a.iterations)
    print(json.dumps({a.symbol: dataclasses.asdict(hp)}))
    return 0


def _cmd_learn(a: argparse.Namespace) -> int:
    import time

    import torch

    from scenegen.samplers import sample_scenes
    from torchsym.calibration import symbol_classifier
    from torchsym.data import SYMBOL_FEATURES
    from torchsym.features import feature_map, situations
    from torchsym.learning import ActiveLearner, classification_rate
    from torchsym.symbols import Symbol
    from torchsym.teachers import OracleTeacher

    torch.manual_seed(a.seed)
    out = a.output or f"{a.symbol}.pt"
    fmap = feature_map(SYMBOL_FEATURES[a.symbol])
    t0 = time.perf_counter()
    print(
        f"sampling {a.pool} {a.symbol} situations for the bank and {a.test} for the test set",
        file=sys.stderr,
    )
    pool = situations(sample_scenes(a.symbol, a.pool, seed=a.seed))
    test = situations(sample_scenes(a.symbol, a.test, seed=a.seed + 1_000_003))
    teacher = OracleTeacher(a.symbol)
    X_test = fmap(test)
    y_test = torch.tensor([OracleTeacher(a.symbol).label(s) for s in test], dtype=X_test.dtype)
    symbol = Symbol(a.symbol, fmap.arity, fmap, symbol_classifier(a.symbol))
    if a.robot:
        return _learn_with_robot(a, symbol, teacher, X_test, y_test, out, t0)
    ref = None
    if a.strategy == "global":
        g = torch.Generator().manual_seed(a.seed)
        idx = torch.randperm(len(pool), generator=g)[: a.reference].tolist()
        ref = [pool[i] for i in idx]
    learner = ActiveLearner(symbol, a.strategy, pool, teacher, ref, a.candidates, seed=a.seed)
    first = learner.history[0]
    rate = float(classification_rate(learner.model, X_test, y_test))
    print(
        f"query  0/{a.queries}: {_atom(a.symbol, first.situation)} (initial example)  "
        f"test rate {rate:.3f}"
    )
    for q in range(1, a.queries + 1):
        rec = learner.step()
        rate = float(classification_rate(learner.model, X_test, y_test))
        print(
            f"query {q:2d}/{a.queries}: {_atom(a.symbol, rec.situation)} -> "
            f"{'yes' if rec.label else 'no '}  belief {rec.belief:.2f}  test rate {rate:.3f}",
            flush=True,
        )
        symbol.save(out)  # after every answer: an interrupted run keeps what it learned
    symbol.save(out)
    print(
        f"saved {out}; final test rate {rate:.3f} ({time.perf_counter() - t0:.1f} s)",
        file=sys.stderr,
    )
    return 0


def _learn_with_robot(
    a: argparse.Namespace,
    symbol: Any,
    teacher: Any,
    X_test: Any,
    y_test: Any,
    out: str,
    t0: float,
) -> int:
    """``torchsym learn SYMBOL --robot``: the robot builds each query (experiment 2)."""
    import time

    from torchsym.learning import classification_rate
    from torchsym.robot_learning import RobotLearner

    learner = RobotLearner(
        symbol, a.strategy, teacher, candidates=min(a.candidates, 30), seed=a.seed
    )
    rate = float(classification_rate(symbol.classifier, X_test, y_test))
    first = learner.scene.query
    print(
        f"query  0/{a.queries}: {first.atom()} (initial example, on the table)  "
        f"test rate {rate:.3f}"
    )
    for q in range(1, a.queries + 1):
        rec = learner.step()
        rate = float(classification_rate(symbol.classifier, X_test, y_test))
        print(
            f"query {q:2d}/{a.queries}: {_atom(a.symbol, rec.planned)} built in "
            f"{rec.operations} operations ({rec.failed_operations} failed, {rec.seconds:.1f} s), "
            f"feature error {rec.feature_error:.3f} -> {'yes' if rec.label else 'no '}  "
            f"test rate {rate:.3f}",
            flush=True,
        )
        symbol.save(out)
    print(
        f"saved {out}; final test rate {rate:.3f} ({time.perf_counter() - t0:.1f} s)",
        file=sys.stderr,
    )
    return 0


def _atom(symbol: str, situation: object) -> str:
    return f"{symbol}({','.join(situation.args)})"  # type: ignore[attr-defined]


def _cmd_teach(a: argparse.Namespace) -> int:
    """``torchsym teach SYMBOL``: a person answers the learner's questions (issue 6)."""
    from torchsym.teaching import TeachingConfig, open_session

    if a.port > 65535:
        raise ValueError(f"--port: must be at most 65535, got {a.port}")
    config = TeachingConfig(
        a.symbol, a.strategy, a.queries, a.seed, a.pool, a.candidates, a.reference, a.test,
        a.demo, a.robot,
    )  # fmt: skip
    path = a.session or f"{a.symbol}-session.jsonl"
    config, previous = open_session(path, config, a.resume)
    out = a.output or f"{a.symbol}.pt"
    if a.teacher == "terminal":
        from torchsym.terminal import run_terminal

        return run_terminal(config, path, previous, out)
    from torchsym.web import serve

    return serve(
        config, path, previous, out, a.host, a.port, lambda m: print(m, file=sys.stderr, flush=True)
    )


def _cmd_state(a: argparse.Namespace) -> int:
    from scenegen.io import iter_scenes
    from scenegen.oracles import ORACLES
    from torchsym.state import oracle_state

    symbols = None
    if a.symbols:
        symbols = [s.strip() for s in a.symbols.split(",") if s.strip()]
        unknown = [s for s in symbols if s not in ORACLES]
        if unknown:
            print(
                f"torchsym: error: --symbols: no oracle for {unknown}; known: {sorted(ORACLES)}",
                file=sys.stderr,
            )
            return 2
    found = False
    for i, scene in enumerate(iter_scenes(a.file)):
        if a.index is not None and i != a.index:
            continue
        found = True
        atoms = sorted(oracle_state(scene, symbols))
        print(json.dumps(atoms) if a.json else f"{i}: {' '.join(atoms)}")
    if a.index is not None and not found:
        print(f"torchsym: error: --index {a.index}: no such scene in {a.file}", file=sys.stderr)
        return 2
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``torchsym`` command line; returns the exit status."""
    from scenegen.scene import SceneFormatError

    a = _parser().parse_args(argv)
    try:
        return {
            "state": _cmd_state,
            "learn": _cmd_learn,
            "experiment": _cmd_experiment,
            "calibrate": _cmd_calibrate,
            "teach": _cmd_teach,
        }[a.command](a)
    except SceneFormatError as e:
        print(f"torchsym: error: {e}", file=sys.stderr)
        return 2
    except FileNotFoundError as e:
        print(f"torchsym: error: no such file: {e.filename}", file=sys.stderr)
        return 2
    except (ValueError, KeyError, OSError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"torchsym {a.command}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
