"""The ``torchsym`` command.

::

    torchsym learn on [--strategy global|local|random] [--queries 20] [--seed 0]
                      [-o on.learned.pt] [--force] [--workers 1] [--robot]
                      # also on.learned.queries.jsonl, on.learned.png
                      [--teacher-noise P] [--label-noise EPS|learn]   # a teacher who errs
    torchsym experiment [--symbols upright,on,close] [--runs 1000] [--queries 20] -o DIR
                        [--overwrite]
    torchsym state scenes.jsonl [--index I] [--symbols on,close]   # the oracles' symbolic state
    torchsym calibrate close [-n 400] [--seed 777]   # a symbol's kernel hyperparameters
    torchsym teach on [--teacher web|terminal] [--queries 20] [--session FILE] [--resume]
    torchsym cleanup [--groundings active,random,oracle] [--queries 10,20] [--runs 30] -o DIR
    torchsym --version
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable, Sequence
from typing import IO, TYPE_CHECKING

from scenegen.cli import OneLineParser, whole_number
from torchsym import threads
from torchsym.threads import COMMAND_THREADS, torch_threads

if TYPE_CHECKING:
    from tqdm import tqdm

    from torchsym.active import Query, Teacher
    from torchsym.symbols import Symbol

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    from torchsym import __version__
    from torchsym.acquisition import STRATEGIES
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
        "--workers",
        type=_count,
        default=1,
        help="processes that sample each symbol's situations (experiment 1; worth it where "
        "cores are idle); any number samples the same ones",
    )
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
    from tqdm import tqdm

    from torchsym.acquisition import STRATEGIES
    from torchsym.active.robot import ROBOT_CANDIDATES
    from torchsym.experiments import run_experiment, run_robot_experiment
    from torchsym.symbols.registry import oracle_symbols

    names = a.symbols or "upright,on,close"
    symbols = _names(names, oracle_symbols(), "--symbols")
    strategies = _names(a.strategies, list(STRATEGIES), "--strategies")
    if symbols is None or strategies is None:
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
            out = run_robot_experiment(
                a.output,
                symbols,
                strategies,
                a.runs or 3,
                a.queries,
                a.test,
                a.candidates or ROBOT_CANDIDATES,
                a.seed,
                progress=progress,
                keep_faces=a.keep_faces,
                overwrite=a.overwrite,
            )
            files = ("builds.csv", "built.jsonl", "curves.csv", "fig3.png", "config.json")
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
                a.workers,
                overwrite=a.overwrite,
            )
            files = ("curves.csv", "fig2.png", "config.json")
    except KeyboardInterrupt:
        done, total = (bars[0].n, bars[0].total) if bars else (0, "?")
        print(f"\ninterrupted; {done} of {total} queries done, kept in {a.output}", file=sys.stderr)
        return 130
    finally:
        for bar in bars:
            bar.close()
    print(f"wrote {', '.join(str(out / f) for f in files)}", file=sys.stderr)
    return 0


def _cmd_calibrate(a: argparse.Namespace) -> int:
    import dataclasses

    from torchsym.symbols.calibration import calibrate

    hp = calibrate(a.symbol, a.n, a.seed, a.iterations)
    print(json.dumps({a.symbol: dataclasses.asdict(hp)}))
    return 0


_NAMES = "b box, s ball, c cylinder, t tray, numbered within their scene (b1, b2: its boxes)"


def _cmd_learn(a: argparse.Namespace) -> int:
    """``torchsym learn SYMBOL``: the simulated teacher answers; the outputs beside the symbol."""
    import time

    from torchsym.active import (
        Learner,
        NoisyTeacher,
        OracleTeacher,
        SituationBank,
        classification_rate,
        first_positive,
        learning_setup,
    )

    t0 = time.perf_counter()
    paths = _learn_outputs(a.output or f"{a.symbol}.learned.pt")  # never teach's SYMBOL.pt
    taken = [p for p in paths if os.path.exists(p)]
    if taken and not a.force:
        print(f"torchsym learn: error: {taken[0]} exists (--force replaces it)", file=sys.stderr)
        return 2
    folder = os.path.dirname(os.path.abspath(paths[0]))
    if not os.path.isdir(folder) or not os.access(folder, os.W_OK):
        print(f"torchsym learn: error: -o {paths[0]}: cannot write in {folder}", file=sys.stderr)
        return 2
    pool = 0 if a.robot else a.pool  # the robot builds its queries: no bank to sample
    bank_and = f"{pool} for the bank and " if pool else ""
    on = f"{a.workers} processes" if a.workers > 1 else "one process"
    _stage(f"sampling {a.symbol} situations: {bank_and}{a.test} for the test set ({on})")
    noise = a.teacher_noise if a.label_noise is None else a.label_noise  # the model's eps
    with _SamplingBars() as bars:
        setup = learning_setup(
            a.symbol, pool, a.test, a.strategy, a.reference, a.seed, workers=a.workers,
            progress=bars.update, label_noise=noise,
        )  # fmt: skip
    symbol, X_test, y_test = setup.symbol, setup.X_test, setup.y_test
    teacher: Teacher = OracleTeacher(a.symbol)
    if a.teacher_noise:  # its own generator, seeded: the same flips for the same answers
        teacher = NoisyTeacher(teacher, a.teacher_noise, seed=a.seed)
    rate_of = f"test rate: share of the {a.test} test situations it classifies right"
    log = _QueryLog(
        a,
        paths,
        symbol,
        lambda: float(classification_rate(symbol.classifier, X_test, y_test)),  # type: ignore[arg-type]
        getattr(teacher, "flipped", None),
    )
    with log:
        if a.robot:
            print(f"legend: {_NAMES}; each question is about the scene the robot built; {rate_of}")
            _learn_with_robot(a, symbol, teacher, log)
        else:
            bank = SituationBank(symbol.features(setup.pool), setup.pool, candidates=a.candidates)
            learner = Learner(symbol, a.strategy, bank, seed=a.seed, reference=setup.reference)
            print(
                f"legend: {_NAMES}; scene N: situation N of the {pool} in the bank (0-based); "
                f"belief: the learner's P(yes) before the answer; {rate_of}"
            )
            _stage(
                "fitting the classifier to a first example (the bank in a seeded order until a yes)"
            )
            first = first_positive(learner, teacher)
            index = int(first.index)
            head = f"{_atom(a.symbol, first.situation)} in scene {index} (initial example)"
            log.record(first, head, scene=index)
            for _ in range(a.queries):
                rec = learner.step(teacher)
                log.record(
                    rec,
                    f"{_atom(a.symbol, rec.situation)} in scene {int(rec.index)}",
                    f"  belief {float(rec.proposal.belief):.2f}",
                    scene=int(rec.index),
                )
    eps = symbol.classifier.label_noise if noise == "learn" else None
    learned = "" if eps is None else f", learned label noise {float(eps):.3f}"
    print(
        f"saved {', '.join(paths)}; final test rate {log.rates[-1]:.3f}{learned} "
        f"({time.perf_counter() - t0:.1f} s)",
        file=sys.stderr,
    )
    return 0


def _learn_outputs(out: str) -> tuple[str, str, str]:
    """The symbol, its queried scenes and its rate curve: ``on.pt``, ``on.queries.jsonl``, ...

    ``-o x`` without ``.pt`` gives ``x``, ``x.queries.jsonl`` and ``x.png``.
    """
    stem = out[: -len(".pt")] if out.endswith(".pt") else out
    return out, f"{stem}.queries.jsonl", f"{stem}.png"


def _stage(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


class _SamplingBars:
    """A tqdm bar on stderr per stage of :func:`~torchsym.active.learning_setup`'s sampling."""

    def __init__(self) -> None:
        self._bar: tqdm | None = None

    def update(self, stage: str, done: int, total: int) -> None:
        from tqdm import tqdm

        if done == 0:
            self.close()
            what = "the bank" if stage == "bank" else "the test set"
            self._bar = tqdm(total=total, desc=f"sampling {what}", unit="scene", file=sys.stderr)
        elif self._bar is not None:
            self._bar.update(done - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> _SamplingBars:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _QueryLog:
    """The queries of ``torchsym learn``, each written as it arrives.

    A line on stdout, a JSON line in ``SYMBOL.queries.jsonl`` (the scene in scenegen's format,
    the question under ``"asked"``), the symbol saved; the rate curve (PNG) when the run ends,
    however it ends. With a noisy teacher (``flipped``: its record) each answer says whether
    it was flipped.
    """

    def __init__(
        self, a: argparse.Namespace, paths: tuple[str, str, str], symbol: Symbol,
        rate: Callable[[], float], flipped: list[bool] | None = None,
    ) -> None:  # fmt: skip
        self.a, self.paths, self.symbol, self.rate = a, paths, symbol, rate
        self.flipped = flipped
        self.rates: list[float] = []
        self.labels: list[bool] = []
        self._file: IO[str] | None = None

    def __enter__(self) -> _QueryLog:
        folder = os.path.dirname(self.paths[1])
        if folder:
            os.makedirs(folder, exist_ok=True)
        self._file = open(self.paths[1], "w", encoding="utf-8")
        return self

    def record(self, rec: Query, head: str, tail: str = "", **asked: object) -> None:
        """Print, write and save query ``len(self.rates)`` (0: the initial example)."""
        q, label, rate = len(self.rates), bool(rec.label), self.rate()
        self.rates.append(rate)
        self.labels.append(label)
        if self.flipped:  # the teacher's last answer is this one
            asked["flipped"] = self.flipped[-1]
            tail += " (flipped)" if self.flipped[-1] else ""
        answer = f" -> {'yes' if label else 'no '}{tail}" if q else ""
        print(f"query {q:2d}/{self.a.queries}: {head}{answer}  test rate {rate:.3f}", flush=True)
        situation = rec.situation
        if situation is None or self._file is None:
            from torchsym.errors import ProtocolError

            raise ProtocolError("_QueryLog.record: a query without a situation, or outside `with`")
        d = situation.scene.to_dict()
        d["query"] = {"symbol": self.a.symbol, "args": list(situation.args)}
        belief = float(rec.proposal.belief)
        d["asked"] = {
            "number": q,
            "atom": _atom(self.a.symbol, situation),
            "label": label,
            "belief": None if math.isnan(belief) else round(belief, 6),  # NaN: before any fit
            "test_rate": rate,
            **asked,
        }
        self._file.write(json.dumps(d, separators=(", ", ": "), allow_nan=False) + "\n")
        self._file.flush()
        self.symbol.save(self.paths[0])  # after every answer: an interrupted run keeps it all

    def __exit__(self, *exc: object) -> None:
        if self._file is not None:
            self._file.close()
        if self.rates:
            a = self.a
            from torchsym.experiments.plots import plot_learn_curve

            title = f"{a.symbol}, {a.strategy}, seed {a.seed}"
            plot_learn_curve(self.paths[2], title, self.rates, self.labels)


def _learn_with_robot(
    a: argparse.Namespace, symbol: Symbol, teacher: Teacher, log: _QueryLog
) -> None:
    """``torchsym learn SYMBOL --robot``: the robot builds each query (experiment 2)."""
    from torchsym.active import Learner, RobotSource, first_positive
    from torchsym.active.robot import ROBOT_CANDIDATES

    source = RobotSource(
        a.symbol,
        symbol.features,
        candidates=min(a.candidates, ROBOT_CANDIDATES),
        seed=a.seed,
        keep_faces=a.keep_faces,
    )
    learner = Learner(symbol, a.strategy, source, seed=a.seed)
    _stage("fitting the classifier to a first example (the robot's start scenes until a yes)")
    first = first_positive(learner, teacher)
    log.record(first, f"{source.scene.query.atom()} (initial example, on the table)")  # type: ignore[union-attr]
    for q in range(1, a.queries + 1):
        _stage(f"query {q}: choosing and building")
        rec = learner.step(teacher)
        b = rec.build
        if b is None:
            log.record(rec, _atom(a.symbol, rec.situation))
            continue
        extra = f", {b.regrasps} regrasps" if b.regrasps else ""
        extra += f", {b.left_out} candidates left out" if b.left_out else ""
        log.record(
            rec,
            f"{_atom(a.symbol, b.planned)} built in {b.operations} operations "
            f"({b.failed_operations} failed{extra}, {b.seconds:.1f} s), "
            f"feature error {b.feature_error:.3f}"
            + (f"; first failure: {_clip(b.failures[0], 100)}" if b.failures else ""),
            operations=b.operations,
            failed_operations=b.failed_operations,
            feature_error=b.feature_error,
            regrasps=b.regrasps,
            left_out=b.left_out,
            failures=list(b.failures),
        )


def _clip(text: str, n: int) -> str:
    """``text`` cut to ``n`` characters, ``...`` marking a cut."""
    return text if len(text) <= n else text[: n - 3] + "..."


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


def _atom(symbol: str, situation: object) -> str:
    return f"{symbol}({','.join(situation.args)})"  # type: ignore[attr-defined]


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
    """``torchsym cleanup``: experiment 3 (``torchsym.experiments.cleanup``)."""
    from tqdm import tqdm

    from torchsym.experiments.cleanup import GROUNDING_STRATEGY, GROUNDINGS, run_cleanup_experiment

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
    learned = len({g for g in groundings if g in GROUNDING_STRATEGY}) * len(set(queries))
    per_run = learned + ("oracle" in groundings)
    bars: list[tqdm] = []  # made at the first action, after the arguments are checked

    def progress(g: str, q: int, r: int, t: int) -> None:
        if not bars:
            bars.append(tqdm(total=a.runs * per_run * a.actions, unit="action", file=sys.stderr))
        bars[0].set_description(f"run {r} {g}{f'/{q}' if q else ''}")
        bars[0].update(1)

    try:
        out = run_cleanup_experiment(
            a.output,
            groundings,
            queries,
            a.runs,
            a.actions,
            a.seed,
            transitions=a.transitions,
            episode=a.episode,
            pool=a.pool,
            candidates=a.candidates,
            discount=a.discount,
            horizon=a.horizon,
            samples=a.samples,
            progress=progress,
            overwrite=a.overwrite,
        )
    finally:
        for bar in bars:
            bar.close()
    files = ("rewards.csv", "fig5.png", "runs.csv", "settings.csv", "config.json", "rules/")
    print(f"wrote {', '.join(str(out / f) for f in files)}", file=sys.stderr)
    return 0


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
