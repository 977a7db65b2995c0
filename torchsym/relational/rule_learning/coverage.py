"""Which examples a candidate rule covers: fast context matching and bit masks.

The learner evaluates thousands of candidate contexts on the same examples of one action, so a
context is compiled once (:func:`compile_context`: positive literals ordered for matching, then
the negated ones) and matched against an :class:`Example` (the transition with its atoms indexed
by predicate) by :func:`unique_substitution`. That is exactly
:meth:`~torchsym.relational.rules.NIDRule.substitution`: the unique injective substitution of the
deictic references under which the context holds, else ``None``.

:class:`Coverage` holds the examples of one action and caches, per context, the bit mask of the
examples it covers (bit ``i`` for example ``i``) and their substitutions; the helpers below
(:func:`references`, :func:`fresh_variable`, :func:`canon`, :func:`bits`) are the vocabulary the
search operators and the scoring share.

Example:
    >>> from torchsym.relational.atoms import parse_literal, parse_transition
    >>> t = parse_transition((["inhand(b)", "box(c)"], "puton(c)", ["on(b,c)"]))
    >>> ctx = canon(map(parse_literal, ["inhand(Y)", "box(X)"]))
    >>> unique_substitution(compile_context(ctx, ("X",)), Example(t, ("X",)))
    {'X': 'c', 'Y': 'b'}
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence

from torchsym.relational.atoms import Atom, Literal, Transition, is_variable

__all__ = [
    "CompiledContext",
    "Context",
    "Coverage",
    "Example",
    "bits",
    "canon",
    "compile_context",
    "fresh_variable",
    "negatives_hold",
    "references",
    "unique_substitution",
]

Context = tuple[Literal, ...]
"""A rule context: literals in canonical (sorted) order."""

_FRESH = ("Y", "Z", "U", "V", "W", "T", "S", "R", "Q")


class Example:
    """One transition of an action, with the indices the search needs.

    Args:
        t: The transition.
        action_vars: The learner's variables for the action's arguments (``("X",)``).

    Attributes:
        state: True atoms before the action.
        next_state: True atoms after it.
        dplus: Atoms that became true.
        dminus: Atoms that became false.
        same: Whether nothing changed.
        by_pred: Predicate -> argument tuples of its true atoms in ``state`` (sorted).
        sigma0: The action variables bound to the action's arguments, or ``None`` if an object
            repeats (distinct variables denote distinct objects).
    """

    __slots__ = ("by_pred", "dminus", "dplus", "next_state", "same", "sigma0", "state")

    def __init__(self, t: Transition, action_vars: Sequence[str]) -> None:
        self.state = t.state
        self.next_state = t.next_state
        self.dplus = t.next_state - t.state
        self.dminus = t.state - t.next_state
        self.same = not self.dplus and not self.dminus
        by_pred: dict[str, list[tuple[str, ...]]] = {}
        for a in sorted(t.state):
            by_pred.setdefault(a.predicate, []).append(a.args)
        self.by_pred = by_pred
        args = t.action.args
        self.sigma0 = (
            dict(zip(action_vars, args, strict=True)) if len(set(args)) == len(args) else None
        )


@dataclasses.dataclass(frozen=True, kw_only=True)
class CompiledContext:
    """A context split for matching.

    Attributes:
        positive: The positive literals' atoms, fewest unbound variables first.
        ground_negative: Negated atoms whose variables the positive literals bind.
        universal: Negated atoms with further (universally quantified) variables.
    """

    positive: tuple[Atom, ...]
    ground_negative: tuple[Atom, ...]
    universal: tuple[Atom, ...]


def compile_context(ctx: Context, action_vars: Sequence[str]) -> CompiledContext:
    """Split a context into positive literals (ordered for matching) and negated literals.

    Args:
        ctx: The context.
        action_vars: The action's variables (bound before matching).

    Returns:
        The compiled context.
    """
    bound = set(action_vars)
    pos = [lit for lit in ctx if lit.positive]
    ordered = []
    while pos:
        # Literals with the fewest unbound variables first.
        pos.sort(key=lambda lit: sum(1 for a in set(lit.atom.args) if a not in bound))
        lit = pos.pop(0)
        ordered.append(lit.atom)
        bound.update(lit.atom.args)
    ground_neg = [lit.atom for lit in ctx if not lit.positive and set(lit.atom.args) <= bound]
    universal = [lit.atom for lit in ctx if not lit.positive and not set(lit.atom.args) <= bound]
    return CompiledContext(
        positive=tuple(ordered), ground_negative=tuple(ground_neg), universal=tuple(universal)
    )


def negatives_hold(
    ground_neg: Iterable[Atom], universal: Iterable[Atom], sigma: Mapping[str, str], ex: Example
) -> bool:
    """Whether the negated literals hold in an example under a substitution.

    Args:
        ground_neg: Negated atoms that ``sigma`` grounds.
        universal: Negated atoms with free variables: no objects (distinct from the bound ones
            and from each other) may make them true.
        sigma: The substitution.
        ex: The example.

    Returns:
        ``True`` if no negated atom is true.
    """
    state = ex.state
    for atom in ground_neg:
        if atom.substitute(sigma) in state:
            return False
    if universal:
        used = set(sigma.values())
        for atom in universal:
            for args in ex.by_pred.get(atom.predicate, ()):
                free: dict[str, str] = {}
                ok = True
                for v, a in zip(atom.args, args, strict=True):
                    b = sigma.get(v)
                    if b is not None:
                        if b != a:
                            ok = False
                            break
                    else:
                        f = free.get(v)
                        if f is None:
                            if a in used or a in free.values():
                                ok = False
                                break
                            free[v] = a
                        elif f != a:
                            ok = False
                            break
                if ok:
                    return False
    return True


def unique_substitution(compiled: CompiledContext, ex: Example) -> dict[str, str] | None:
    """The unique substitution of a compiled context in an example (as NIDRule.substitution).

    Args:
        compiled: The context, from :func:`compile_context`.
        ex: The example.

    Returns:
        The substitution of the action variables and the deictic references, or ``None`` when
        the context has none or several.
    """
    if ex.sigma0 is None:
        return None
    pos, ground_neg, universal = compiled.positive, compiled.ground_negative, compiled.universal
    found: list[dict[str, str]] = []
    sigma = dict(ex.sigma0)
    used = set(sigma.values())

    def rec(i: int) -> None:
        if len(found) > 1:
            return
        if i == len(pos):
            if negatives_hold(ground_neg, universal, sigma, ex):
                found.append(dict(sigma))
            return
        atom = pos[i]
        for args in ex.by_pred.get(atom.predicate, ()):
            new: list[str] = []
            ok = True
            for v, a in zip(atom.args, args, strict=True):
                if not is_variable(v):
                    if v != a:
                        ok = False
                        break
                    continue
                b = sigma.get(v)
                if b is None:
                    if a in used:
                        ok = False
                        break
                    sigma[v] = a
                    used.add(a)
                    new.append(v)
                elif b != a:
                    ok = False
                    break
            if ok:
                rec(i + 1)
            for v in new:
                used.discard(sigma.pop(v))
            if len(found) > 1:
                return

    rec(0)
    return found[0] if len(found) == 1 else None


def references(ctx: Context, action_vars: Sequence[str]) -> list[str]:
    """The deictic references of a context: variables of positive literals beyond the action's."""
    seen: dict[str, None] = {}
    for lit in ctx:
        if lit.positive:
            for v in lit.atom.args:
                if is_variable(v) and v not in action_vars:
                    seen.setdefault(v, None)
    return list(seen)


def fresh_variable(ctx: Context, action_vars: Sequence[str]) -> str:
    """A variable that neither the action nor the context uses."""
    used = set(action_vars) | {a for lit in ctx for a in lit.atom.args}
    for v in _FRESH:
        if v not in used:
            return v
    i = 1
    while f"V{i}" in used:
        i += 1
    return f"V{i}"


def canon(lits: Iterable[Literal]) -> Context:
    """The canonical context of literals: distinct and sorted."""
    return tuple(sorted(set(lits)))


def bits(mask: int) -> list[int]:
    """The positions of the set bits of a mask, lowest first."""
    out = []
    i = 0
    while mask:
        if mask & 1:
            out.append(i)
        mask >>= 1
        i += 1
    return out


class Coverage:
    """The examples of one action and, cached per context, the ones it covers.

    Args:
        transitions: The action's transitions (example ``i`` is bit ``i`` of a mask).
        action_vars: The learner's variables for the action's arguments.

    Attributes:
        examples: One :class:`Example` per transition.
        n: The number of examples.
        full: The mask of every example.
        same_mask: The mask of the examples in which nothing changed.
    """

    def __init__(self, transitions: Sequence[Transition], action_vars: Sequence[str]) -> None:
        self.action_vars = tuple(action_vars)
        self.examples = [Example(t, self.action_vars) for t in transitions]
        self.n = len(self.examples)
        self.full = (1 << self.n) - 1
        self.same_mask = sum(1 << i for i, e in enumerate(self.examples) if e.same)
        self._cov: dict[Context, tuple[int, list[dict[str, str] | None]]] = {}

    def coverage(self, ctx: Context) -> tuple[int, list[dict[str, str] | None]]:
        """Bit mask of the covered examples and the unique substitution per example."""
        hit = self._cov.get(ctx)
        if hit is None:
            compiled = compile_context(ctx, self.action_vars)
            subs = [unique_substitution(compiled, e) for e in self.examples]
            mask = sum(1 << i for i, s in enumerate(subs) if s is not None)
            hit = self._cov[ctx] = (mask, subs)
        return hit

    def mask(self, ctx: Context) -> int:
        """Bit mask of the examples a context covers."""
        return self.coverage(ctx)[0]

    def covered(self, ctx: Context, mask: int) -> list[tuple[int, dict[str, str]]]:
        """``(example, substitution)`` for the examples of ``mask`` that ``ctx`` covers."""
        subs = self.coverage(ctx)[1]
        return [(i, s) for i in bits(mask) if (s := subs[i]) is not None]

    def assignment(self, rules: Sequence[Context]) -> tuple[list[int], int]:
        """The examples each rule owns (it is their only covering rule) and the default's rest.

        Args:
            rules: Contexts of the rules of a candidate rule set.

        Returns:
            One mask per rule, and the mask of the examples the default rule explains.
        """
        masks = [self.mask(c) for c in rules]
        seen = multi = 0
        for m in masks:
            multi |= seen & m
            seen |= m
        return [m & ~multi for m in masks], self.full & ~(seen & ~multi)
