"""Small worlds for the rule learner's tests: one rule each, known to the letter."""

import random


def pq_transitions(n=40, seed=0, extra=()):
    """act(X): p(X) -> q(X); otherwise nothing. ``extra`` predicates are random."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        state = set()
        for o in ["a", "b", "c"]:
            if rng.random() < 0.5:
                state.add(f"p({o})")
            for e in extra:
                if rng.random() < 0.5:
                    state.add(f"{e}({o})")
        x = rng.choice("abc")
        nxt = state | {f"q({x})"} if f"p({x})" in state else state
        out.append((sorted(state), f"act({x})", sorted(nxt)))
    return out


def stack_transitions(n=30, seed=0):
    """act(X) takes X off whatever it is on (a deictic reference)."""
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        objs = ["a", "b", "c", "d"]
        rng.shuffle(objs)
        state = {f"on({objs[0]},{objs[1]})", f"on({objs[2]},{objs[3]})"}
        x = objs[rng.choice([0, 2])]
        nxt = {s for s in state if not s.startswith(f"on({x},")}
        out.append((sorted(state), f"act({x})", sorted(nxt)))
    return out
