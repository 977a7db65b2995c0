"""Timings of torchsym.relational: PRADA planning and NID rule learning.

**Planning** (``--part planning``): PRADA planning time in a clean-up world, and the speed-up
over a per-sequence Python loop.

The world (built here; the simulated clean-up world lives elsewhere): boxes ``b1..bk`` and balls
``s1..sk`` on a table, a red tray ``t1`` for the boxes and a blue tray ``t2`` for the balls.
Atoms ``box(X)``, ``ball(X)``, ``tray(X)``, ``red(X)``, ``blue(X)``, ``inhand(X)``, ``on(X,Y)``
(stacked on an object), ``inside(X,Y)``; actions ``closeHandAround(X)`` (grab, can fail),
``openHandOver(X)`` (release the held object over X: into a tray, where a ball can bounce out,
or on an object) and ``openHandAt(X)`` (X is the held object: put it down on the table). The
rules below are hand-written NID rules; the reward counts balls in the blue tray and boxes in
the red tray. The initial belief has learned-symbol-like ``inside`` probabilities.

The script reports the objects, ground actions and ground rules, the seconds per plan at
``--samples`` sequences (median of ``--repeats``; target < 1 s on 2 CPU cores), for float32 and
float64, and the time of the per-sequence Python loop (:func:`reference_rollout`, the same
algorithm one sequence at a time; run on ``--loop-samples`` sequences and scaled linearly to
``--samples``) with the ratio, measured side by side in one run.

:func:`reference_rollout` is also the reference that ``tests/torchsym/relational/prada/`` checks
the vectorised sampler against, on the same random draws.

**Rule learning** (``--part learning``): the seconds :func:`~torchsym.relational.learn_rules`
takes on ``--transitions`` transitions of a synthetic gripper world generated from 5 known NID
rules over 3 actions (:data:`LEARNING_RULES`, :func:`gripper_transitions`; the world the tests of
``tests/torchsym/relational/rule_learning/`` recover), and the total variation between the
learned and the true next-state distributions on 400 held-out (state, action) pairs
(:func:`~torchsym.relational.next_state_tv`, and :func:`strict_tv` with every explicit state
separate).

Run::

    python benchmarks/prada.py --threads 2
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import random
import statistics
import time
from collections.abc import Callable, Mapping, Sequence

import torch

from torchsym.relational.atoms import Atom, Signature, State, Transition, parse_atom
from torchsym.relational.prada import (
    PRADA,
    AtomCountReward,
    GroundRule,
    ground_actions,
    ground_rules,
    parse_belief,
    soften_noise,
)
from torchsym.relational.rule_learning import learn_rules, next_state_tv
from torchsym.relational.rules import RuleSet, apply_outcome, parse_rules

CLEANUP_RULES = """
# grab a ball lying free on the table
closeHandAround(X): ball(X), -inside(X,Z), -on(X,W), -inhand(Y) -> 0.8: inhand(X) | 0.2: noise

# grab a box lying free on the table
closeHandAround(X): box(X), -inside(X,Z), -on(X,W), -inhand(Y) -> 0.9: inhand(X) | 0.1: noise

# grab an object stacked on another one
closeHandAround(X): on(X,Z), -inhand(Y) -> 0.7: inhand(X), -on(X,Z) | 0.3: noise

# take an object out of a tray
closeHandAround(X): inside(X,Z), -inhand(Y) -> 0.8: inhand(X), -inside(X,Z) | 0.2: noise

# drop a ball into a tray: it can bounce out onto the table
openHandOver(X): inhand(Y), ball(Y), tray(X)
    -> 0.7: inside(Y,X), -inhand(Y) | 0.2: -inhand(Y) | 0.1: noise

# drop a box into a tray
openHandOver(X): inhand(Y), box(Y), tray(X) -> 0.9: inside(Y,X), -inhand(Y) | 0.1: noise

# put the held object on a box (it can slide off)
openHandOver(X): inhand(Y), box(X) -> 0.6: on(Y,X), -inhand(Y) | 0.3: -inhand(Y) | 0.1: noise

# release over a ball: the object rolls off onto the table
openHandOver(X): inhand(Y), ball(X) -> 0.8: -inhand(Y) | 0.2: noise

# put the held object down on the table
openHandAt(X): inhand(X) -> 0.95: -inhand(X) | 0.05: noise
"""


def cleanup_world(
    n_boxes: int = 3, n_balls: int = 3
) -> tuple[RuleSet, dict[str, float], AtomCountReward]:
    """The rules, an initial belief and the reward of a clean-up world."""
    rules = parse_rules(CLEANUP_RULES)
    boxes = [f"b{i}" for i in range(1, n_boxes + 1)]
    balls = [f"s{i}" for i in range(1, n_balls + 1)]
    belief: dict[str, float] = {"tray(t1)": 1.0, "tray(t2)": 1.0, "red(t1)": 1.0, "blue(t2)": 1.0}
    for b in boxes:
        belief[f"box({b})"] = 1.0
    for s in balls:
        belief[f"ball({s})"] = 1.0
    # A messy table: a box stacked on a box, a ball on a box, a ball in the wrong tray (learned
    # `inside` at 0.7) and a box that might already be in the right tray (0.4).
    if n_boxes >= 2:
        belief[f"on({boxes[1]},{boxes[0]})"] = 1.0
    if n_balls >= 1 and n_boxes >= 1:
        belief[f"on({balls[0]},{boxes[-1]})"] = 1.0
    if n_balls >= 2:
        belief[f"inside({balls[1]},t1)"] = 0.7
    if n_boxes >= 3:
        belief[f"inside({boxes[2]},t1)"] = 0.4
    reward = AtomCountReward(
        [f"inside({s},t2)" for s in balls] + [f"inside({b},t1)" for b in boxes]
    )
    return rules, belief, reward


# --------------------------------------------------------------------------- learning world

LEARNING_RULES = """
grab(X): block(X), on(X,Y), -inhand(Z) -> 0.9: inhand(X), -on(X,Y) | 0.05: no change | 0.05: noise

grab(X): ball(X), on(X,Y), -inhand(Z) -> 0.3: inhand(X), -on(X,Y) | 0.65: no change | 0.05: noise

puton(X): inhand(Y), -ball(X) -> 0.8: on(Y,X), -inhand(Y) | 0.15: no change | 0.05: noise

puton(X): inhand(Y), ball(X) -> 0.3: on(Y,X), -inhand(Y) | 0.65: no change | 0.05: noise

knock(X): on(X,Y), table(Z) -> 0.7: on(X,Z), -on(X,Y) | 0.25: no change | 0.05: noise

grab(X) [default]: true -> 0.95: no change | 0.05: noise

puton(X) [default]: true -> 0.95: no change | 0.05: noise

knock(X) [default]: true -> 0.95: no change | 0.05: noise
"""
"""The true dynamics of the synthetic gripper world the rule learner is tested on."""

LEARNING_TRUTH = parse_rules(LEARNING_RULES)
LEARNING_SIGNATURE = Signature(
    predicates={"table": 1, "block": 1, "ball": 1, "on": 2, "inhand": 1},
    actions={"grab": 1, "puton": 1, "knock": 1},
)


def random_pair(rng: random.Random, n: int = 5) -> tuple[State, Atom]:
    """A random state (objects on the table or stacked, maybe one in the hand) and action."""
    objs = [f"o{i}" for i in range(1, n + 1)]
    atoms = {Atom("table", ("t",))}
    for o in objs:
        atoms.add(Atom(rng.choice(["block", "ball"]), (o,)))
    placed = ["t"]
    held = rng.choice(objs) if rng.random() < 0.5 else None
    for o in rng.sample(objs, len(objs)):
        if o == held:
            atoms.add(Atom("inhand", (o,)))
            continue
        atoms.add(Atom("on", (o, "t" if rng.random() < 0.4 else rng.choice(placed))))
        placed.append(o)
    action = Atom(rng.choice(["grab", "puton", "knock"]), (rng.choice(["t", *objs]),))
    return frozenset(atoms), action


def sample_next(rng: random.Random, s: State, a: Atom) -> State:
    """Sample from the true rules; noise moves a random object onto another one (a change that
    no explicit outcome of the applying rule predicts)."""
    rule, sigma = LEARNING_TRUTH.select(s, a)
    outs = [apply_outcome(s, o, sigma) for o in rule.outcomes]
    u = rng.random()
    for s2, p in zip(outs, rule.probabilities, strict=True):
        if u < p:
            return s2
        u -= p
    objs = sorted({x for atom in s for x in atom.args} - {"t"})
    while True:
        o = rng.choice(objs)
        base = rng.choice([x for x in ["t", *objs] if x != o])
        keep = {x for x in s if not (x.predicate in ("on", "inhand") and x.args[0] == o)}
        s2 = frozenset(keep | {Atom("on", (o, base))})
        if s2 not in outs:
            return s2


def gripper_transitions(n: int, seed: int) -> list[Transition]:
    """``n`` transitions of the gripper world from random (state, action) pairs."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        s, a = random_pair(rng)
        out.append(Transition(s, a, sample_next(rng, s, a)))
    return out


def strict_tv(p: Mapping[State | None, float], q: Mapping[State | None, float]) -> float:
    """TV with the noise outcome as one more atom and every explicit state distinct."""
    return 0.5 * sum(abs(p.get(k, 0.0) - q.get(k, 0.0)) for k in set(p) | set(q))


def held_out_tv(
    learned: RuleSet, pairs: int = 400, seed: int = 12345
) -> tuple[list[float], list[float]]:
    """:func:`next_state_tv` and :func:`strict_tv` of learned rules on held-out pairs."""
    rng = random.Random(seed)
    tvs, strict = [], []
    for _ in range(pairs):
        s, a = random_pair(rng)
        truth, model = LEARNING_TRUTH.distribution(s, a), learned.distribution(s, a)
        tvs.append(next_state_tv(truth, model))
        strict.append(strict_tv(truth, model))
    return tvs, strict


# --------------------------------------------------------------------------- reference


def reference_rollout(
    rules: RuleSet,
    belief: Mapping[str | Atom, float],
    objects: Sequence[str],
    actions: Sequence[Atom],
    expected_reward: Callable[[Mapping[Atom, float]], float],
    uniforms: Sequence[Sequence[float]],
    *,
    discount: float = 0.95,
    noise_softener: float = 1.0,
    default_weight: float = 0.01,
) -> tuple[list[list[int]], list[float]]:
    """PRADA's sampler one sequence at a time, in plain Python (the loop PRADA vectorises).

    Action ``t`` of sequence ``n`` is the inverse of the weights' cumulative distribution at
    ``uniforms[n][t]``, as :meth:`PRADA.rollout` with ``uniforms``.

    Returns:
        The chosen action indices (``N x H``) and the values (``N``).
    """
    ground = ground_rules(rules, objects, actions)
    groups: dict[Atom, dict[int, list[GroundRule]]] = {a: {} for a in actions}
    for g in ground:
        groups[g.action].setdefault(g.rule_id, []).append(g)
    eff: dict[int, dict[Atom, tuple[float, float]]] = {}
    for g in ground:
        probs, _ = soften_noise(g.probabilities, g.noise, noise_softener)
        eff[id(g)] = _effects(g.outcomes, probs)
    def_eff = {}
    for a in actions:
        d = rules.default_for(a)
        sigma = d.unify(a) or {}
        probs, _ = soften_noise(d.probabilities, d.noise, noise_softener)
        def_eff[a] = _effects([[lit.substitute(sigma) for lit in o] for o in d.outcomes], probs)
    b0 = parse_belief(belief)
    all_choices, values = [], []
    for u_row in uniforms:
        b = dict(b0)
        value, choices = 0.0, []
        for t, u in enumerate(u_row):
            applic = [_applicability(b, groups[a]) for a in actions]
            weights = [max(sum(p for _, p in ps), default_weight) for ps in applic]
            total, acc, k = sum(weights), 0.0, len(actions) - 1
            for i, w in enumerate(weights):
                acc += w
                if acc / total > u:
                    k = i
                    break
            choices.append(k)
            b = _step(b, applic[k], eff, def_eff[actions[k]])
            value += discount ** (t + 1) * expected_reward(b)
        all_choices.append(choices)
        values.append(value)
    return all_choices, values


def _effects(outcomes, probabilities) -> dict[Atom, tuple[float, float]]:
    out: dict[Atom, list[float]] = {}
    for o, p in zip(outcomes, probabilities, strict=True):
        add = {lit.atom for lit in o if lit.positive}
        for lit in o:
            if lit.positive or lit.atom not in add:
                e = out.setdefault(lit.atom, [0.0, 0.0])
                e[0] += p
                e[1] += p if lit.positive else 0.0
    return {a: (t, s) for a, (t, s) in out.items() if t > 0.0}


def _applicability(
    b: Mapping[Atom, float], groups: Mapping[int, list[GroundRule]]
) -> list[tuple[GroundRule, float]]:
    uniq: dict[int, list[tuple[GroundRule, float]]] = {}
    for rid, gs in groups.items():
        pctx = [
            math.prod(
                b.get(lit.atom, 0.0) if lit.positive else 1.0 - b.get(lit.atom, 0.0)
                for lit in g.context
            )
            for g in gs
        ]
        uniq[rid] = [
            (g, p * math.prod(1.0 - q for j, q in enumerate(pctx) if j != i))
            for i, (g, p) in enumerate(zip(gs, pctx, strict=True))
        ]
    cover = {rid: sum(u for _, u in us) for rid, us in uniq.items()}
    out = []
    for rid, us in uniq.items():
        others = math.prod(1.0 - c for r2, c in cover.items() if r2 != rid)
        out.extend((g, u * others) for g, u in us)
    return out


def _step(b, applic, eff, def_eff) -> dict[Atom, float]:
    ptot = sum(p for _, p in applic)
    pdef = max(1.0 - ptot, 0.0)
    touched = {a for g, _ in applic for a in eff[id(g)]} | set(def_eff)
    out = dict(b)
    for i in touched:
        bi = b.get(i, 0.0)
        x, y = bi * ptot, 0.0
        for g, p in applic:
            e = eff[id(g)].get(i)
            c = bi
            if e is not None:
                for lit in g.context:
                    if lit.atom == i:
                        c = 1.0 if lit.positive else 0.0
                        x += p * (c - bi)
            t, s = e or (0.0, 0.0)
            y += p * (s - c * t)
        y += x
        resid = min(max(bi - x, 0.0), pdef)
        td, sd = def_eff.get(i, (0.0, 0.0))
        out[i] = min(max(y + resid - resid * td + pdef * sd, 0.0), 1.0)
    return out


# --------------------------------------------------------------------------- benchmark


def _time(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_planning(args: argparse.Namespace) -> None:
    """Seconds per plan, float32 and float64, and the per-sequence loop for comparison."""
    rules, belief, reward = cleanup_world(args.boxes, args.balls)
    objects = sorted({o for a in belief for o in parse_atom(a).args})
    actions = ground_actions(rules, objects)
    ground = ground_rules(rules, objects, actions)
    print(f"PRADA clean-up benchmark: device {args.device}")
    print(f"objects ({len(objects)}): {' '.join(objects)}")
    print(f"ground actions: {len(actions)}, NID rules: {len(rules)} (+ defaults)")
    print(f"ground rules: {len(ground)}")
    print(f"samples {args.samples}, horizon {args.horizon}, discount 0.95")

    results = {}
    for dtype in (torch.float32, torch.float64):
        planner = PRADA(
            rules,
            reward,
            horizon=args.horizon,
            samples=args.samples,
            seed=0,
            device=args.device,
            dtype=dtype,
        )
        t0 = time.perf_counter()
        plan = planner.plan_sequence(belief)  # includes grounding + compilation
        first = time.perf_counter() - t0
        sec = _time(lambda p=planner: p.plan_sequence(belief), args.repeats)
        results[dtype] = sec
        name = str(dtype).removeprefix("torch.")
        print(
            f"[{name}] first call (with grounding) {first:.3f} s; "
            f"seconds per plan (median of {args.repeats}): {sec:.3f}"
        )
        print(f"[{name}] plan: {' '.join(map(str, plan.actions))}  value {plan.value:.3f}")

    index_reward = reward

    def expected(b: Mapping[Atom, float]) -> float:
        return index_reward.weight * sum(b.get(a, 0.0) for a in index_reward.atoms)

    gen = torch.Generator().manual_seed(0)
    u = torch.rand(args.loop_samples, args.horizon, generator=gen, dtype=torch.float64).tolist()
    t0 = time.perf_counter()
    reference_rollout(rules, belief, objects, actions, expected, u)
    loop = (time.perf_counter() - t0) * args.samples / args.loop_samples
    vec = results[torch.float32]
    print(
        f"per-sequence Python loop: {args.loop_samples} sequences timed, scaled to "
        f"{args.samples}: {loop:.2f} s per plan"
    )
    print(f"speed-up of the vectorised planner (float32) over the loop: {loop / vec:.0f}x")


def bench_learning(args: argparse.Namespace) -> None:
    """Seconds of :func:`learn_rules` on the gripper world and the held-out total variation."""
    data = gripper_transitions(args.transitions, seed=args.seed)
    print(
        f"rule learning benchmark: {len(data)} transitions of the gripper world "
        f"({len(LEARNING_TRUTH)} true rules), seed {args.seed}"
    )
    times = []
    for _ in range(args.learn_repeats):
        t0 = time.perf_counter()
        learned = learn_rules(data, signature=LEARNING_SIGNATURE, seed=args.seed)
        times.append(time.perf_counter() - t0)
    print(
        f"seconds to learn (median of {args.learn_repeats}): {statistics.median(times):.2f}; "
        f"{len(learned)} rules"
    )
    tvs, strict = held_out_tv(learned)
    tv = torch.tensor(tvs)
    print(
        f"TV over {len(tvs)} held-out pairs: mean {tv.mean():.4f}, max {tv.max():.4f}, "
        f"within 0.1: {(tv <= 0.1).float().mean():.3f}; strict mean "
        f"{sum(strict) / len(strict):.4f}, max {max(strict):.4f}"
    )
    print(learned.text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--part", choices=["all", "planning", "learning"], default="all")
    ap.add_argument("--boxes", type=int, default=3)
    ap.add_argument("--balls", type=int, default=3)
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--horizon", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--loop-samples", type=int, default=100)
    ap.add_argument("--transitions", type=int, default=500, help="rule learning data")
    ap.add_argument("--learn-repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0, help="seed of the rule learning data")
    ap.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    ap.add_argument("--device", default="cpu")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(
        f"torch {torch.__version__}, {platform.machine()}, {args.threads} thread(s), "
        f"{os.cpu_count()} CPUs"
    )
    if args.part in ("all", "planning"):
        bench_planning(args)
    if args.part in ("all", "learning"):
        bench_learning(args)


if __name__ == "__main__":
    main()
