"""The compiled tensor representation of a grounding (one object set and action set).

:func:`compile_rules` grounds the rules (:mod:`~torchsym.relational.prada.grounding`) and packs
them into index and value tensors (:class:`CompiledRules`) over an
:class:`~torchsym.relational.prada.belief.AtomIndex`: the context literals of every ground rule
(bucketed by width), the layout action -> rule -> substitution, and per ground rule the atoms its
outcomes change with ``P(changed)`` and ``P(made true)``. Belief column 0 is the constant 1 and
atom ``i`` is column ``i + 1``; the factored-frontier step
(:mod:`~torchsym.relational.prada.frontier`) works on these tensors only.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence

import torch

from torchsym.relational.atoms import Atom
from torchsym.relational.prada.belief import AtomIndex
from torchsym.relational.prada.grounding import (
    GroundRule,
    ground_rules,
    outcome_effects,
    soften_noise,
)
from torchsym.relational.rules import RuleSet

__all__ = ["CompiledRules", "compile_rules"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class CompiledRules:
    """The tensors of one grounding; belief column 0 is the constant 1, atom ``i`` is ``i + 1``.

    Shapes: ``G`` ground actions, ``R`` ground rules (row ``R`` of the per-rule tensors is a
    padding rule that never applies), ``J`` rules per action and ``S`` substitutions per rule
    at most, ``M`` atoms a ground rule's outcomes change at most, ``D`` atoms a default rule's
    outcomes change at most, ``A0`` indexed atoms.

    Attributes:
        index: The indexed ground atoms (belief column ``index[a] + 1``).
        actions: The ground actions (``G``).
        ground: The ground rules (``R``), sorted by context width.
        n_cols: ``A0 + 1`` belief columns the rules refer to.
        ctx_cols: Per context width, ``R_b x L_b`` columns into ``[b | 1 - b]`` (``2 n_cols``
            wide; column 0, the constant 1, pads).
        layout: ``G x J x S`` ground rule indices (``R``: padding).
        slot_atom: ``R+1 x M`` belief columns of the atoms the outcomes change.
        slot_cmask: ``R+1 x M``: 1 if the atom is in the context.
        slot_cval: ``R+1 x M``: its value there (1 positive, 0 negated).
        slot_t: ``R+1 x M``: P(an outcome changes the atom).
        slot_s: ``R+1 x M``: P(an outcome makes it true).
        def_atom: ``G x D`` belief columns of the atoms the default rule's outcomes change.
        def_t: ``G x D``: P(a default outcome changes the atom).
        def_s: ``G x D``: P(a default outcome makes it true).
    """

    index: AtomIndex
    actions: tuple[Atom, ...]
    ground: list[GroundRule]
    n_cols: int
    ctx_cols: list[torch.Tensor]
    layout: torch.Tensor
    slot_atom: torch.Tensor
    slot_cmask: torch.Tensor
    slot_cval: torch.Tensor
    slot_t: torch.Tensor
    slot_s: torch.Tensor
    def_atom: torch.Tensor
    def_t: torch.Tensor
    def_s: torch.Tensor


def compile_rules(
    rules: RuleSet,
    objects: Sequence[str],
    actions: Sequence[Atom],
    softener: float,
    extra_atoms: Iterable[Atom],
    device: torch.device,
    dtype: torch.dtype,
) -> CompiledRules:
    """Ground the rules for the actions and pack them into tensors.

    Args:
        rules: The NID rules (with the actions' default rules).
        objects: The domain.
        actions: The ground actions (``G``), in column order.
        softener: The noise softener (:func:`~torchsym.relational.prada.grounding.soften_noise`).
        extra_atoms: Ground atoms to index although no rule mentions them (the reward's).
        device: Where the tensors live.
        dtype: Floating type of the probability tensors.

    Returns:
        The compiled grounding.
    """
    # Ground rules sorted by context width, so each width is one dense block of literals.
    ground = sorted(ground_rules(rules, objects, actions), key=lambda g: _bucket(len(g.context)))
    defaults = []
    for a in actions:
        d = rules.default_for(a)
        sigma = d.unify(a) or {}
        probs, _ = soften_noise(d.probabilities, d.noise, softener)
        outs = [[lit.substitute(sigma) for lit in o] for o in d.outcomes]
        defaults.append({k: v for k, v in outcome_effects(outs, probs).items() if v[0] > 0.0})
    atoms: dict[Atom, None] = {}
    effects = []
    for g in ground:
        for lit in g.context:
            atoms.setdefault(lit.atom, None)
        probs, _ = soften_noise(g.probabilities, g.noise, softener)
        eff = {k: v for k, v in outcome_effects(g.outcomes, probs).items() if v[0] > 0.0}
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

    return CompiledRules(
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
