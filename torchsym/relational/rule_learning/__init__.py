"""Learning NID rules from experience (Pasula, Zettlemoyer & Kaelbling, JAIR 2007).

:func:`learn_rules` runs Pasula et al.'s greedy search over rule sets, separately for every
action predicate (the score decomposes over actions). It starts from the default rule set, in
which every example is explained by its action's default rule ("no change" or noise), and
repeatedly applies the search operator (:data:`OPERATORS`, named by :data:`Operator`) whose
resulting rule set scores best. The pieces:

- :mod:`~torchsym.relational.rule_learning.operators`: the seven search operators
  (``explain_examples``, ``drop_context_literals``, ``add_literals``, ``drop_rules``,
  ``split_on_literals``, ``add_references``, ``drop_references``). A new or changed rule
  replaces every rule that covers one of the same examples, so that each example is covered by
  at most one rule.
- :mod:`~torchsym.relational.rule_learning.scoring`: for every candidate rule set each example
  is assigned to its unique covering rule (else to the default rule); each rule's outcomes are
  learned from its examples (the distinct change sets expressible with the rule's bound
  variables; changes that involve other objects can only be noise), then outcomes are greedily
  dropped or merged while that improves the penalised score, and the probabilities are fitted by
  maximum likelihood under the simplex constraint (:func:`fit_outcome_probabilities`,
  :class:`OutcomeFit`). The score is

      ``sum of log P(s' | s, a) - alpha * sum of rule complexities``

  where the noise outcome gives ``p_min`` to the observed next state and a rule's complexity is
  its number of context and outcome literals
  (:attr:`~torchsym.relational.rules.NIDRule.complexity`; :func:`rule_set_score`).
- :mod:`~torchsym.relational.rule_learning.coverage`: which examples a candidate context covers
  (fast matching, equal to :meth:`~torchsym.relational.rules.NIDRule.substitution`).
- :mod:`~torchsym.relational.rule_learning.search`: the greedy search per action and
  :func:`learn_rules`.

Example:
    >>> data = [(["p(a)"], "act(a)", ["p(a)", "q(a)"]), (["p(b)"], "act(b)", ["p(b)", "q(b)"]),
    ...         ([], "act(a)", []), ([], "act(b)", [])] * 5
    >>> print(learn_rules(data).text().strip())
    act(X): p(X) -> 1: q(X)
    <BLANKLINE>
    act(X) [default]: true -> 1: no change
"""

from torchsym.relational.rule_learning.operators import OPERATORS, Operator
from torchsym.relational.rule_learning.scoring import (
    OutcomeFit,
    fit_outcome_probabilities,
    next_state_tv,
    rule_set_score,
)
from torchsym.relational.rule_learning.search import learn_rules

__all__ = [
    "OPERATORS",
    "Operator",
    "OutcomeFit",
    "fit_outcome_probabilities",
    "learn_rules",
    "next_state_tv",
    "rule_set_score",
]
