"""The search operators of the rule learner (Pasula, Zettlemoyer & Kaelbling, JAIR 2007).

Each operator turns the current rule set of one action (the rules' contexts) into candidate rule
sets:

``explain_examples``
    Builds a rule from an example that the default rule explains: the action's arguments become
    variables, every changed object that is not an argument gets a deictic reference (a context
    literal that picks it out uniquely), the context is completed with every literal over the
    bound variables (and "nothing has p" literals such as ``-inhand(V)``) that holds in the
    example, then literals are dropped one by one while the score does not decrease.
``drop_context_literals``
    Drops one literal from a rule's context (generalises).
``add_literals``
    Adds one literal over the rule's variables, or a universally quantified negation such as
    ``-inhand(V)`` (specialises).
``drop_rules``
    Removes a rule (its examples go to the default rule).
``split_on_literals``
    Replaces a rule by two, one with a literal and one with its negation in the context.
``add_references``
    Adds a deictic reference: a positive literal with a new variable (``on(X,Y)``).
``drop_references``
    Removes a deictic reference and every literal that mentions it.

A new or changed rule replaces every rule that covers one of the same examples
(:meth:`SearchOperators.insert`), so that each example is covered by at most one rule.
"""

from __future__ import annotations

import itertools
import random
import typing
from collections.abc import Mapping, Sequence

from torchsym.relational.atoms import Atom, Literal
from torchsym.relational.rule_learning.coverage import (
    Context,
    Coverage,
    Example,
    bits,
    canon,
    compile_context,
    fresh_variable,
    negatives_hold,
    references,
    unique_substitution,
)
from torchsym.relational.rule_learning.scoring import SCORE_TOLERANCE, Scorer

__all__ = ["OPERATORS", "Operator", "SearchOperators"]

Operator = typing.Literal[
    "explain_examples",
    "drop_context_literals",
    "add_literals",
    "drop_rules",
    "split_on_literals",
    "add_references",
    "drop_references",
]
"""The name of a search operator."""

OPERATORS: tuple[Operator, ...] = typing.get_args(Operator)
"""The search operators of :func:`~torchsym.relational.learn_rules`, in the order their
candidates are generated."""

RuleContexts = tuple[Context, ...]


class SearchOperators:
    """The candidate rule sets the operators make from a rule set of one action.

    Args:
        coverage: The action's examples and the contexts' coverage.
        scorer: Scores candidates (ExplainExamples trims its rules by the score).
        predicates: The state predicates and their arities.
        rng: Draws the example that ExplainExamples explains in each group.
        explain_limit: ExplainExamples candidates per step at most.
        operators: The operators to apply.
    """

    def __init__(
        self,
        coverage: Coverage,
        scorer: Scorer,
        predicates: Mapping[str, int],
        *,
        rng: random.Random,
        explain_limit: int,
        operators: Sequence[Operator],
    ) -> None:
        self.coverage = coverage
        self.scorer = scorer
        self.avars = coverage.action_vars
        self.examples: list[Example] = coverage.examples
        self.predicates = sorted(predicates.items())
        self.rng = rng
        self.explain_limit = explain_limit
        self.operators = tuple(operators)

    def insert(self, rules: RuleContexts, drop: int | None, new: Sequence[Context]) -> RuleContexts:
        """Replace rule ``drop`` by ``new``; rules overlapping a new rule are removed.

        Args:
            rules: The current contexts.
            drop: The position of the rule to replace, or ``None`` to only add.
            new: The new contexts (those that cover nothing are left out).

        Returns:
            The candidate's contexts, sorted.
        """
        mask = self.coverage.mask
        new = [c for c in dict.fromkeys(new) if mask(c)]
        union = 0
        for c in new:
            union |= mask(c)
        keep = [
            c for k, c in enumerate(rules) if k != drop and not (mask(c) & union) and c not in new
        ]
        out = tuple(sorted(keep + new))
        return out

    def literals(self, ctx: Context) -> tuple[list[Atom], list[Atom], list[Atom]]:
        """Atoms over the bound variables, with one fresh variable, and the nullary ones."""
        bound = list(self.avars) + references(ctx, self.avars)
        fresh = fresh_variable(ctx, self.avars)
        over, with_fresh = [], []
        for p, k in self.predicates:
            for args in itertools.permutations(bound, k):
                over.append(Atom(p, args))
            for pos in range(k):
                for rest in itertools.permutations(bound, k - 1):
                    args = (*rest[:pos], fresh, *rest[pos:])
                    with_fresh.append(Atom(p, args))
        return over, with_fresh, [Atom(p, ()) for p, k in self.predicates if k == 0]

    def candidates(self, rules: RuleContexts) -> list[tuple[Operator, RuleContexts]]:
        """Every distinct candidate rule set, with the operator that made it (in order).

        Args:
            rules: The current contexts.

        Returns:
            ``(operator, contexts)`` pairs; the current rule set itself is not among them.
        """
        out: list[tuple[Operator, RuleContexts]] = []
        ops = self.operators
        if "explain_examples" in ops:
            for ctx in self.explain(rules):
                out.append(("explain_examples", self.insert(rules, None, [ctx])))
        for k, ctx in enumerate(rules):
            have = {lit.atom for lit in ctx}
            over, with_fresh, _ = self.literals(ctx)
            if "drop_context_literals" in ops:
                for lit in ctx:
                    new = tuple(x for x in ctx if x != lit)
                    out.append(("drop_context_literals", self.insert(rules, k, [new])))
            if "add_literals" in ops:
                for atom in over:
                    if atom in have:
                        continue
                    for positive in (True, False):
                        new = canon((*ctx, Literal(atom, positive)))
                        out.append(("add_literals", self.insert(rules, k, [new])))
                for atom in with_fresh:
                    new = canon((*ctx, Literal(atom, False)))
                    out.append(("add_literals", self.insert(rules, k, [new])))
            if "drop_rules" in ops:
                out.append(("drop_rules", rules[:k] + rules[k + 1 :]))
            if "split_on_literals" in ops:
                for atom in over:
                    if atom in have:
                        continue
                    a = canon((*ctx, Literal(atom, True)))
                    b = canon((*ctx, Literal(atom, False)))
                    out.append(("split_on_literals", self.insert(rules, k, [a, b])))
            if "add_references" in ops:
                for atom in with_fresh:
                    new = canon((*ctx, Literal(atom, True)))
                    out.append(("add_references", self.insert(rules, k, [new])))
            if "drop_references" in ops:
                for ref in references(ctx, self.avars):
                    new = tuple(x for x in ctx if ref not in x.atom.args)
                    out.append(("drop_references", self.insert(rules, k, [new])))
        seen: set[RuleContexts] = {rules}
        res = []
        for op, r in out:
            if r in seen:
                continue
            seen.add(r)
            res.append((op, r))
        return res

    def explain(self, rules: RuleContexts) -> list[Context]:
        """ExplainExamples: one trimmed rule per representative default-covered example."""
        _, default = self.coverage.assignment(rules)
        groups: dict[str, list[int]] = {}
        for i in bits(default):
            e = self.examples[i]
            if e.sigma0 is None or e.same:
                continue
            inv = {o: v for v, o in e.sigma0.items()}
            key = " ".join(
                sorted(
                    ("+" if a in e.dplus else "-")
                    + a.predicate
                    + "("
                    + ",".join(inv.get(x, "*") for x in a.args)
                    + ")"
                    for a in e.dplus | e.dminus
                )
            )
            groups.setdefault(key, []).append(i)
        order = sorted(groups.items(), key=lambda kv: (-len(kv[1]), kv[0]))
        out = []
        for _, members in order[: self.explain_limit]:
            i = self.rng.choice(members)
            sigma0 = self.examples[i].sigma0
            if sigma0 is None:  # grouped examples all have one
                continue
            ctx = self._explain_one(i, sigma0, rules)
            if ctx is not None:
                out.append(ctx)
        return out

    def _reference_for(
        self, e: Example, obj: str, inv: Mapping[str, str], refs: Sequence[Literal]
    ) -> tuple[Literal, str] | None:
        """A literal that picks ``obj`` out uniquely given the bound objects ``inv``.

        Among the true atoms of ``obj`` whose other arguments are bound, the one that, across the
        action's examples, most often binds an object that takes part in an expressible change.
        """
        v = fresh_variable(tuple(refs), self.avars)
        best: tuple[int, Literal] | None = None
        for a in sorted(e.state):
            if obj not in a.args or not all(x == obj or x in inv for x in a.args):
                continue
            lit = Literal(a.substitute({**inv, obj: v}))
            ctx = canon((*refs, lit))
            sub = unique_substitution(compile_context(ctx, self.avars), e)
            if sub is None or sub.get(v) != obj:
                continue
            n = 0
            for i, s in self.coverage.covered(ctx, self.coverage.mask(ctx)):
                ex, o, bound = self.examples[i], s[v], set(s.values())
                if any(o in c.args and set(c.args) <= bound for c in ex.dplus | ex.dminus):
                    n += 1
            if best is None or n > best[0]:
                best = (n, lit)
        return None if best is None else (best[1], v)

    def _explain_one(
        self, i: int, sigma0: Mapping[str, str], rules: RuleContexts
    ) -> Context | None:
        e = self.examples[i]
        inv = {o: v for v, o in sigma0.items()}
        refs: list[Literal] = []
        changed = sorted(e.dplus | e.dminus)
        todo = sorted({x for a in changed for x in a.args} - set(inv))
        progress = True
        while todo and progress:
            # Objects related to bound ones only through other changed objects get a reference
            # in a later pass.
            progress = False
            for obj in list(todo):
                found = self._reference_for(e, obj, inv, refs)
                if found is not None:
                    refs.append(found[0])
                    inv[obj] = found[1]
                    todo.remove(obj)
                    progress = True
        sigma = {v: o for o, v in inv.items()}
        bound = sorted(sigma)
        lits = set(refs)
        fresh = fresh_variable(tuple(refs), self.avars)
        for p, k in self.predicates:
            for args in itertools.permutations(bound, k):
                atom = Atom(p, args)
                lits.add(Literal(atom, atom.substitute(sigma) in e.state))
            for pos in range(k):
                for rest in itertools.permutations(bound, k - 1):
                    atom = Atom(p, (*rest[:pos], fresh, *rest[pos:]))
                    lit = Literal(atom, False)
                    if negatives_hold([], [atom], sigma, e):
                        lits.add(lit)
        ctx = canon(lits)
        mask, score = self.coverage.mask, self.scorer.score
        if not mask(ctx) >> i & 1:
            return None
        best_score = score(self.insert(rules, None, [ctx]))
        for lit in ctx:
            cand = tuple(x for x in ctx if x != lit)
            if not mask(cand):
                continue
            s = score(self.insert(rules, None, [cand]))
            if s >= best_score - SCORE_TOLERANCE:
                ctx, best_score = cand, s
        return ctx
