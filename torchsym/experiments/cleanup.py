"""The paper's experiment 3 (sec. 4.4, Fig. 5): relational RL on the clean-up table.

Each run ``r``:

1. **Learn** ``inside(X,Y)`` for the learned groundings: one :class:`~torchsym.active.Learner`
   over a :class:`~torchsym.active.SituationBank` per strategy (``active``: the local
   criterion, as in the paper; ``random``) on a bank of ``pool`` situations from the
   ``inside`` sampler, starting from a positive
   example, with the oracle teacher. The learner is stopped at each number of ``queries``
   (``10,20``: the symbol after 10 queries, then after 20, of the same learner). The
   ``oracle`` grounding needs no learning.
2. **Explore**: random actions in fresh clean-up worlds (episodes of ``episode`` actions,
   ``transitions`` in all): with probability :data:`EXPLORE_ANY` any ground action, otherwise
   one that can change something. The one true trajectory is perceived through every
   grounding, so all groundings learn from the same experience.
3. **Learn the rules**: NID rules (:func:`torchsym.relational.rule_learning.learn_rules`) from the
   perceived transitions of each grounding; written as text to
   ``rules/<grounding>-<queries>-run<r>.txt``.
4. **Act** for ``actions`` steps with PRADA (:class:`torchsym.relational.prada.PRADA`, reward
   :class:`~torchsym.relational.prada.AtomCountReward` over the goal atoms
   :func:`torchsym.cleanup.goals.goal_atoms`) on a fresh clean-up table, the same table and noise
   stream for every grounding of the run, planning from the belief of the grounding and
   recording the *real* (oracle) discounted cumulative reward after each action.

The ``optimal`` curve is that of :func:`torchsym.cleanup.optimal.optimal_actions` on the run's table
(every action succeeding as intended), :func:`torchsym.cleanup.optimal.optimal_curve`.

Each run is a unit (:func:`experiment3_unit`, :mod:`torchsym.experiments.sweep`), journaled in
``DIR/units.jsonl`` as it finishes; the outputs are written from the runs in their order:
``runs.csv`` (:data:`RUN_COLUMNS`, one row per action), ``settings.csv``
(:data:`SETTING_COLUMNS`, one row per grounding and run: how well ``inside`` was learned, how
many rules), ``timings.csv`` (:data:`TIMING_COLUMNS`), ``rewards.csv`` (:data:`REWARD_COLUMNS`,
mean and std over the runs in so far, per step), the rules, ``config.json`` and ``fig5.png``
(:func:`plot_fig5`). ``optimal`` and ``oracle`` rows have ``queries`` 0. Step 0
is before the first action (reward 0).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from scenegen.samplers import sample_scene, scene_rng
from torchsym.cleanup import (
    CleanupNoise,
    CleanupWorld,
    Snapshot,
    cumulative_rewards,
    goal_atoms,
    objects_in_place,
    optimal_actions,
    optimal_curve,
    perceive,
)
from torchsym.experiments.executors import Executor, LocalExecutor
from torchsym.experiments.plots import plot_fig5
from torchsym.experiments.sweep import SweepProgress, prepare_folder, run_units
from torchsym.experiments.units import Unit
from torchsym.relational.atoms import Atom, Transition
from torchsym.symbols.features import Situation
from torchsym.symbols.symbol import Symbol

__all__ = [
    "EXPLORE_ANY",
    "GROUNDINGS",
    "GROUNDING_STRATEGY",
    "REWARD_COLUMNS",
    "RUN_COLUMNS",
    "SETTING_COLUMNS",
    "TIMING_COLUMNS",
    "Step",
    "experiment3_unit",
    "explore",
    "learn_inside",
    "plot_fig5",
    "run_cleanup_experiment",
]

GROUNDINGS = ("active", "random", "oracle", "optimal")
"""The settings of Fig. 5 (``optimal`` is always written)."""

GROUNDING_STRATEGY = {"active": "local", "random": "random"}
"""The :class:`~torchsym.active.Learner` strategy of each learned grounding."""

REWARD_COLUMNS = ("grounding", "queries", "step", "mean", "std", "runs")
"""The columns of ``rewards.csv``, exactly."""

RUN_COLUMNS = ("grounding", "queries", "run", "step", "action", "in_place", "reward", "cumulative")
"""The columns of ``runs.csv``: per action, the objects in place after it, its reward and the
discounted cumulative reward."""

SETTING_COLUMNS = (
    "grounding",
    "queries",
    "run",
    "inside_accuracy",
    "inside_errors",
    "inside_pairs",
    "rules",
)
"""The columns of ``settings.csv``: how ``inside`` was perceived on the explored states
(accuracy against the oracle over every (object, tray) pair) and the number of learned rules."""

TIMING_COLUMNS = ("grounding", "queries", "run", "seconds_rules", "seconds_acting")
"""The columns of ``timings.csv``: per grounding and run, the seconds of rule learning and of
acting (apart from ``settings.csv``, which is the same for any executor and machine)."""

EXPLORE_ANY = 0.2
"""Probability that the random explorer tries any ground action (often an invalid one)."""


@dataclasses.dataclass(frozen=True)
class Step:
    """One explored step of the true world.

    Attributes:
        before: The world before the action.
        action: The action.
        after: The world after it.
    """

    before: Snapshot
    action: Atom
    after: Snapshot


def explore(
    world: CleanupWorld, steps: int, rng: np.random.Generator, any_action: float = EXPLORE_ANY
) -> list[Step]:
    """Random actions in a world.

    With probability ``any_action`` any ground action, else one that can change something
    (:meth:`~torchsym.cleanup.world.CleanupWorld.valid_actions`).

    Args:
        world: The world (changed in place).
        steps: How many actions.
        rng: Chooses the actions (the world's own stream draws the noise).
        any_action: Probability of an action drawn from all of them.

    Returns:
        The steps, in order.
    """
    out = []
    for _ in range(steps):
        pool = world.actions() if rng.random() < any_action else world.valid_actions()
        a = pool[int(rng.integers(len(pool)))]
        before = out[-1].after if out else world.snapshot()
        world.step(a)
        out.append(Step(before, a, world.snapshot()))
    return out


def learn_inside(
    strategy: str,
    queries: Sequence[int],
    pool: Sequence[Situation],
    candidates: int = 200,
    seed: int = 0,
) -> dict[int, Symbol]:
    """Learn ``inside`` with the oracle teacher, keeping the symbol after each query count.

    Args:
        strategy: ``"local"``, ``"random"`` or ``"global"``.
        queries: Query counts (after the initial positive example), e.g. ``(10, 20)``.
        pool: The bank of ``inside`` situations.
        candidates: Fresh candidates per query.
        seed: The learner's seed (the initial example, the candidates).

    Returns:
        Query count -> the symbol as it was after that many queries.
    """
    from torchsym.active import Learner, OracleTeacher, SituationBank, first_positive
    from torchsym.models.gp_classifier import GPSymbolClassifier
    from torchsym.symbols.registry import symbol_spec

    spec = symbol_spec("inside")
    symbol = spec.symbol()
    bank = SituationBank(symbol.features(list(pool)), pool, candidates=candidates)
    learner = Learner(symbol, strategy, bank, seed=seed)  # type: ignore[arg-type]
    teacher = OracleTeacher("inside")
    first_positive(learner, teacher)
    out: dict[int, Symbol] = {}
    for q in sorted(set(queries)):
        while len(learner.history) - 1 < q:
            learner.step(teacher)
        clf = GPSymbolClassifier.from_state(symbol.classifier.state())
        out[q] = Symbol("inside", 2, symbol.features, clf)
    return out


def _check(
    groundings: Sequence[str],
    queries: Sequence[int],
    sizes: dict[str, int],
    discount: float,
) -> tuple[list[str], list[int]]:
    bad = [g for g in groundings if g not in GROUNDINGS]
    if bad or not groundings:
        raise ValueError(
            f"run_cleanup_experiment: unknown groundings {bad or list(groundings)}; known: "
            f"{', '.join(GROUNDINGS)}"
        )
    gs = [g for g in dict.fromkeys(groundings) if g != "optimal"]
    qs = sorted(set(int(q) for q in queries))
    learned = [g for g in gs if g in GROUNDING_STRATEGY]
    if learned and (not qs or qs[0] < 1):
        raise ValueError(f"run_cleanup_experiment: queries must be >= 1, got {list(queries)}")
    for name, v in sizes.items():
        if int(v) != v or v < 1:
            raise ValueError(f"run_cleanup_experiment: {name} must be an integer >= 1, got {v}")
    if learned and sizes["pool"] < qs[-1] + 2:
        raise ValueError(
            f"run_cleanup_experiment: pool ({sizes['pool']}) must exceed the largest queries "
            f"({qs[-1]}) + 1"
        )
    if not (0.0 < discount <= 1.0) or not math.isfinite(discount):
        raise ValueError(f"run_cleanup_experiment: discount must be in (0, 1], got {discount}")
    return gs, qs if learned else []


def _relational() -> tuple[Any, Any, Any]:
    """``learn_rules``, ``PRADA``, ``AtomCountReward`` (a clear error while they are missing)."""
    try:
        from torchsym.relational.prada import PRADA, AtomCountReward
        from torchsym.relational.rule_learning import learn_rules
    except ImportError as e:
        raise ValueError(
            f"run_cleanup_experiment: the relational learner or planner is missing ({e})"
        ) from None
    return learn_rules, PRADA, AtomCountReward


def run_cleanup_experiment(
    out: str | Path,
    groundings: Sequence[str] = ("active", "random", "oracle"),
    queries: Sequence[int] = (10, 20),
    runs: int = 30,
    actions: int = 15,
    seed: int = 0,
    *,
    transitions: int = 300,
    episode: int = 20,
    pool: int = 1000,
    candidates: int = 200,
    discount: float = 0.95,
    horizon: int = 4,
    samples: int = 3000,
    noise: CleanupNoise | None = None,
    rule_options: dict[str, Any] | None = None,
    planner_options: dict[str, Any] | None = None,
    progress: Callable[[SweepProgress], None] | None = None,
    executor: Executor | None = None,
    resume: bool = False,
    overwrite: bool = False,
) -> Path:
    """Run experiment 3 and write its outputs (see the module docstring) to ``out``.

    Each run is a unit (:func:`experiment3_unit`), run by ``executor`` and journaled in
    ``units.jsonl`` as it finishes; the outputs are written in the runs' order, the same bytes
    for any executor and after any number of resumes. The seconds of rule learning and of
    acting, which no two runs share, are in ``timings.csv`` (:data:`TIMING_COLUMNS`).

    Args:
        out: Output folder (made if missing).
        groundings: Of ``active``, ``random``, ``oracle`` (``optimal`` is always added).
        queries: Query counts of the learned groundings.
        runs: Runs (each learns the symbols and the rules anew).
        actions: Actions per run with the planner.
        seed: Base seed: scenes, learners, exploration, noise and planner all derive from it
            and the run index.
        transitions: Explored transitions per run.
        episode: Actions per exploration episode (a fresh table each).
        pool: Bank of ``inside`` situations per run.
        candidates: Candidates per query of the symbol learner.
        discount: ``gamma`` of the real reward and of the planner.
        horizon: The planner's horizon.
        samples: The planner's sampled action sequences.
        noise: The world's noise (default :class:`~torchsym.cleanup.world.CleanupNoise`).
        rule_options: More keyword arguments of ``learn_rules`` (``alpha``, ``p_min``...),
            JSON values.
        planner_options: More keyword arguments of ``PRADA`` (``noise_softener``...), JSON
            values.
        progress: Told where the runs stand after every change.
        executor: Runs the units (default: one after the other in this process).
        resume: Continue the run in ``out``: only the runs its journal lacks are run.
        overwrite: Replace an earlier run in ``out`` (refused otherwise).

    Returns:
        The output folder.

    Raises:
        ValueError: For unknown groundings, bad sizes, options that are not JSON, an output
            path that is a file, a folder that is not this experiment's to resume, or a
            missing rule learner or planner; checked before any work.
        UnitsFailedError: When some runs failed after their retries (the others are kept).
    """
    sizes = {
        "runs": runs,
        "actions": actions,
        "transitions": transitions,
        "episode": episode,
        "pool": pool,
        "candidates": candidates,
        "horizon": horizon,
        "samples": samples,
    }
    gs, qs = _check(groundings, queries, sizes, discount)
    _relational()
    noise = noise if noise is not None else CleanupNoise()
    shared: dict[str, Any] = {
        "groundings": gs,
        "queries": qs,
        "actions": actions,
        "seed": seed,
        "transitions": transitions,
        "episode": episode,
        "pool": pool,
        "candidates": candidates,
        "discount": discount,
        "horizon": horizon,
        "samples": samples,
        "noise": dataclasses.asdict(noise),
        "rule_options": dict(rule_options or {}),
        "planner_options": dict(planner_options or {}),
    }
    try:
        json.dumps(shared, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise ValueError(f"run_cleanup_experiment: options must be JSON values ({e})") from None
    executor = LocalExecutor() if executor is None else executor
    config: dict[str, Any] = {
        **shared,
        "runs": runs,
        "strategies": {g: GROUNDING_STRATEGY[g] for g in gs if g in GROUNDING_STRATEGY},
        "explore_any": EXPLORE_ANY,
        "threads": torch.get_num_threads(),
        "executor": executor.name,
    }
    units = [Unit(key=f"run{r}", params={**shared, "run": r}) for r in range(runs)]
    out = prepare_folder(out, "run_cleanup_experiment", config, resume=resume, overwrite=overwrite)
    run_units(out, config, units, experiment3_unit, _Rewards(out, gs, qs), executor, progress)
    return out


def experiment3_unit(params: Mapping[str, Any]) -> dict[str, Any]:
    """One unit of experiment 3: run ``run`` of every grounding on its table.

    Args:
        params: ``run`` and the parameters of :func:`run_cleanup_experiment` (``noise`` as a
            dict of :class:`~torchsym.cleanup.world.CleanupNoise`).

    Returns:
        ``runs`` (its ``runs.csv`` lines), ``settings`` (its ``settings.csv`` lines),
        ``timings`` (its ``timings.csv`` lines), ``rules`` (file name -> text) and
        ``curves`` (``GROUNDING/QUERIES`` -> discounted cumulative reward per step).
    """
    learn_rules, PRADA, AtomCountReward = _relational()
    p = params
    r, seed, gs, qs, actions = p["run"], p["seed"], p["groundings"], p["queries"], p["actions"]
    noise = CleanupNoise(**p["noise"])
    settings = [(g, q) for g in gs for q in (qs if g in GROUNDING_STRATEGY else [0])]
    table = sample_scene("cleanup", scene_rng(seed, "cleanup/act", r))
    # 1. the symbols
    symbols: dict[tuple[str, int], str | Symbol] = {("oracle", 0): "oracle"}
    learned = [g for g in gs if g in GROUNDING_STRATEGY]
    if learned:
        bank = [
            Situation(s, tuple(s.query.args))  # type: ignore[union-attr]
            for s in (
                sample_scene("inside", scene_rng(seed, f"inside/run{r}", i))
                for i in range(p["pool"])
            )
        ]
        for g in learned:
            for q, sym in learn_inside(
                GROUNDING_STRATEGY[g], qs, bank, p["candidates"], seed + r
            ).items():
                symbols[(g, q)] = sym
    # 2. one true trajectory, perceived through every grounding
    rng = np.random.default_rng([seed, r, 1])
    steps: list[Step] = []
    e = 0
    while len(steps) < p["transitions"]:
        scene = sample_scene("cleanup", scene_rng(seed, "cleanup/explore", r * 100_000 + e))
        world = CleanupWorld(scene, np.random.default_rng([seed, r, 2, e]), noise)
        steps += explore(world, min(p["episode"], p["transitions"] - len(steps)), rng)
        e += 1
    # 3-4. rules and acting per grounding
    runs, rows, timings, rules_text = [], [], [], {}
    curves: dict[str, list[float]] = {}
    for g, q in settings:
        grounding = symbols[(g, q)]
        t0 = time.perf_counter()
        data, accuracy, errors, pairs = _perceived(steps, grounding)
        rules = learn_rules(data, seed=seed + r, **p["rule_options"])
        rules_text[f"{g}-{q}-run{r}.txt"] = rules.text()
        t_rules = time.perf_counter() - t0
        t0 = time.perf_counter()
        world = CleanupWorld(table, np.random.default_rng([seed, r, 3]), noise)
        planner = PRADA(
            rules,
            AtomCountReward(goal_atoms(world)),
            horizon=p["horizon"],
            samples=p["samples"],
            discount=p["discount"],
            seed=seed + r,
            **p["planner_options"],
        )
        counts = [objects_in_place(world)]
        acts: list[str] = []
        for _ in range(actions):
            belief = world.observe(grounding)[1]
            a = planner.plan(belief, objects=world.names, actions=world.actions())
            world.step(a)
            counts.append(objects_in_place(world))
            acts.append(str(a))
        t_act = time.perf_counter() - t0
        curve = cumulative_rewards(counts, p["discount"])
        curves[f"{g}/{q}"] = list(curve)
        runs += _run_lines(g, q, r, acts, counts, curve)
        rows.append(f"{g},{q},{r},{accuracy:.6f},{errors},{pairs},{len(rules)}\n")
        timings.append(f"{g},{q},{r},{t_rules:.3f},{t_act:.3f}\n")
    # the optimal behaviour on the same table
    plan = optimal_actions(table)
    m = len(plan) // 2
    curve = optimal_curve(m, actions, p["discount"])
    curves["optimal/0"] = list(curve)
    counts = [objects_in_place(table)]
    for t in range(1, actions + 1):
        counts.append(counts[0] + min(t // 2, m))
    runs += _run_lines("optimal", 0, r, [str(a) for a in plan[:actions]], counts, curve)
    return {
        "runs": runs,
        "settings": rows,
        "timings": timings,
        "rules": rules_text,
        "curves": curves,
    }


class _Rewards:
    """Experiment 3's outputs, written in the runs' order."""

    def __init__(self, out: Path, groundings: Sequence[str], queries: Sequence[int]) -> None:
        self.out = out
        self.settings = [
            f"{g}/{q}" for g in groundings for q in (queries if g in GROUNDING_STRATEGY else [0])
        ]
        self.curves: dict[str, list[list[float]]] = {}

    def start(self) -> None:
        o = self.out
        (o / "rules").mkdir(exist_ok=True)
        (o / "runs.csv").write_text(",".join(RUN_COLUMNS) + "\n", encoding="utf-8")
        (o / "settings.csv").write_text(",".join(SETTING_COLUMNS) + "\n", encoding="utf-8")
        (o / "timings.csv").write_text(",".join(TIMING_COLUMNS) + "\n", encoding="utf-8")
        self.curves = {s: [] for s in [*self.settings, "optimal/0"]}

    def add(self, unit: Unit, payload: Mapping[str, Any]) -> None:
        o = self.out
        for name, key in (
            ("runs.csv", "runs"),
            ("settings.csv", "settings"),
            ("timings.csv", "timings"),
        ):
            with open(o / name, "a", encoding="utf-8") as f:
                f.writelines(payload[key])
        for name, text in payload["rules"].items():
            (o / "rules" / name).write_text(text, encoding="utf-8")
        for s in self.curves:
            self.curves[s].append(payload["curves"][s])
        _write_rewards(o / "rewards.csv", self.curves)

    def finish(self) -> None:
        plot_fig5(self.out / "rewards.csv", self.out / "fig5.png")


def _perceived(
    steps: Sequence[Step], grounding: str | Symbol
) -> tuple[list[Transition], float, int, int]:
    """The transitions as the grounding perceives them, and how well it sees ``inside``.

    Returns:
        ``(transitions, accuracy, errors, pairs)``: accuracy of the thresholded ``inside``
        atoms against the oracle over every (object, tray) pair of the explored states.
    """
    index: dict[int, int] = {}
    snaps: list[Snapshot] = []
    for s in steps:  # consecutive steps share a snapshot: perceive each once
        for snap in (s.before, s.after):
            if id(snap) not in index:
                index[id(snap)] = len(snaps)
                snaps.append(snap)
    seen = perceive(snaps, grounding)
    truth = seen if isinstance(grounding, str) else perceive(snaps, "oracle")
    errors = pairs = 0
    for (_, b), (_, bt) in zip(seen, truth, strict=True):
        for a, p in bt.items():
            if a.predicate == "inside":
                pairs += 1
                errors += int((b[a] > 0.5) != (p > 0.5))
    data = [
        Transition(seen[index[id(s.before)]][0], s.action, seen[index[id(s.after)]][0])
        for s in steps
    ]
    return data, 1.0 - errors / max(pairs, 1), errors, pairs


def _run_lines(
    grounding: str,
    queries: int,
    run: int,
    acts: Sequence[str],
    counts: Sequence[int],
    curve: Sequence[float],
) -> list[str]:
    """A run's ``runs.csv`` lines: per action, the objects in place, its reward, the return."""
    lines = []
    for t in range(1, len(counts)):
        a = acts[t - 1] if t - 1 < len(acts) else ""
        lines.append(
            f"{grounding},{queries},{run},{t},{a},{counts[t]},"
            f"{counts[t] - counts[t - 1]},{curve[t]:.6f}\n"
        )
    return lines


def _write_rewards(path: Path, curves: dict[str, list[list[float]]]) -> None:
    lines = [",".join(REWARD_COLUMNS)]
    for setting, runs in curves.items():
        g, q = setting.split("/")
        if not runs:
            continue
        c = torch.tensor(runs, dtype=torch.float64)  # R x (T + 1)
        mean = c.mean(0)
        std = c.std(0) if len(runs) > 1 else torch.zeros_like(mean)
        lines += [f"{g},{q},{t},{mean[t]:.6f},{std[t]:.6f},{len(runs)}" for t in range(c.shape[1])]
    tmp = path.with_suffix(".tmp")
    tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    tmp.replace(path)
