"""The greedy search over rule sets and :func:`learn_rules` (Pasula et al., JAIR 2007).

:func:`learn_rules` runs the search separately for every action predicate (the score decomposes
over actions). An :class:`ActionLearner` starts from the default rule set, in which every example
is explained by its action's default rule ("no change" or noise), or from given rules, and
repeatedly applies the search operator (:mod:`~torchsym.relational.rule_learning.operators`)
whose candidate rule set scores best (:mod:`~torchsym.relational.rule_learning.scoring`), until
no candidate improves the score or ``max_steps`` operators have been applied.
"""

from __future__ import annotations

import itertools
import logging
import math
import random
import time
from collections.abc import Iterable, Mapping, Sequence

from torchsym.errors import InputDataError
from torchsym.relational.atoms import Atom, Signature, Transition, parse_transition
from torchsym.relational.rule_learning.coverage import Context, Coverage, canon
from torchsym.relational.rule_learning.operators import OPERATORS, Operator, SearchOperators
from torchsym.relational.rule_learning.scoring import Scorer
from torchsym.relational.rules import P_MIN, NIDRule, RuleSet, default_rule

__all__ = ["ActionLearner", "action_variables", "learn_rules"]

logger = logging.getLogger(__name__)

_ACTION_VARS = ("X", "Y", "Z", "W")


def action_variables(arity: int) -> tuple[str, ...]:
    """The learner's variables for an action's arguments: ``X, Y, Z, W``, else ``X1..Xk``."""
    if arity <= len(_ACTION_VARS):
        return _ACTION_VARS[:arity]
    return tuple(f"X{i}" for i in range(1, arity + 1))


class ActionLearner:
    """Greedy search over the rules of one action predicate.

    Args:
        name: The action predicate.
        arity: Its arity.
        transitions: The transitions of this action.
        predicates: The state predicates and their arities.
        alpha: Penalty per context or outcome literal.
        p_min: Probability the noise outcome gives to the observed next state.
        rng: Draws the examples that ExplainExamples explains.
        max_steps: Accepted operator applications at most.
        explain_limit: ExplainExamples candidates per step at most.
        min_coverage: Examples a rule must own at least.
        operators: The operators to apply.

    Attributes:
        avars: The action's variables.
        action: The action predicate over ``avars``.
        coverage: The examples and the contexts' coverage.
        scorer: The penalised score of candidate rule sets.
        operators: The search operators.
    """

    def __init__(
        self,
        name: str,
        arity: int,
        transitions: Sequence[Transition],
        predicates: Mapping[str, int],
        *,
        alpha: float,
        p_min: float,
        rng: random.Random,
        max_steps: int,
        explain_limit: int,
        min_coverage: int,
        operators: Sequence[Operator],
    ) -> None:
        self.avars = action_variables(arity)
        self.action = Atom(name, self.avars)
        self.coverage = Coverage(transitions, self.avars)
        self.scorer = Scorer(self.coverage, alpha=alpha, p_min=p_min, min_coverage=min_coverage)
        self.operators = SearchOperators(
            self.coverage,
            self.scorer,
            predicates,
            rng=rng,
            explain_limit=explain_limit,
            operators=operators,
        )
        self.max_steps = max_steps

    @property
    def evaluations(self) -> int:
        """How many candidate rule sets have been scored."""
        return self.scorer.evaluations

    def search(self, initial: Sequence[Context] = ()) -> tuple[tuple[Context, ...], float]:
        """Apply the best-scoring operator until nothing improves.

        Args:
            initial: Contexts to start from (those that cover no example are dropped).

        Returns:
            The contexts of the learned rules and their score.
        """
        mask, score = self.coverage.mask, self.scorer.score
        rules: tuple[Context, ...] = tuple(sorted(c for c in set(initial) if mask(c)))
        best = score(rules)
        logger.debug("%s: initial score %.3f with %d rules", self.action, best, len(rules))
        for step in range(self.max_steps):
            top = None
            for op, cand in self.operators.candidates(rules):
                s = score(cand)
                if s > best + 1e-6:
                    top, best = (op, cand), s
            if top is None:
                break
            rules = top[1]
            logger.debug(
                "%s: step %d, %s -> score %.3f, %d rules",
                self.action,
                step,
                top[0],
                best,
                len(rules),
            )
        return rules, best

    def rules(self, contexts: tuple[Context, ...]) -> tuple[list[NIDRule], NIDRule]:
        """The NID rules of learned contexts, with fitted outcomes, and the fitted default rule.

        Args:
            contexts: The contexts from :meth:`search`.

        Returns:
            The rules (one per context that owns examples) and the action's default rule.
        """
        owns, default = self.coverage.assignment(contexts)
        out = []
        for c, m in zip(contexts, owns, strict=True):
            if not m:
                continue
            f = self.scorer.fit_rule(c, m)
            out.append(
                NIDRule(
                    action=self.action,
                    context=c,
                    outcomes=f.outcomes,
                    probabilities=f.probabilities,
                    noise=f.noise,
                )
            )
        d = self.scorer.fit_default(default)
        if default:
            p = d.probabilities[0]
            drule = NIDRule(
                action=self.action,
                context=(),
                outcomes=((),),
                probabilities=(p,),
                noise=max(0.0, 1.0 - p),
                default=True,
            )
        else:
            drule = default_rule(self.action)
        return out, drule


def learn_rules(
    transitions: Iterable[
        Transition | tuple[Iterable[str | Atom], str | Atom, Iterable[str | Atom]]
    ],
    *,
    alpha: float = 0.5,
    p_min: float = P_MIN,
    signature: Signature | None = None,
    seed: int = 0,
    max_steps: int = 100,
    explain_limit: int = 4,
    min_coverage: int = 3,
    operators: Iterable[Operator] = OPERATORS,
    initial: RuleSet | Iterable[NIDRule] = (),
) -> RuleSet:
    """Learn NID rules from transitions by Pasula et al.'s greedy search.

    See :mod:`torchsym.relational.rule_learning` for the search, its operators and the score.

    Args:
        transitions: :class:`~torchsym.relational.atoms.Transition` objects or
            ``(state, action, next_state)`` triples of atom strings.
        alpha: Penalty per context or outcome literal in the score.
        p_min: Probability the noise outcome gives to the observed next state (also the learned
            rule set's ``p_min``).
        signature: If given, every transition must use only its predicates, actions and arities;
            otherwise the signature is inferred (an arity clash is an error).
        seed: Seeds the choice of the examples that ExplainExamples explains.
        max_steps: Search steps (accepted operator applications) per action at most.
        explain_limit: ExplainExamples candidates per step (one per group of default-covered
            examples with the same kind of change, largest groups first).
        min_coverage: A rule must be the unique covering rule of at least this many examples
            (otherwise a rule can "explain" a single noisy example at a gain of about
            ``-log(noise * p_min)``, far more than its complexity penalty).
        operators: The search operators to use (a subset of :data:`OPERATORS`).
        initial: Rules to start the search from instead of the default rules (only their
            actions and contexts are used; outcomes are re-learned).

    Returns:
        The learned rules with one fitted default rule per action (actions of the signature
        without examples get :func:`~torchsym.relational.rules.default_rule`).

    Raises:
        InputDataError: If there are no transitions or an option is out of range (a
            ``ValueError``).
        RelationalError: If a transition is malformed or does not fit the signature (the message
            names the transition and its part).
    """
    if alpha < 0.0 or not math.isfinite(alpha):
        raise InputDataError(f"learn_rules: alpha must be finite and >= 0, got {alpha}")
    if not 0.0 < p_min < 1.0:
        raise InputDataError(f"learn_rules: p_min must be in (0, 1), got {p_min}")
    operators = tuple(operators)
    unknown = sorted(set(operators) - set(OPERATORS))
    if unknown:
        raise InputDataError(f"learn_rules: unknown operators {unknown}; known: {list(OPERATORS)}")
    data: list[Transition] = []
    for i, t in enumerate(transitions):
        where = f"transition {i}"
        tr = parse_transition(t, where=where)
        if signature is not None:
            signature.check(tr, where=where)
        data.append(tr)
    if not data:
        raise InputDataError("learn_rules: no transitions to learn from")
    sig = signature if signature is not None else Signature.infer(data)
    start_rules = list(initial.rules if isinstance(initial, RuleSet) else initial)
    t0 = time.perf_counter()
    rng = random.Random(seed)
    by_action: dict[str, list[Transition]] = {}
    for t in data:
        by_action.setdefault(t.action.predicate, []).append(t)
    rules: list[NIDRule] = []
    defaults: dict[str, NIDRule] = {}
    for name in sorted(set(sig.actions) | set(by_action)):
        arity = sig.actions.get(name, 0)
        exs = by_action.get(name, [])
        if not exs:
            defaults[name] = default_rule(Atom(name, action_variables(arity)))
            continue
        learner = ActionLearner(
            name,
            arity,
            exs,
            sig.predicates,
            alpha=alpha,
            p_min=p_min,
            rng=rng,
            max_steps=max_steps,
            explain_limit=explain_limit,
            min_coverage=min_coverage,
            operators=operators,
        )
        init = [_rename(r, learner.avars) for r in start_rules if r.action.predicate == name]
        contexts, score = learner.search([c for c in init if c is not None])
        learned, default = learner.rules(contexts)
        rules.extend(learned)
        defaults[name] = default
        logger.info(
            "learn_rules: %s: %d examples, %d rules, score %.3f, %d evaluations",
            name,
            len(exs),
            len(learned),
            score,
            learner.evaluations,
        )
    logger.info(
        "learn_rules: %d transitions, %d rules in %.2f s",
        len(data),
        len(rules),
        time.perf_counter() - t0,
    )
    return RuleSet(rules, defaults, p_min=p_min)


def _rename(rule: NIDRule, avars: Sequence[str]) -> Context | None:
    """A rule's context with its action variables renamed to the learner's."""
    if rule.default or rule.action.arity != len(avars):
        return None
    sigma = dict(zip(rule.action.args, avars, strict=True))
    taken = set(avars) | {a for lit in rule.context for a in lit.atom.args}
    for v in sorted({a for lit in rule.context for a in lit.atom.args} - set(sigma)):
        if v in avars:  # another variable of the rule has this name in the learner
            sigma[v] = next(f"V{i}" for i in itertools.count(1) if f"V{i}" not in taken)
            taken.add(sigma[v])
    return canon(lit.substitute(sigma) for lit in rule.context)
