"""PRADA: planning with noisy probabilistic relational rules (Lang & Toussaint, JAIR 2010).

PRADA plans in a :class:`~torchsym.relational.rules.RuleSet` of NID rules from a *belief*: a
probability per ground atom (the symbols' probabilities, e.g. a learned ``inside`` at 0.7).

1. **Grounding** (:func:`ground_rules`): every ground action (an action predicate over distinct
   objects) and every non-default rule for it give one :class:`GroundRule` per substitution of
   the deictic references; negated literals over universally quantified variables are expanded
   over the objects (``-inhand(Y)`` becomes ``-inhand(o)`` for every other object ``o``). The
   ground rules are compiled into index tensors over an :class:`AtomIndex` of ground atoms.
2. **Inference** (factored frontier over the DBN): the belief is a product of independent
   atom marginals ``b`` (``N x A`` for ``N`` sampled sequences). For a ground action ``a``:

   - ``P(context of ground rule g) = prod over its literals of b (or 1 - b)``;
   - a rule *covers* when its context has exactly one substitution, and the unique covering
     rule applies (else the default). With the contexts treated as independent events this is,
     for ground rule ``g`` of rule ``r``:
     ``U(g) = P(ctx g) * prod_{g' of r, g' != g} (1 - P(ctx g'))`` (``g`` is *the* binding of
     the deictic references) and
     ``P(g applies) = U(g) * prod_{r' != r} (1 - sum_{g' of r'} U(g'))``; the default rule takes
     the rest, ``P(default) = 1 - sum_g P(g applies)``. On a 0/1 belief this is exactly
     :meth:`RuleSet.select`;
   - next belief of atom ``i``: ``b'_i = sum_g P(g) P(i | g) + P(default) P(i | default)``
     with ``P(i | g) = c_gi (1 - T_gi) + S_gi``, where ``T_gi`` is the probability that an
     outcome of ``g`` changes ``i`` and ``S_gi`` that it makes it true; the noise outcome leaves
     the atom as it was. ``c_gi`` is the belief of ``i`` *given that g's context holds*
     (1 or 0 if ``i`` is in the context, else ``b_i``); it is needed only where ``T_gi > 0``
     and set to ``b_i`` elsewhere. The default part uses the residual
     ``P(default) P(i | default) = clip(b_i - sum_g P(g) c_gi, 0, P(default))`` (then the
     default rule's own outcomes, usually none), so an atom that no outcome changes keeps its
     marginal exactly, and ``b'_i = b_i + sum_g P(g) (S_gi - c_gi T_gi)`` when nothing clips.

   The approximations: atoms independent after every step; ground contexts independent of each
   other (also those sharing literals); ``c_gi`` ignores that the other rules did not apply.
3. **Sampling**: ``samples`` action sequences of length ``horizon``, vectorised over the
   sequences. At every step each sequence draws its action with probability proportional to
   ``P(some non-default rule of the action applies)`` under its own belief, floored at
   ``default_weight`` (so actions that only their default rule covers keep a small chance, and
   when nothing applies anywhere the draw is uniform). Value of a sequence:
   ``sum_{t=1..horizon} discount^t * E[reward(s_t)]``, ``s_t`` the state after action ``t``.
   :meth:`PRADA.plan` returns the first action of the best sequence.

The *noise softener* ``alpha`` scales every rule's noise probability ``p0`` to ``alpha * p0``
at planning time and renormalises the outcomes (:func:`soften_noise`).

Example:
    >>> from torchsym.relational.rules import parse_rules
    >>> rules = parse_rules('''
    ... grab(X): -inhand(Y), clear(X) -> 0.9: inhand(X) | 0.1: noise
    ...
    ... putin(X): inhand(Y), tray(X) -> 0.9: inside(Y,X), -inhand(Y) | 0.1: noise
    ... ''')
    >>> planner = PRADA(rules, AtomCountReward(["inside(b1,t1)"]), horizon=2, samples=200)
    >>> plan = planner.plan_sequence({"clear(b1)": 1.0, "clear(b2)": 1.0, "tray(t1)": 1.0})
    >>> plan.actions, round(plan.value, 4)
    ((grab(b1), putin(t1)), 0.731)
    >>> after = planner.predict({"inhand(b1)": 0.5, "tray(t1)": 1.0}, "putin(t1)")
    >>> round(after["inside(b1,t1)"], 4), round(after["inhand(b1)"], 4)
    (0.45, 0.05)
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Protocol, runtime_checkable

import torch

from torchsym.relational.atoms import (
    Atom,
    Literal,
    RelationalError,
    State,
    is_variable,
    objects_of,
    parse_atom,
    parse_literal,
)
from torchsym.relational.rules import NIDRule, RuleSet

__all__ = [
    "PRADA",
    "AtomCountReward",
    "AtomIndex",
    "Belief",
    "GroundRule",
    "PatternReward",
    "Plan",
    "Reward",
    "Rollout",
    "ground_actions",
    "ground_rules",
    "parse_belief",
    "soften_noise",
]

Belief = Mapping[str | Atom, float] | Iterable[str | Atom]
"""A belief: ground atom -> probability (missing atoms: 0), or a set of true atoms."""


class AtomIndex:
    """Column positions of ground atoms in a belief tensor (``N x A``).

    Args:
        atoms: The ground atoms, in column order (duplicates are dropped).

    Example:
        >>> idx = AtomIndex([parse_atom("on(a,b)"), parse_atom("ball(a)")])
        >>> len(idx), idx["ball(a)"], "on(b,a)" in idx
        (2, 1, False)
    """

    def __init__(self, atoms: Iterable[Atom]) -> None:
        self._pos: dict[Atom, int] = {}
        for a in atoms:
            self._pos.setdefault(a, len(self._pos))
        self.atoms: tuple[Atom, ...] = tuple(self._pos)

    def __len__(self) -> int:
        return len(self.atoms)

    def __contains__(self, atom: object) -> bool:
        if isinstance(atom, str):
            atom = parse_atom(atom)
        return atom in self._pos

    def __getitem__(self, atom: Atom | str) -> int:
        return self._pos[parse_atom(atom)]

    def get(self, atom: Atom | str, default: int | None = None) -> int | None:
        """The column of an atom, or ``default`` if it is not indexed."""
        return self._pos.get(parse_atom(atom), default)

    def extended(self, atoms: Iterable[Atom]) -> AtomIndex:
        """This index with further atoms appended (existing columns unchanged)."""
        return AtomIndex(itertools.chain(self.atoms, atoms))


# --------------------------------------------------------------------------- rewards


@runtime_checkable
class Reward(Protocol):
    """A reward on ground states, with its expectation under factored beliefs.

    ``__call__`` is the real reward of a closed-world state; ``expected`` its expectation
    under independent atom marginals, used for planning.
    """

    def __call__(self, state: State) -> float:
        """The reward of a ground state."""
        ...

    def expected(self, beliefs: torch.Tensor, index: AtomIndex) -> torch.Tensor:
        """``N`` expected rewards of ``N x A`` atom beliefs over ``index``."""
        ...


class AtomCountReward:
    """``weight`` times the number of the given ground atoms that are true.

    Args:
        atoms: Ground atoms (``"inside(b1,t2)"``) to count.
        weight: Reward per true atom.

    Example:
        >>> r = AtomCountReward(["inside(b1,t1)", "inside(s1,t2)"])
        >>> r(frozenset({parse_atom("inside(b1,t1)")}))
        1.0
        >>> idx = AtomIndex([parse_atom("inside(b1,t1)"), parse_atom("ball(s1)")])
        >>> r.expected(torch.tensor([[0.25, 1.0], [1.0, 0.0]]), idx)
        tensor([0.2500, 1.0000])
    """

    def __init__(self, atoms: Iterable[str | Atom], weight: float = 1.0) -> None:
        if isinstance(atoms, (str, Atom)):
            atoms = [atoms]
        self.atoms: tuple[Atom, ...] = tuple(dict.fromkeys(parse_atom(a) for a in atoms))
        bad = [a for a in self.atoms if not a.ground]
        if bad:
            raise RelationalError(f"AtomCountReward: atom {bad[0]} has a variable")
        if not math.isfinite(weight):
            raise ValueError(f"AtomCountReward: weight must be finite, got {weight}")
        self.weight = float(weight)

    def __call__(self, state: State) -> float:
        """``weight`` times the number of counted atoms in ``state``."""
        return self.weight * sum(1 for a in self.atoms if a in state)

    def expected(self, beliefs: torch.Tensor, index: AtomIndex) -> torch.Tensor:
        """Expected count (``N``) under ``N x A`` beliefs; unindexed atoms are false."""
        cols = [c for c in (index.get(a) for a in self.atoms) if c is not None]
        if not cols:
            return beliefs.new_zeros(beliefs.shape[0])
        sel = torch.tensor(cols, device=beliefs.device)
        return self.weight * beliefs.index_select(1, sel).sum(1)

    def __repr__(self) -> str:
        return f"AtomCountReward({[str(a) for a in self.atoms]}, weight={self.weight})"


class PatternReward:
    """``weight`` times the number of substitutions under which a pattern holds.

    Variables range injectively over the objects of the state (or the index); every literal
    of ``where`` must hold too. Under a belief the expectation is the sum over substitutions of
    the product of the literal beliefs.

    Args:
        pattern: An atom with variables, e.g. ``"inside(X,Y)"``.
        where: Further literals over the pattern's variables, e.g. ``["ball(X)", "blue(Y)"]``.
        weight: Reward per satisfying substitution.

    Example:
        >>> r = PatternReward("inside(X,Y)", where=["ball(X)", "blue(Y)"])
        >>> s = frozenset(map(parse_atom, ["ball(s1)", "blue(t2)", "inside(s1,t2)", "box(b1)",
        ...                                "inside(b1,t2)"]))
        >>> r(s)
        1.0
    """

    def __init__(
        self, pattern: str | Atom, where: Iterable[str | Literal] = (), weight: float = 1.0
    ) -> None:
        self.pattern = parse_atom(pattern)
        self.where: tuple[Literal, ...] = tuple(parse_literal(w) for w in where)
        self.variables: tuple[str, ...] = tuple(
            dict.fromkeys(
                v
                for a in (self.pattern, *(w.atom for w in self.where))
                for v in a.args
                if is_variable(v)
            )
        )
        pv = set(v for v in self.pattern.args if is_variable(v))
        extra = [v for v in self.variables if v not in pv]
        if extra:
            raise RelationalError(
                f"PatternReward: variable {extra[0]} of 'where' is not in the pattern "
                f"{self.pattern}"
            )
        self.weight = float(weight)
        self._memo: tuple[AtomIndex, torch.Tensor, torch.Tensor, torch.Tensor] | None = None

    def _substitutions(self, objects: Iterable[str]) -> Iterable[dict[str, str]]:
        objs = sorted(set(objects))
        for combo in itertools.permutations(objs, len(self.variables)):
            yield dict(zip(self.variables, combo, strict=True))

    def __call__(self, state: State) -> float:
        """``weight`` times the number of satisfying substitutions in ``state``."""
        n = 0
        for sigma in self._substitutions(objects_of(state)):
            if self.pattern.substitute(sigma) in state and all(
                w.substitute(sigma).holds(state) for w in self.where
            ):
                n += 1
        return self.weight * n

    def expected(self, beliefs: torch.Tensor, index: AtomIndex) -> torch.Tensor:
        """Expected number of satisfying substitutions (``N``) under ``N x A`` beliefs."""
        if self._memo is None or self._memo[0] is not index:
            rows: list[list[tuple[int, bool]]] = []
            for sigma in self._substitutions(objects_of(index.atoms)):
                c = index.get(self.pattern.substitute(sigma))
                if c is None:
                    continue
                row = [(c, True)]
                ok = True
                for w in self.where:
                    cw = index.get(w.atom.substitute(sigma))
                    if cw is None:
                        if w.positive:
                            ok = False
                            break
                        continue
                    row.append((cw, w.positive))
                if ok:
                    rows.append(row)
            width = max((len(r) for r in rows), default=1)
            cols = torch.zeros(len(rows), width, dtype=torch.long)
            neg = torch.zeros(len(rows), width)
            pad = torch.zeros(len(rows), width, dtype=torch.bool)
            for i, r in enumerate(rows):
                for j, (c, pos) in enumerate(r):
                    cols[i, j], neg[i, j] = c, 0.0 if pos else 1.0
                pad[i, len(r) :] = True
            self._memo = (index, cols, neg, pad)
        _, cols, neg, pad = self._memo
        if cols.shape[0] == 0:
            return beliefs.new_zeros(beliefs.shape[0])
        cols, neg, pad = (t.to(beliefs.device) for t in (cols, neg, pad))
        lit = beliefs[:, cols]  # N x rows x width
        lit = neg.to(lit.dtype) + (1.0 - 2.0 * neg.to(lit.dtype)) * lit
        lit = lit.masked_fill(pad, 1.0)
        return self.weight * lit.prod(-1).sum(-1)


# --------------------------------------------------------------------------- grounding


@dataclasses.dataclass(frozen=True)
class GroundRule:
    """One NID rule under one substitution of its action and deictic variables.

    Attributes:
        action: The ground action.
        rule: The (non-default) rule it grounds.
        rule_id: Position of ``rule`` in ``RuleSet.rules``.
        sigma: The substitution (action variables and deictic references), as sorted pairs.
        context: Ground context literals (universally quantified negations expanded).
        outcomes: Ground outcomes (literal changes).
        probabilities: One per outcome (as in the rule, before any softening).
        noise: The noise probability.
    """

    action: Atom
    rule: NIDRule
    rule_id: int
    sigma: tuple[tuple[str, str], ...]
    context: tuple[Literal, ...]
    outcomes: tuple[tuple[Literal, ...], ...]
    probabilities: tuple[float, ...]
    noise: float


def soften_noise(
    probabilities: Sequence[float], noise: float, softener: float
) -> tuple[tuple[float, ...], float]:
    """Scale the noise probability by ``softener`` and renormalise.

    Args:
        probabilities: The outcome probabilities.
        noise: The noise probability.
        softener: Factor in ``[0, 1]`` for the noise mass.

    Returns:
        The renormalised outcome probabilities and noise probability (unchanged when all the
        mass is noise).

    Example:
        >>> probs, noise = soften_noise([0.6, 0.2], 0.2, 0.5)
        >>> [round(p, 4) for p in probs], round(noise, 4)
        ([0.6667, 0.2222], 0.1111)
    """
    z = sum(probabilities) + softener * noise
    if z <= 0.0:
        return tuple(float(p) for p in probabilities), float(noise)
    return tuple(p / z for p in probabilities), softener * noise / z


def _action_signatures(rules: RuleSet) -> list[tuple[str, int]]:
    sigs = {(r.action.predicate, r.action.arity) for r in rules.rules}
    sigs |= {(r.action.predicate, r.action.arity) for r in rules.defaults.values()}
    return sorted(sigs)


def ground_actions(rules: RuleSet, objects: Iterable[str]) -> list[Atom]:
    """Every ground action of the rules' action predicates over distinct objects.

    Args:
        rules: The rule set (its non-default rules and default rules name the predicates).
        objects: The objects.

    Returns:
        Ground actions, sorted by predicate and arguments.

    Example:
        >>> from torchsym.relational.rules import parse_rules
        >>> ground_actions(parse_rules("grab(X): clear(X) -> 1.0: inhand(X)"), ["b", "a"])
        [grab(a), grab(b)]
    """
    objs = sorted(set(objects))
    return [
        Atom(pred, combo)
        for pred, arity in _action_signatures(rules)
        for combo in itertools.permutations(objs, arity)
    ]


def ground_rules(
    rules: RuleSet, objects: Iterable[str], actions: Iterable[Atom | str]
) -> list[GroundRule]:
    """Ground the non-default rules for the given ground actions.

    For every ground action and every non-default rule of its predicate, one ground rule per
    injective substitution of the deictic references by objects distinct from the action's
    arguments. Negated literals with free (universally quantified) variables are expanded over
    the objects not bound by the substitution. Ground rules whose context contains a literal
    and its negation are dropped (their context never holds).

    Args:
        rules: The rule set.
        objects: The domain.
        actions: Ground actions.

    Returns:
        The ground rules, ordered by action, rule and substitution.

    Raises:
        RelationalError: If an action is not ground.
    """
    objs = sorted(set(objects))
    out: list[GroundRule] = []
    for act in actions:
        action = parse_atom(act)
        if not action.ground:
            raise RelationalError(f"PRADA: action {action} has a variable")
        for rule_id, rule in enumerate(rules.rules):
            base = rule.unify(action)
            if base is None:
                continue
            refs = rule.references
            free_objs = [o for o in objs if o not in base.values()]
            for combo in itertools.permutations(free_objs, len(refs)):
                sigma = {**base, **dict(zip(refs, combo, strict=True))}
                context = _ground_context(rule, sigma, objs)
                if context is None:
                    continue
                outcomes = tuple(tuple(lit.substitute(sigma) for lit in o) for o in rule.outcomes)
                out.append(
                    GroundRule(
                        action,
                        rule,
                        rule_id,
                        tuple(sorted(sigma.items())),
                        context,
                        outcomes,
                        rule.probabilities,
                        rule.noise,
                    )
                )
    return out


def _ground_context(
    rule: NIDRule, sigma: Mapping[str, str], objs: Sequence[str]
) -> tuple[Literal, ...] | None:
    used = set(sigma.values())
    lits: dict[Literal, None] = {}
    for lit in rule.context:
        g = lit.substitute(sigma)
        free = sorted({a for a in g.atom.args if is_variable(a)})
        if not free:
            lits.setdefault(g, None)
            continue
        # Only negated literals have free variables here (positive ones are references).
        cands = [o for o in objs if o not in used]
        for combo in itertools.permutations(cands, len(free)):
            lits.setdefault(g.substitute(dict(zip(free, combo, strict=True))), None)
    if any(lit.negated() in lits for lit in lits):
        return None
    return tuple(lits)


def _effects(
    outcomes: Sequence[Sequence[Literal]], probabilities: Sequence[float]
) -> dict[Atom, tuple[float, float]]:
    """Atom -> (P(an outcome changes it), P(an outcome makes it true))."""
    eff: dict[Atom, list[float]] = {}
    for o, p in zip(outcomes, probabilities, strict=True):
        add = {lit.atom for lit in o if lit.positive}
        rem = {lit.atom for lit in o if not lit.positive} - add  # as apply_outcome
        for a in add:
            e = eff.setdefault(a, [0.0, 0.0])
            e[0] += p
            e[1] += p
        for a in rem:
            eff.setdefault(a, [0.0, 0.0])[0] += p
    return {a: (t, s) for a, (t, s) in eff.items()}


# --------------------------------------------------------------------------- compilation


@dataclasses.dataclass
class _Compiled:
    """Tensors of one grounding; belief column 0 is the constant 1, atom ``i`` is ``i + 1``."""

    index: AtomIndex
    actions: tuple[Atom, ...]
    ground: list[GroundRule]
    n_cols: int  # A0 + 1 belief columns the rules refer to
    ctx_cols: list[torch.Tensor]  # per bucket R_b x L_b long into [b | 1 - b] (2 * n_cols)
    layout: torch.Tensor  # G x J x S long into rules (R: padding)
    slot_atom: torch.Tensor  # R+1 x M long
    slot_cmask: torch.Tensor  # R+1 x M: 1 if the atom is in the context
    slot_cval: torch.Tensor  # R+1 x M: its value there (1 positive, 0 negated)
    slot_t: torch.Tensor  # R+1 x M: P(an outcome changes the atom)
    slot_s: torch.Tensor  # R+1 x M: P(an outcome makes it true)
    def_atom: torch.Tensor  # G x D long: atoms changed by the default rule's outcomes
    def_t: torch.Tensor  # G x D
    def_s: torch.Tensor  # G x D


def _compile(
    rules: RuleSet,
    objects: Sequence[str],
    actions: Sequence[Atom],
    softener: float,
    extra_atoms: Iterable[Atom],
    device: torch.device,
    dtype: torch.dtype,
) -> _Compiled:
    # Ground rules sorted by context width, so each width is one dense block of literals.
    ground = sorted(ground_rules(rules, objects, actions), key=lambda g: _bucket(len(g.context)))
    defaults = []
    for a in actions:
        d = rules.default_for(a)
        sigma = d.unify(a) or {}
        probs, _ = soften_noise(d.probabilities, d.noise, softener)
        outs = [[lit.substitute(sigma) for lit in o] for o in d.outcomes]
        defaults.append({k: v for k, v in _effects(outs, probs).items() if v[0] > 0.0})
    atoms: dict[Atom, None] = {}
    effects = []
    for g in ground:
        for lit in g.context:
            atoms.setdefault(lit.atom, None)
        probs, _ = soften_noise(g.probabilities, g.noise, softener)
        eff = {k: v for k, v in _effects(g.outcomes, probs).items() if v[0] > 0.0}
        effects.append(eff)
        for a in eff:
            atoms.setdefault(a, None)
    for d in defaults:
        for a in d:
            atoms.setdefault(a, None)
    for a in extra_atoms:
        atoms.setdefault(a, None)
    index = AtomIndex(sorted(atoms))

    def col(a: Atom) -> int:
        return index[a] + 1

    n_rules = len(ground)
    n_cols = len(index) + 1
    ctx_rows: dict[int, list[list[int]]] = {}
    slots: list[list[tuple[int, float, float, float, float]]] = []
    for g, eff in zip(ground, effects, strict=True):
        cols = [col(lit.atom) + (0 if lit.positive else n_cols) for lit in g.context]
        width = _bucket(len(cols))
        ctx_rows.setdefault(width, []).append(cols + [0] * (width - len(cols)))  # 0: true
        row: dict[int, list[float]] = {}
        for lit in g.context:
            c = col(lit.atom)
            if lit.atom in eff:  # only atoms an outcome changes need a slot
                row[c] = [1.0, 1.0 if lit.positive else 0.0, 0.0, 0.0]
        for a, (t, s) in eff.items():
            row.setdefault(col(a), [0.0, 0.0, 0.0, 0.0])[2:] = [t, s]
        slots.append([(c, *v) for c, v in row.items()])  # type: ignore[misc]
    m = max([1, *(len(s) for s in slots)])
    slot = torch.zeros(5, n_rules + 1, m, dtype=torch.float64)
    for r, row in enumerate(slots):
        for j, vals in enumerate(row):
            slot[:, r, j] = torch.tensor(vals, dtype=torch.float64)

    # Layout: action -> its rules (J) -> substitutions (S).
    groups: dict[tuple[int, int], list[int]] = {}
    act_pos = {a: i for i, a in enumerate(actions)}
    for r, g in enumerate(ground):
        groups.setdefault((act_pos[g.action], g.rule_id), []).append(r)
    per_action: list[list[list[int]]] = [[] for _ in actions]
    for (ai, _), rs in sorted(groups.items()):
        per_action[ai].append(rs)
    jmax = max([1, *(len(p) for p in per_action)])
    smax = max([1, *(len(rs) for p in per_action for rs in p)])
    layout = torch.full((len(actions), jmax, smax), n_rules, dtype=torch.long)
    for ai, p in enumerate(per_action):
        for j, rs in enumerate(p):
            layout[ai, j, : len(rs)] = torch.tensor(rs, dtype=torch.long)

    dmax = max([1, *(len(d) for d in defaults)])
    def_atom = torch.zeros(len(actions), dmax, dtype=torch.long)
    def_ts = torch.zeros(2, len(actions), dmax, dtype=torch.float64)
    for ai, d in enumerate(defaults):
        for j, (a, (t, s)) in enumerate(sorted(d.items())):
            def_atom[ai, j] = col(a)
            def_ts[:, ai, j] = torch.tensor([t, s], dtype=torch.float64)

    def f(t: torch.Tensor) -> torch.Tensor:
        return t.to(device=device, dtype=dtype)

    return _Compiled(
        index=index,
        actions=tuple(actions),
        ground=ground,
        n_cols=n_cols,
        ctx_cols=[
            torch.tensor(ctx_rows[w], dtype=torch.long, device=device) for w in sorted(ctx_rows)
        ],
        layout=layout.to(device),
        slot_atom=slot[0].long().to(device),
        slot_cmask=f(slot[1]),
        slot_cval=f(slot[2]),
        slot_t=f(slot[3]),
        slot_s=f(slot[4]),
        def_atom=def_atom.to(device),
        def_t=f(def_ts[0]),
        def_s=f(def_ts[1]),
    )


def _bucket(width: int) -> int:
    """The padded context width of a bucket: exact (ground rules of one rule share it)."""
    return max(1, width)


def _exclusive_prod(q: torch.Tensor) -> torch.Tensor:
    """``out[..., k] = prod_{j != k} q[..., j]`` without division (exact with zeros)."""
    ones = torch.ones_like(q[..., :1])
    left = torch.cat([ones, q[..., :-1]], -1).cumprod(-1)
    right = torch.cat([ones, q.flip(-1)[..., :-1]], -1).cumprod(-1).flip(-1)
    return left * right


def _applicability(c: _Compiled, b: torch.Tensor) -> torch.Tensor:
    """``N x G x J x S``: P(ground rule applies) for every action, from ``N x (A+1)`` beliefs."""
    n = b.shape[0]
    base = b[:, : c.n_cols]
    lp = torch.cat([base, 1.0 - base], 1)  # N x 2(A0+1): P(literal) for both signs
    pctx = torch.cat(
        [
            *(lp.index_select(1, cc.reshape(-1)).view(n, *cc.shape).prod(-1) for cc in c.ctx_cols),
            b.new_zeros(n, 1),  # the padding rule never applies
        ],
        1,
    )  # N x (R+1)
    p = pctx.index_select(1, c.layout.reshape(-1)).view(n, *c.layout.shape)
    unique = p * _exclusive_prod(1.0 - p)  # the deictic binding is the only one
    cover = unique.sum(-1)  # N x G x J: the rule covers
    return unique * _exclusive_prod(1.0 - cover).unsqueeze(-1)


def _transition(
    c: _Compiled, b: torch.Tensor, papply: torch.Tensor, act: torch.Tensor
) -> torch.Tensor:
    """Factored-frontier step: next ``N x (A+1)`` beliefs after actions ``act`` (``N``)."""
    n = b.shape[0]
    rows = torch.arange(n, device=b.device)
    pk = papply[rows, act].reshape(n, -1)  # N x K
    rid = c.layout[act].reshape(n, -1)  # N x K
    ptot = pk.sum(1)
    pdef = (1.0 - ptot).clamp_min(0.0)
    sa = c.slot_atom[rid].reshape(n, -1)  # N x K*M
    m = c.slot_atom.shape[1]
    pe = pk.repeat_interleave(m, dim=1)
    cmask = c.slot_cmask[rid].reshape(n, -1)
    cval = c.slot_cval[rid].reshape(n, -1)
    t = c.slot_t[rid].reshape(n, -1)
    s = c.slot_s[rid].reshape(n, -1)
    bs = b.gather(1, sa)
    cond = bs + cmask * (cval - bs)  # belief given the context holds
    x = b * ptot.unsqueeze(1)  # sum_g P(g) c_gi
    x = x.scatter_add(1, sa, pe * cmask * (cval - bs))
    y = x.scatter_add(1, sa, pe * (s - cond * t))  # sum_g P(g) P(i | g)
    resid = torch.minimum((b - x).clamp_min(0.0), pdef.unsqueeze(1))
    out = y + resid
    da = c.def_atom[act]
    out = out.scatter_add(
        1, da, pdef.unsqueeze(1) * c.def_s[act] - resid.gather(1, da) * c.def_t[act]
    )
    out = out.clamp(0.0, 1.0)
    out[:, 0] = 1.0
    return out


# --------------------------------------------------------------------------- beliefs


def parse_belief(belief: Belief, where: str = "belief") -> dict[Atom, float]:
    """Atom -> probability from a mapping or a set of true atoms.

    Args:
        belief: ``{atom: p}`` (str or :class:`Atom` keys) or an iterable of true atoms.
        where: For error messages.

    Returns:
        Ground atom -> probability in ``[0, 1]``.

    Raises:
        ValueError: If a probability is not a number in ``[0, 1]`` (names the atom), or an
            atom is malformed or not ground.

    Example:
        >>> parse_belief({"inside(b1,t2)": 0.7, "ball(b1)": 1})
        {inside(b1,t2): 0.7, ball(b1): 1.0}
    """
    items: Iterable[tuple[str | Atom, object]]
    if isinstance(belief, str):
        raise RelationalError(f"{where}: expected a mapping or a set of atoms, got {belief!r}")
    items = belief.items() if isinstance(belief, Mapping) else ((a, 1.0) for a in belief)
    out: dict[Atom, float] = {}
    for key, value in items:
        atom = parse_atom(key, where)
        if not atom.ground:
            raise RelationalError(f"{where}: atom {atom} has a variable")
        try:
            p = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise ValueError(f"{where}: probability of {atom} is not a number: {value!r}") from None
        if not (0.0 <= p <= 1.0):  # also NaN
            raise ValueError(f"{where}: probability of {atom} must be in [0, 1], got {p}")
        if atom in out and out[atom] != p:
            raise ValueError(f"{where}: {atom} given twice ({out[atom]} and {p})")
        out[atom] = p
    return out


# --------------------------------------------------------------------------- planner


@dataclasses.dataclass(frozen=True)
class Plan:
    """The best sampled action sequence.

    Attributes:
        actions: The ground actions (``horizon`` of them).
        value: Its value, ``sum_t discount^t E[reward(s_t)]``.
    """

    actions: tuple[Atom, ...]
    value: float

    @property
    def first(self) -> Atom:
        """The action to execute now."""
        return self.actions[0]


@dataclasses.dataclass(frozen=True)
class Rollout:
    """All sampled sequences of one planning call.

    Attributes:
        actions: The ground actions (``G``), in the column order of ``choices``.
        choices: ``N x H`` indices into ``actions``.
        values: ``N`` sequence values.
        rewards: ``N x H`` expected rewards after each action (undiscounted).
    """

    actions: tuple[Atom, ...]
    choices: torch.Tensor
    values: torch.Tensor
    rewards: torch.Tensor

    def sequence(self, i: int) -> tuple[Atom, ...]:
        """The ``i``-th sampled action sequence."""
        return tuple(self.actions[int(k)] for k in self.choices[i])


class PRADA:
    """The PRADA planner (see the module docstring for the algorithm and its approximations).

    Args:
        rules: The NID rules (with one default rule per action).
        reward: The reward (:class:`Reward`): its ``expected`` is used for planning.
        horizon: Length ``H`` of the sampled action sequences.
        samples: Number ``N`` of sampled sequences.
        discount: Discount factor in ``(0, 1]``.
        noise_softener: Factor in ``[0, 1]`` for the noise outcomes' mass (1: as learned).
        default_weight: Floor of an action's sampling weight (its probability that a
            non-default rule applies), so default-only actions are still tried.
        seed: Seed of the planner's random generator (the calls advance it).
        device: Where to compute (default: CPU).
        dtype: Floating type of the beliefs (default ``float32``).

    Raises:
        ValueError: On invalid parameters.
    """

    def __init__(
        self,
        rules: RuleSet,
        reward: Reward,
        *,
        horizon: int = 5,
        samples: int = 3000,
        discount: float = 0.95,
        noise_softener: float = 1.0,
        default_weight: float = 0.01,
        seed: int = 0,
        device: torch.device | str | None = None,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        if not isinstance(rules, RuleSet):
            raise TypeError(f"PRADA: rules must be a RuleSet, got {type(rules).__name__}")
        if not callable(getattr(reward, "expected", None)):
            raise TypeError("PRADA: reward needs an 'expected(beliefs, index)' method")
        if int(horizon) != horizon or horizon < 1:
            raise ValueError(f"PRADA: horizon must be a positive integer, got {horizon}")
        if int(samples) != samples or samples < 1:
            raise ValueError(f"PRADA: samples must be a positive integer, got {samples}")
        if not 0.0 < discount <= 1.0:
            raise ValueError(f"PRADA: discount must be in (0, 1], got {discount}")
        if not 0.0 <= noise_softener <= 1.0:
            raise ValueError(f"PRADA: noise_softener must be in [0, 1], got {noise_softener}")
        if not 0.0 < default_weight <= 1.0:
            raise ValueError(f"PRADA: default_weight must be in (0, 1], got {default_weight}")
        if not dtype.is_floating_point:
            raise ValueError(f"PRADA: dtype must be a floating type, got {dtype}")
        self.rules = rules
        self.reward = reward
        self.horizon = int(horizon)
        self.samples = int(samples)
        self.discount = float(discount)
        self.noise_softener = float(noise_softener)
        self.default_weight = float(default_weight)
        self.device = torch.device("cpu" if device is None else device)
        self.dtype = dtype
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(int(seed))
        self._cache: dict[tuple[tuple[str, ...], tuple[Atom, ...]], _Compiled] = {}

    # -- setup

    def _setup(
        self,
        belief: Belief,
        objects: Iterable[str] | None,
        actions: Iterable[Atom | str] | None,
    ) -> tuple[_Compiled, AtomIndex, torch.Tensor]:
        b = parse_belief(belief)
        if objects is None:
            objs = set(objects_of(b))
            if actions is not None:
                actions = list(actions)
                objs |= objects_of(parse_atom(a) for a in actions)
        else:
            if isinstance(objects, str):
                raise ValueError(f"PRADA: objects must be a collection, got {objects!r}")
            objs = set(objects)
        objects_t = tuple(sorted(objs))
        acts = self._actions(objects_t, actions)
        key = (objects_t, acts)
        comp = self._cache.get(key)
        if comp is None:
            extra = getattr(self.reward, "atoms", ())
            extra = [parse_atom(a) for a in (extra if not callable(extra) else ())]
            comp = _compile(
                self.rules,
                objects_t,
                acts,
                self.noise_softener,
                [a for a in extra if a.ground],
                self.device,
                self.dtype,
            )
            if len(self._cache) >= 16:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = comp
        missing = [a for a in b if a not in comp.index]
        index = comp.index.extended(missing) if missing else comp.index
        b0 = torch.zeros(len(index) + 1, dtype=torch.float64)
        b0[0] = 1.0
        if b:
            cols = torch.tensor([index[a] + 1 for a in b], dtype=torch.long)
            b0[cols] = torch.tensor(list(b.values()), dtype=torch.float64)
        return comp, index, b0.to(device=self.device, dtype=self.dtype)

    def _actions(
        self, objects: tuple[str, ...], actions: Iterable[Atom | str] | None
    ) -> tuple[Atom, ...]:
        if actions is None:
            out = ground_actions(self.rules, objects)
        else:
            if isinstance(actions, (str, Atom)):
                actions = [actions]
            out = []
            for a in actions:
                atom = parse_atom(a, "PRADA action")
                if atom.ground:
                    out.append(atom)
                else:  # a pattern such as grab(X): all its groundings
                    vars_ = sorted({v for v in atom.args if is_variable(v)})
                    free = [o for o in objects if o not in atom.args]
                    for combo in itertools.permutations(free, len(vars_)):
                        out.append(atom.substitute(dict(zip(vars_, combo, strict=True))))
            out = [a for a in dict.fromkeys(out) if len(set(a.args)) == len(a.args)]
        if not out:
            raise ValueError(
                "PRADA: no actions to plan with (no action predicates in the rules, no objects "
                "for them, or an empty 'actions')"
            )
        return tuple(out)

    # -- public

    def rollout(
        self,
        belief: Belief,
        objects: Iterable[str] | None = None,
        actions: Iterable[Atom | str] | None = None,
        *,
        uniforms: torch.Tensor | None = None,
    ) -> Rollout:
        """Sample ``N`` action sequences from a belief and evaluate them.

        Args:
            belief: Atom -> probability (closed world), or a set of true atoms.
            objects: The domain (default: the objects of the belief and of ``actions``).
            actions: Ground actions, or patterns like ``grab(X)`` (default: every ground action
                of the rules' action predicates).
            uniforms: Optional ``N x H`` draws in ``[0, 1)``; action ``t`` of sequence ``n`` is
                then the inverse of the weights' cumulative distribution at
                ``uniforms[n, t]`` instead of a ``torch.multinomial`` draw (for testing).

        Returns:
            The sampled sequences, their values and expected rewards.

        Raises:
            ValueError: On a bad belief or when there are no actions.
        """
        comp, index, b0 = self._setup(belief, objects, actions)
        n, h = self.samples, self.horizon
        if uniforms is not None:
            n = uniforms.shape[0]
            if uniforms.shape != (n, h):
                raise ValueError(f"PRADA: uniforms must be N x {h}, got {tuple(uniforms.shape)}")
            uniforms = uniforms.to(device=self.device, dtype=torch.float64)
        b = b0.unsqueeze(0).expand(n, -1).contiguous()
        choices = torch.empty(n, h, dtype=torch.long, device=self.device)
        rewards = torch.empty(n, h, dtype=self.dtype, device=self.device)
        for t in range(h):
            papply = _applicability(comp, b)
            w = papply.sum((-1, -2)).clamp_min(self.default_weight)  # N x G
            if uniforms is None:
                act = torch.multinomial(w, 1, generator=self.generator).squeeze(1)
            else:
                cdf = w.double().cumsum(1)
                cdf = cdf / cdf[:, -1:]
                act = torch.searchsorted(cdf, uniforms[:, t : t + 1].contiguous(), right=True)
                act = act.squeeze(1)
                act = act.clamp_max(w.shape[1] - 1)
            choices[:, t] = act
            b = _transition(comp, b, papply, act)
            rewards[:, t] = self.reward.expected(b[:, 1:], index)
        disc = self.discount ** torch.arange(1, h + 1, device=self.device, dtype=self.dtype)
        return Rollout(comp.actions, choices, (rewards * disc).sum(1), rewards)

    def plan_sequence(
        self,
        belief: Belief,
        objects: Iterable[str] | None = None,
        actions: Iterable[Atom | str] | None = None,
    ) -> Plan:
        """The best of ``samples`` sampled action sequences (arguments as :meth:`rollout`).

        Raises:
            ValueError: On a bad belief or when there are no actions.
        """
        r = self.rollout(belief, objects, actions)
        best = int(torch.argmax(r.values))
        return Plan(r.sequence(best), float(r.values[best]))

    def plan(
        self,
        belief: Belief,
        objects: Iterable[str] | None = None,
        actions: Iterable[Atom | str] | None = None,
    ) -> Atom:
        """The first action of the best sampled sequence (arguments as :meth:`rollout`).

        Raises:
            ValueError: On a bad belief or when there are no actions.
        """
        return self.plan_sequence(belief, objects, actions).first

    def predict(
        self,
        belief: Belief,
        action: Atom | str,
        objects: Iterable[str] | None = None,
    ) -> dict[Atom | str, float]:
        """One factored-frontier step: the atom beliefs after ``action``.

        Args:
            belief: Atom -> probability, or a set of true atoms.
            action: A ground action.
            objects: The domain (default: the objects of the belief and the action).

        Returns:
            Every indexed atom -> its probability after the action (look up by :class:`Atom`
            or by its string).
        """
        act = parse_atom(action, "PRADA action")
        comp, index, b0 = self._setup(belief, objects, [act])
        b = b0.unsqueeze(0)
        papply = _applicability(comp, b)
        b = _transition(comp, b, papply, torch.zeros(1, dtype=torch.long, device=self.device))
        vals = b[0, 1:].double().cpu().tolist()
        return _AtomDict(zip(index.atoms, vals, strict=True))


class _AtomDict(dict):  # type: ignore[type-arg]
    """A dict keyed by :class:`Atom` that also accepts atom strings."""

    def __getitem__(self, key: object) -> float:
        return super().__getitem__(parse_atom(key) if isinstance(key, str) else key)

    def get(self, key: object, default: float | None = None) -> float | None:  # type: ignore[override]
        return super().get(parse_atom(key) if isinstance(key, str) else key, default)
