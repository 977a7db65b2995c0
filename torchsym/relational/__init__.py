"""The relational level: atoms, symbolic states, NID rules, rule learning and PRADA planning.

Ground atoms are written ``pred(a,b)``; a state is the set of true atoms (closed world); an
action is a ground atom like ``closeHandAround(b1)`` (:mod:`~torchsym.relational.atoms`).
:mod:`~torchsym.relational.rules` holds noisy indeterministic deictic (NID) rules;
:mod:`~torchsym.relational.rule_learning` learns them from transitions (:func:`learn_rules`);
:mod:`~torchsym.relational.prada` plans with them (PRADA).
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
from torchsym.relational.rule_learning import (
    OPERATORS,
    OutcomeFit,
    fit_outcome_probabilities,
    learn_rules,
    next_state_tv,
    rule_set_score,
)
from torchsym.relational.prada import (
    PRADA,
    AtomCountReward,
    AtomIndex,
    GroundRule,
    PatternReward,
    Plan,
    Reward,
    Rollout,
    ground_actions,
    ground_rules,
    parse_belief,
    soften_noise,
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
    "Atom",
    "AtomCountReward",
    "AtomIndex",
    "GroundRule",
    "Literal",
    "NIDRule",
    "OutcomeFit",
    "PatternReward",
    "Plan",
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
