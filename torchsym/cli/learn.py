"""``torchsym learn``: the simulated teacher answers, each query printed and kept as it comes.

The command line only (:mod:`torchsym.cli` parses; this runs and prints): the learner itself
is :class:`~torchsym.active.Learner`. Outputs beside the symbol (``SYMBOL.learned.pt``): the
queried scenes (``.queries.jsonl``, a line per answer as it arrives) and the rate curve
(``.png``).

With ``questions_per_build`` (``--questions-per-build Q``, an integer ``>= 1`` or ``all``;
:func:`questions_per_build` is its argparse type) other than 1, each of the ``--queries``
rounds is a build: the scenes of :data:`QUESTION_SCENES` bank situations are the candidates
(each with 2-5 objects, the bank's own scenes), the one with the best greedy question set by
joint gain is chosen and the teacher answers up to ``Q`` questions about it, every grounding
of the symbol in the scene being a question (:class:`~torchsym.active.QuestionsPerBuild`).
Each answer is a line of ``.queries.jsonl`` with its ``build``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable
from typing import IO, TYPE_CHECKING

if TYPE_CHECKING:
    from tqdm import tqdm

    from torchsym.active import LearningSetup, Query, Teacher
    from torchsym.symbols import Symbol

__all__ = ["QUESTION_SCENES", "questions_per_build", "run_learn"]


_NAMES = "b box, s ball, c cylinder, t tray, numbered within their scene (b1, b2: its boxes)"


def run_learn(a: argparse.Namespace) -> int:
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
        elif _questions_per_build(a) != 1:
            _learn_questions_per_build(a, setup, teacher, log)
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
            stop = a.stop_when_gain_below
            for _ in range(a.queries):
                done = learner.run(teacher, 1, stop_when_gain_below=stop)  # [] when it stops
                if not done:
                    print(f"stopped: no question would gain {stop:g} nats or more", flush=True)
                    break
                rec, estimate = done[0], float(learner.estimated_rate())
                shown = "" if stop is None else f"  gain {float(rec.proposal.score):.4f}"
                shown += "" if stop is None else f"  estimated rate {estimate:.3f}"
                log.record(
                    rec,
                    f"{_atom(a.symbol, rec.situation)} in scene {int(rec.index)}",
                    f"  belief {float(rec.proposal.belief):.2f}{shown}",
                    scene=int(rec.index),
                    gain=round(float(rec.proposal.score), 6),
                    estimated_rate=round(estimate, 6),
                )
    eps = symbol.classifier.label_noise if noise == "learn" else None
    learned = "" if eps is None else f", learned label noise {float(eps):.3f}"
    print(
        f"saved {', '.join(paths)}; final test rate {log.rates[-1]:.3f}{learned} "
        f"({time.perf_counter() - t0:.1f} s)",
        file=sys.stderr,
    )
    return 0


QUESTION_SCENES = 20
"""Candidate scenes per build with ``--questions-per-build`` (each offers all its groundings)."""


def questions_per_build(text: str) -> int | str:
    """An argparse type for ``--questions-per-build``: an integer ``>= 1`` or ``all``.

    Raises:
        argparse.ArgumentTypeError: For anything else (one line).
    """
    if text == "all":
        return "all"
    try:
        q = int(text)
    except ValueError:
        q = 0
    if q < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1 or 'all', got {text!r}")
    return q


def _questions_per_build(a: argparse.Namespace) -> int | str:
    """The namespace's ``questions_per_build`` (1 where the parser has no such option)."""
    return getattr(a, "questions_per_build", 1)


def _learn_questions_per_build(
    a: argparse.Namespace, setup: LearningSetup, teacher: Teacher, log: _QueryLog
) -> None:
    """``--questions-per-build Q``: each of ``--queries`` builds asks up to ``Q`` questions.

    Per build :data:`QUESTION_SCENES` scenes of the bank (at most ``--candidates``) are the
    candidates; each offers every grounding of the symbol in it (its objects' ordered pairs,
    or its objects); the scene whose greedy question set has the largest joint gain is chosen
    and the teacher answers the set (:class:`~torchsym.active.questions.QuestionsPerBuild`,
    the ``m = 1`` terms by ADF branches for speed). Only ``--strategy global`` scores sets.
    """
    import torch

    from torchsym.active import Learner, Offer, Proposal, Query, SituationBank, first_positive
    from torchsym.active.questions import (
        QuestionsPerBuild,
        parse_questions_per_build,
        scene_questions,
    )
    from torchsym.errors import InputDataError

    if a.strategy != "global":
        raise InputDataError("--questions-per-build: question sets are scored by --strategy global")
    symbol = setup.symbol
    n_scenes = min(a.candidates, QUESTION_SCENES)
    bank = SituationBank(symbol.features(setup.pool), setup.pool, candidates=n_scenes)
    learner = Learner(symbol, "global", bank, seed=a.seed, reference=setup.reference)
    q = parse_questions_per_build(_questions_per_build(a))
    print(
        f"legend: {_NAMES}; build N: scene N of the {len(setup.pool)} in the bank (0-based), "
        f"up to {'all' if q is None else q} questions about it, chosen by their joint gain; "
        f"belief: the learner's P(yes) before the answers"
    )
    _stage("fitting the classifier to a first example (the bank in a seeded order until a yes)")
    first = first_positive(learner, teacher)
    log.record(
        first,
        f"{_atom(a.symbol, first.situation)} in scene {int(first.index)} (initial example)",
        scene=int(first.index),
    )
    qpb = QuestionsPerBuild(learner, q, "joint", exact=False)
    for b in range(a.queries):
        _, index = bank.draw(learner.generator)
        idx = index.tolist()
        cands = [scene_questions(symbol, setup.pool[i].scene) for i in idx]
        choice = qpb.ask(cands)
        scene_i = idx[choice.scene]
        cand = cands[choice.scene]
        X = cand.features[list(choice.questions)]
        belief = symbol.classifier.predict_proba(X.to(learner.model.train_X))
        labels = [teacher.label(cand.situation(j)) for j in choice.questions]
        qpb.tell(cands, choice, torch.tensor(labels))
        bank.commit(bank.offer(scene_i), None)  # the built scene leaves the bank
        for k, j in enumerate(choice.questions):
            offer = Offer(index=torch.tensor(scene_i), situation=cand.situation(j), features=X[k])
            prop = Proposal(number=b, offer=offer, score=choice.gains[k], belief=belief[k])
            log.record(
                Query(proposal=prop, label=torch.tensor(labels[k])),
                f"build {b + 1}: {_atom(a.symbol, cand.situation(j))} in scene {scene_i}",
                f"  belief {float(belief[k]):.2f}  gain {float(choice.gains[k]):.4f}",
                scene=scene_i,
                build=b + 1,
                gain=round(float(choice.gains[k]), 6),
            )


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
        # with several questions per build the answers outnumber the --queries builds
        count = (
            f"query {q:2d}/{self.a.queries}"
            if _questions_per_build(self.a) == 1
            else f"answer {q:2d}"
        )
        print(f"{count}: {head}{answer}  test rate {rate:.3f}", flush=True)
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


def _atom(symbol: str, situation: object) -> str:
    return f"{symbol}({','.join(situation.args)})"  # type: ignore[attr-defined]
