"""The relational level: atoms and states, NID rules, rule learning and PRADA planning.

The base types, in the order they build on each other:

- **Atoms and states** (:mod:`~torchsym.relational.atoms`): ground atoms are written
  ``pred(a,b)`` (:class:`Atom`, :class:`Literal`); a :data:`State` is the frozenset of true atoms
  (closed world); an action is a ground atom like ``closeHandAround(b1)``; a
  :class:`Transition` is one experienced ``(state, action, next_state)``; a :class:`Signature`
  names the predicates and actions of a domain. Malformed input is a :class:`RelationalError`.
- **NID rules** (:mod:`~torchsym.relational.rules`): noisy indeterministic deictic rules
  (:class:`NIDRule`) and a :class:`RuleSet` with one default rule per action.
- **Rule learning** (:mod:`~torchsym.relational.rule_learning`): :func:`learn_rules` learns a
  rule set from transitions by Pasula et al.'s greedy search.
- **PRADA** (:mod:`~torchsym.relational.prada`): :class:`PRADA` plans with a rule set from a
  belief (a probability per ground atom) and returns an :class:`ActionPlan`; rewards follow the
  :class:`Reward` protocol.
"""

from torchsym.relational.atoms import (
    Atom,
    Literal,
    RelationalError,
    Signature,
    State,
    Transition,
    is_variable,
    objects_of,
    parse_atom,
    parse_literal,
    parse_state,
    parse_transition,
)
from torchsym.relational.prada import (
    PRADA,
    ActionPlan,
    AtomCountReward,
    AtomIndex,
    Belief,
    GroundRule,
    PatternReward,
    Reward,
    Rollout,
    ground_actions,
    ground_rules,
    parse_belief,
    soften_noise,
)
from torchsym.relational.rule_learning import (
    OPERATORS,
    Operator,
    OutcomeFit,
    fit_outcome_probabilities,
    learn_rules,
    next_state_tv,
    rule_set_score,
)
from torchsym.relational.rules import (
    P_MIN,
    NIDRule,
    RuleSet,
    apply_outcome,
    default_rule,
    format_rule,
    parse_rule,
    parse_rules,
)

__all__ = [
    "OPERATORS",
    "PRADA",
    "P_MIN",
    "ActionPlan",
    "Atom",
    "AtomCountReward",
    "AtomIndex",
    "Belief",
    "GroundRule",
    "Literal",
    "NIDRule",
    "Operator",
    "OutcomeFit",
    "PatternReward",
    "RelationalError",
    "Reward",
    "Rollout",
    "RuleSet",
    "Signature",
    "State",
    "Transition",
    "apply_outcome",
    "default_rule",
    "fit_outcome_probabilities",
    "format_rule",
    "ground_actions",
    "ground_rules",
    "is_variable",
    "learn_rules",
    "next_state_tv",
    "objects_of",
    "parse_atom",
    "parse_belief",
    "parse_literal",
    "parse_rule",
    "parse_rules",
    "parse_state",
    "parse_transition",
    "rule_set_score",
    "soften_noise",
]
