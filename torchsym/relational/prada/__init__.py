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

The modules, in the order of the data flow: :mod:`~torchsym.relational.prada.belief` (beliefs
and :class:`AtomIndex`), :mod:`~torchsym.relational.prada.rewards` (the :class:`Reward`
protocol and its two implementations), :mod:`~torchsym.relational.prada.grounding`,
:mod:`~torchsym.relational.prada.compiled` (the tensor representation of a grounding),
:mod:`~torchsym.relational.prada.frontier` (inference), :mod:`~torchsym.relational.prada.sampler`
(:class:`Rollout`) and :mod:`~torchsym.relational.prada.planner` (:class:`PRADA`,
:class:`ActionPlan`).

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

from torchsym.relational.prada.belief import AtomIndex, Belief, parse_belief
from torchsym.relational.prada.grounding import (
    GroundRule,
    ground_actions,
    ground_rules,
    soften_noise,
)
from torchsym.relational.prada.planner import PRADA, ActionPlan
from torchsym.relational.prada.rewards import AtomCountReward, PatternReward, Reward
from torchsym.relational.prada.sampler import Rollout

__all__ = [
    "PRADA",
    "ActionPlan",
    "AtomCountReward",
    "AtomIndex",
    "Belief",
    "GroundRule",
    "PatternReward",
    "Reward",
    "Rollout",
    "ground_actions",
    "ground_rules",
    "parse_belief",
    "soften_noise",
]
