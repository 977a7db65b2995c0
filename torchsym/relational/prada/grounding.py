"""Grounding NID rules for planning: ground actions, ground rules and their effects.

Every ground action (an action predicate over distinct objects, :func:`ground_actions`) and every
non-default rule for it give one :class:`GroundRule` per substitution of the deictic references
(:func:`ground_rules`); negated literals over universally quantified variables are expanded over
the objects (``-inhand(Y)`` becomes ``-inhand(o)`` for every other object ``o``). The *noise
softener* scales a rule's noise probability at planning time (:func:`soften_noise`).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Iterable, Mapping, Sequence

from torchsym.errors import RelationalError
from torchsym.relational.atoms import Atom, Literal, is_variable, parse_atom
from torchsym.relational.rules import NIDRule, RuleSet

__all__ = ["GroundRule", "ground_actions", "ground_rules", "outcome_effects", "soften_noise"]


@dataclasses.dataclass(frozen=True, kw_only=True)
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
                        action=action,
                        rule=rule,
                        rule_id=rule_id,
                        sigma=tuple(sorted(sigma.items())),
                        context=context,
                        outcomes=outcomes,
                        probabilities=rule.probabilities,
                        noise=rule.noise,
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


def outcome_effects(
    outcomes: Sequence[Sequence[Literal]], probabilities: Sequence[float]
) -> dict[Atom, tuple[float, float]]:
    """Atom -> (P(an outcome changes it), P(an outcome makes it true)).

    Args:
        outcomes: Ground outcomes (literal changes; an atom both added and removed is added, as
            :func:`~torchsym.relational.rules.apply_outcome`).
        probabilities: One per outcome.

    Returns:
        The atoms some outcome mentions, with their two probabilities.

    Example:
        >>> from torchsym.relational.atoms import parse_literal
        >>> outcome_effects([[parse_literal("inhand(a)"), parse_literal("-on(a,b)")]], [0.9])
        {inhand(a): (0.9, 0.9), on(a,b): (0.9, 0.0)}
    """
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
