"""The PRADA planner: plans in NID rules from a belief (Lang & Toussaint, JAIR 2010).

:class:`PRADA` parses the belief, grounds and compiles the rules for its objects and actions
(cached per object set and action set), samples action sequences
(:mod:`~torchsym.relational.prada.sampler`) and returns the best one as an :class:`ActionPlan`
(:meth:`PRADA.plan_sequence`), or its first action (:meth:`PRADA.plan`).
:meth:`PRADA.predict` is one factored-frontier step. The algorithm and its approximations are in
:mod:`torchsym.relational.prada`.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Iterable

import torch

from torchsym.errors import InputDataError
from torchsym.relational.atoms import Atom, is_variable, objects_of, parse_atom
from torchsym.relational.prada.belief import AtomDict, AtomIndex, Belief, parse_belief
from torchsym.relational.prada.compiled import CompiledRules, compile_rules
from torchsym.relational.prada.frontier import applicability, frontier_step
from torchsym.relational.prada.grounding import ground_actions
from torchsym.relational.prada.rewards import Reward
from torchsym.relational.prada.sampler import Rollout, sample_rollout
from torchsym.relational.rules import RuleSet

__all__ = ["PRADA", "ActionPlan"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class ActionPlan:
    """The best sampled action sequence (PRADA's plan; a robot motion is another thing).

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


class PRADA:
    """The PRADA planner (see :mod:`torchsym.relational.prada` for the algorithm).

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
        InputDataError: On invalid parameters (a ``ValueError``).
        TypeError: If ``rules`` is not a :class:`~torchsym.relational.rules.RuleSet` or
            ``reward`` has no ``expected``.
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
            raise InputDataError(f"PRADA: horizon must be a positive integer, got {horizon}")
        if int(samples) != samples or samples < 1:
            raise InputDataError(f"PRADA: samples must be a positive integer, got {samples}")
        if not 0.0 < discount <= 1.0:
            raise InputDataError(f"PRADA: discount must be in (0, 1], got {discount}")
        if not 0.0 <= noise_softener <= 1.0:
            raise InputDataError(f"PRADA: noise_softener must be in [0, 1], got {noise_softener}")
        if not 0.0 < default_weight <= 1.0:
            raise InputDataError(f"PRADA: default_weight must be in (0, 1], got {default_weight}")
        if not dtype.is_floating_point:
            raise InputDataError(f"PRADA: dtype must be a floating type, got {dtype}")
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
        self._cache: dict[tuple[tuple[str, ...], tuple[Atom, ...]], CompiledRules] = {}

    # -- setup

    def _setup(
        self,
        belief: Belief,
        objects: Iterable[str] | None,
        actions: Iterable[Atom | str] | None,
    ) -> tuple[CompiledRules, AtomIndex, torch.Tensor]:
        b = parse_belief(belief)
        if objects is None:
            objs = set(objects_of(b))
            if actions is not None:
                actions = list(actions)
                objs |= objects_of(parse_atom(a) for a in actions)
        else:
            if isinstance(objects, str):
                raise InputDataError(f"PRADA: objects must be a collection, got {objects!r}")
            objs = set(objects)
        objects_t = tuple(sorted(objs))
        acts = self._actions(objects_t, actions)
        key = (objects_t, acts)
        comp = self._cache.get(key)
        if comp is None:
            extra = getattr(self.reward, "atoms", ())
            extra = [parse_atom(a) for a in (extra if not callable(extra) else ())]
            comp = compile_rules(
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
            raise InputDataError(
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
            RelationalError: On a bad belief (a ``ValueError``).
            InputDataError: When there are no actions or ``uniforms`` is not ``N x H`` (a
                ``ValueError``).
        """
        comp, index, b0 = self._setup(belief, objects, actions)
        return sample_rollout(
            comp,
            index,
            b0,
            self.reward,
            samples=self.samples,
            horizon=self.horizon,
            discount=self.discount,
            default_weight=self.default_weight,
            generator=self.generator,
            uniforms=uniforms,
        )

    def plan_sequence(
        self,
        belief: Belief,
        objects: Iterable[str] | None = None,
        actions: Iterable[Atom | str] | None = None,
    ) -> ActionPlan:
        """The best of ``samples`` sampled action sequences (arguments as :meth:`rollout`).

        Raises:
            RelationalError: On a bad belief (a ``ValueError``).
            InputDataError: When there are no actions (a ``ValueError``).
        """
        r = self.rollout(belief, objects, actions)
        best = int(torch.argmax(r.values))
        return ActionPlan(actions=r.sequence(best), value=float(r.values[best]))

    def plan(
        self,
        belief: Belief,
        objects: Iterable[str] | None = None,
        actions: Iterable[Atom | str] | None = None,
    ) -> Atom:
        """The first action of the best sampled sequence (arguments as :meth:`rollout`).

        Raises:
            RelationalError: On a bad belief (a ``ValueError``).
            InputDataError: When there are no actions (a ``ValueError``).
        """
        return self.plan_sequence(belief, objects, actions).first

    def predict(
        self,
        belief: Belief,
        action: Atom | str,
        objects: Iterable[str] | None = None,
    ) -> AtomDict:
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
        papply = applicability(comp, b)
        b = frontier_step(comp, b, papply, torch.zeros(1, dtype=torch.long, device=self.device))
        vals = b[0, 1:].double().cpu().tolist()
        return AtomDict(zip(index.atoms, vals, strict=True))
