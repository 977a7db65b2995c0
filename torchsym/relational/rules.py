"""Noisy indeterministic deictic (NID) rules (Pasula, Zettlemoyer & Kaelbling, JAIR 2007).

A rule ``a(X): context -> p1: outcome1 | ... | pk: outcomek | p0: noise`` says: when action
``a`` is applied to objects bound to its variables and the *context* (a conjunction of possibly
negated literals) holds, one of the outcomes happens with the given probability, or *noise*:
some unmodelled change. An outcome is a set of literal changes (``inhand(X)`` becomes true,
``-on(X,Y)`` becomes false).

Variables of the context that are not arguments of the action are *deictic references*:

- a variable that appears in a positive context literal must denote exactly one object
  (``inhand(Y)``: "the object in the hand"); the rule *covers* a (state, action) pair when the
  action unifies with the rule's action and the context has exactly one substitution for these
  variables (distinct variables denote distinct objects);
- a variable that appears only in negated literals is universally quantified: ``-inhand(Y)``
  means "no object is in the hand".

A :class:`RuleSet` holds the rules and one *default rule* per action (empty context, outcomes
"no change" and noise). For a (state, action) pair, the unique covering non-default rule
applies; when none or several cover it the action's default rule applies.

The text form (:func:`format_rule`, :func:`parse_rule`) is the paper's appendix style::

    closeHandAround(X): ball(X), -inhand(Y) -> 0.8: inhand(X) | 0.2: noise

An empty context is written ``true`` and an empty outcome ``no change``.

Example:
    >>> from torchsym.relational.atoms import parse_atom, parse_state
    >>> r = parse_rule("closeHandAround(X): ball(X), -inhand(Y) -> 0.8: inhand(X) | 0.2: noise")
    >>> s = parse_state(["ball(b1)", "box(c1)"])
    >>> r.substitution(s, parse_atom("closeHandAround(b1)"))
    {'X': 'b1'}
    >>> rs = RuleSet([r])
    >>> {str(sorted(map(str, k))) if k is not None else "noise": round(p, 2)
    ...  for k, p in rs.distribution(s, parse_atom("closeHandAround(b1)")).items()}
    {"['ball(b1)', 'box(c1)', 'inhand(b1)']": 0.8, 'noise': 0.2}
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
from collections.abc import Iterable, Iterator, Mapping, Sequence

from torchsym.errors import InputDataError
from torchsym.relational.atoms import (
    Atom,
    Literal,
    RelationalError,
    State,
    Transition,
    is_variable,
    objects_of,
    parse_atom,
    parse_literal,
)

__all__ = [
    "DEFAULT_NOISE",
    "P_MIN",
    "NIDRule",
    "RuleSet",
    "apply_outcome",
    "default_rule",
    "format_rule",
    "parse_rule",
    "parse_rules",
]

P_MIN = 1e-6
"""Probability that the noise outcome gives to any one particular next state."""

DEFAULT_NOISE = 0.5
"""Noise probability of a default rule before it is fitted."""

Outcome = tuple[Literal, ...]


@dataclasses.dataclass(frozen=True, kw_only=True)
class NIDRule:
    """One NID rule.

    Example:
        >>> from torchsym.relational.atoms import parse_atom, parse_literal
        >>> rule = NIDRule(
        ...     action=parse_atom("grab(X)"),
        ...     context=(parse_literal("ball(X)"),),
        ...     outcomes=((parse_literal("inhand(X)"),),),
        ...     probabilities=(0.9,),
        ...     noise=0.1,
        ... )
        >>> print(rule)
        grab(X): ball(X) -> 0.9: inhand(X) | 0.1: noise

    Attributes:
        action: The action with variables, e.g. ``closeHandAround(X)``.
        context: Literals over the action's variables and deictic references.
        outcomes: Each a tuple of literal changes (positive: becomes true; negative: becomes
            false); ``()`` is "no change".
        probabilities: One per outcome.
        noise: Probability of the noise outcome; ``sum(probabilities) + noise == 1``.
        default: Whether this is an action's default rule.
    """

    action: Atom
    context: tuple[Literal, ...] = ()
    outcomes: tuple[Outcome, ...] = ((),)
    probabilities: tuple[float, ...] = (1.0,)
    noise: float = 0.0
    default: bool = False

    def __post_init__(self) -> None:
        text = f"rule for {self.action}"
        if not all(is_variable(a) for a in self.action.args):
            raise RelationalError(f"{text}: action arguments must be variables")
        if len(set(self.action.args)) != len(self.action.args):
            raise RelationalError(f"{text}: action variables must be distinct")
        if len(self.outcomes) != len(self.probabilities):
            raise RelationalError(
                f"{text}: {len(self.outcomes)} outcomes but {len(self.probabilities)} probabilities"
            )
        ps = (*self.probabilities, self.noise)
        if any(not math.isfinite(p) or p < 0.0 for p in ps):
            raise RelationalError(f"{text}: probabilities must be finite and >= 0, got {ps}")
        if abs(sum(ps) - 1.0) > 1e-6:
            raise RelationalError(f"{text}: probabilities sum to {sum(ps):.6g}, not 1")
        bound = set(self.action.args) | set(self.references)
        for o in self.outcomes:
            for lit in o:
                free = [v for v in lit.atom.args if is_variable(v) and v not in bound]
                if free:
                    raise RelationalError(
                        f"{text}: outcome literal {lit} uses {free[0]}, which is neither an "
                        "action argument nor a deictic reference of a positive context literal"
                    )

    @property
    def references(self) -> tuple[str, ...]:
        """Deictic references: variables of positive context literals beyond the action's."""
        seen: dict[str, None] = {}
        for lit in self.context:
            if lit.positive:
                for v in lit.atom.args:
                    if is_variable(v) and v not in self.action.args:
                        seen.setdefault(v, None)
        return tuple(seen)

    @property
    def complexity(self) -> int:
        """Context literals plus outcome literals (the penalty of the learning score)."""
        return len(self.context) + sum(len(o) for o in self.outcomes)

    def unify(self, action: Atom) -> dict[str, str] | None:
        """The substitution of the action's variables, or ``None`` if it is another action."""
        if action.predicate != self.action.predicate or action.arity != self.action.arity:
            return None
        if len(set(action.args)) != len(action.args):
            return None  # distinct variables denote distinct objects
        return dict(zip(self.action.args, action.args, strict=True))

    def substitutions(
        self, state: State, action: Atom, objects: Iterable[str] | None = None
    ) -> Iterator[dict[str, str]]:
        """Every substitution under which the context holds.

        Args:
            state: A closed-world state.
            action: A ground action.
            objects: The domain (default: the objects of the state and the action).

        Yields:
            Substitutions of the action variables and the deictic references (injective).
        """
        sigma = self.unify(action)
        if sigma is None:
            return
        domain = sorted(objects_of(state, action) if objects is None else set(objects))
        refs = self.references
        positive = [lit for lit in self.context if lit.positive]
        universal = [lit for lit in self.context if not lit.positive]
        yield from _extend(sigma, list(refs), positive, universal, state, domain)

    def substitution(
        self, state: State, action: Atom, objects: Iterable[str] | None = None
    ) -> dict[str, str] | None:
        """The unique substitution if the rule covers ``(state, action)``, else ``None``."""
        it = self.substitutions(state, action, objects)
        first = next(it, None)
        if first is None or next(it, None) is not None:
            return None
        return first

    def covers(self, state: State, action: Atom, objects: Iterable[str] | None = None) -> bool:
        """Whether the rule applies (its context has exactly one substitution)."""
        return self.substitution(state, action, objects) is not None

    def with_probabilities(self, probabilities: Sequence[float], noise: float) -> NIDRule:
        """The same rule with other outcome probabilities."""
        return dataclasses.replace(
            self, probabilities=tuple(float(p) for p in probabilities), noise=float(noise)
        )

    def __str__(self) -> str:
        return format_rule(self)


def _extend(
    sigma: dict[str, str],
    refs: list[str],
    positive: list[Literal],
    universal: list[Literal],
    state: State,
    domain: list[str],
) -> Iterator[dict[str, str]]:
    """Backtracking over the deictic references; check literals as soon as they are ground."""
    ground_pos = [
        lit for lit in positive if all(a in sigma or not is_variable(a) for a in lit.atom.args)
    ]
    if any(lit.atom.substitute(sigma) not in state for lit in ground_pos):
        return
    if not refs:
        if all(_universally_false(lit, sigma, state, domain) for lit in universal):
            yield dict(sigma)
        return
    v, rest = refs[0], refs[1:]
    used = set(sigma.values())
    remaining = [lit for lit in positive if lit not in ground_pos]
    for o in domain:
        if o in used:
            continue
        sigma[v] = o
        yield from _extend(sigma, rest, remaining, universal, state, domain)
        del sigma[v]


def _universally_false(
    lit: Literal, sigma: Mapping[str, str], state: State, domain: Sequence[str]
) -> bool:
    """``-p(X,Y)`` with ``Y`` free: no object ``Y`` (distinct from the bound ones) has ``p``."""
    atom = lit.atom.substitute(sigma)
    free = sorted({a for a in atom.args if is_variable(a)})
    if not free:
        return atom not in state
    used = set(sigma.values())
    candidates = [o for o in domain if o not in used]
    for combo in itertools.permutations(candidates, len(free)):
        if atom.substitute(dict(zip(free, combo, strict=True))) in state:
            return False
    return True


def apply_outcome(state: State, outcome: Outcome, sigma: Mapping[str, str]) -> State:
    """The state after an outcome's changes under a substitution.

    Args:
        state: The state before.
        outcome: Literal changes (positive added, negative removed).
        sigma: Binds every variable of the outcome.

    Returns:
        The next state.
    """
    add = {lit.atom.substitute(sigma) for lit in outcome if lit.positive}
    rem = {lit.atom.substitute(sigma) for lit in outcome if not lit.positive}
    return frozenset((state - rem) | add)


def default_rule(action: Atom | str, noise: float = DEFAULT_NOISE) -> NIDRule:
    """An action's default rule: empty context, "no change" or noise.

    Args:
        action: The action predicate with variables (``"puton(X)"``) or a name and its arity
            given as an atom.
        noise: Noise probability.
    """
    a = parse_atom(action)
    return NIDRule(
        action=a,
        context=(),
        outcomes=((),),
        probabilities=(1.0 - noise,),
        noise=noise,
        default=True,
    )


class RuleSet:
    """NID rules plus one default rule per action (see the module docstring).

    Args:
        rules: The non-default rules (a rule with ``default=True`` replaces that action's
            default rule).
        defaults: Default rules per action name; actions without one get
            :func:`default_rule` with :data:`DEFAULT_NOISE` when first met.
        p_min: Probability the noise outcome gives to a particular next state.

    Raises:
        InputDataError: If ``p_min`` is not in ``(0, 1)``.
    """

    def __init__(
        self,
        rules: Iterable[NIDRule] = (),
        defaults: Mapping[str, NIDRule] | None = None,
        p_min: float = P_MIN,
    ) -> None:
        if not 0.0 < p_min < 1.0:
            raise InputDataError(f"RuleSet: p_min must be in (0, 1), got {p_min}")
        self.defaults: dict[str, NIDRule] = dict(defaults or {})
        self.rules: list[NIDRule] = []
        for r in rules:
            if r.default:
                self.defaults[r.action.predicate] = r
            else:
                self.rules.append(r)
        self.p_min = p_min

    def __iter__(self) -> Iterator[NIDRule]:
        yield from self.rules
        yield from (self.defaults[k] for k in sorted(self.defaults))

    def __len__(self) -> int:
        return len(self.rules)

    def default_for(self, action: Atom) -> NIDRule:
        """The default rule of an action (made on first use)."""
        r = self.defaults.get(action.predicate)
        if r is None or r.action.arity != action.arity:
            r = default_rule(Atom(action.predicate, tuple(f"X{i}" for i in range(action.arity))))
        return r

    def select(
        self, state: State, action: Atom, objects: Iterable[str] | None = None
    ) -> tuple[NIDRule, dict[str, str]]:
        """The rule that applies and its substitution.

        Returns:
            The unique covering non-default rule, else the action's default rule.
        """
        objects = None if objects is None else list(objects)
        found: list[tuple[NIDRule, dict[str, str]]] = []
        for r in self.rules:
            if r.action.predicate != action.predicate:
                continue
            sigma = r.substitution(state, action, objects)
            if sigma is not None:
                found.append((r, sigma))
                if len(found) > 1:
                    break
        if len(found) == 1:
            return found[0]
        d = self.default_for(action)
        return d, d.unify(action) or {}

    def distribution(
        self, state: State, action: Atom, objects: Iterable[str] | None = None
    ) -> dict[State | None, float]:
        """The predicted next states and their probabilities (``None``: the noise outcome)."""
        rule, sigma = self.select(state, action, objects)
        out: dict[State | None, float] = {}
        for o, p in zip(rule.outcomes, rule.probabilities, strict=True):
            s2 = apply_outcome(state, o, sigma)
            out[s2] = out.get(s2, 0.0) + p
        if rule.noise > 0.0:
            out[None] = out.get(None, 0.0) + rule.noise
        return out

    def likelihood(self, t: Transition) -> float:
        """``P(next_state | state, action)``: covering outcomes plus noise times ``p_min``."""
        rule, sigma = self.select(t.state, t.action, t.objects)
        return rule_likelihood(rule, sigma, t, self.p_min)

    def log_likelihood(self, transitions: Iterable[Transition]) -> float:
        """Sum of log-likelihoods of transitions."""
        return float(sum(math.log(max(self.likelihood(t), 1e-300)) for t in transitions))

    def text(self) -> str:
        """All rules in the readable form, one block per rule (defaults last)."""
        return "\n\n".join(format_rule(r) for r in self) + "\n"


def rule_likelihood(
    rule: NIDRule, sigma: Mapping[str, str], t: Transition, p_min: float = P_MIN
) -> float:
    """``P(t.next_state | t.state, t.action)`` under one rule and substitution."""
    p = rule.noise * p_min
    for o, q in zip(rule.outcomes, rule.probabilities, strict=True):
        if apply_outcome(t.state, o, sigma) == t.next_state:
            p += q
    return p


def _fmt_p(p: float) -> str:
    return f"{p:.4g}"


def format_rule(rule: NIDRule) -> str:
    """The one-line text of a rule: ``a(X): ctx -> p: outcome | ... | p0: noise``."""
    ctx = ", ".join(map(str, rule.context)) if rule.context else "true"
    parts = [
        f"{_fmt_p(p)}: {', '.join(map(str, o)) if o else 'no change'}"
        for o, p in zip(rule.outcomes, rule.probabilities, strict=True)
    ]
    if rule.noise > 0.0 or not parts:
        parts.append(f"{_fmt_p(rule.noise)}: noise")
    head = f"{rule.action}{' [default]' if rule.default else ''}"
    return f"{head}: {ctx} -> {' | '.join(parts)}"


_SPLIT_LITERALS = re.compile(r",(?![^()]*\))")


def _literals(text: str, where: str) -> tuple[Literal, ...]:
    text = text.strip()
    if text in ("", "true"):
        return ()
    return tuple(parse_literal(p, where) for p in _SPLIT_LITERALS.split(text))


def parse_rule(text: str, where: str = "") -> NIDRule:
    """Parse the text form of :func:`format_rule` (line breaks inside a rule are allowed).

    Probabilities that sum to 1 within 1e-3 (rounded text) are renormalised.

    Raises:
        RelationalError: If the text is not a rule (the message says which part).
    """
    at = f"{where}: " if where else ""
    s = " ".join(text.split())
    head, sep, rest = s.partition(": ")
    if not sep or "->" not in rest:
        raise RelationalError(f"{at}not a rule: {text!r} (expected 'a(X): context -> p: ...')")
    default = head.endswith("[default]")
    action = parse_atom(head.removesuffix("[default]").strip(), f"{at}action")
    ctx_text, _, out_text = rest.partition("->")
    context = _literals(ctx_text, f"{at}context")
    outcomes: list[Outcome] = []
    probs: list[float] = []
    noise = 0.0
    for part in out_text.split("|"):
        p_text, sep, o_text = part.partition(":")
        try:
            p = float(p_text)
        except ValueError:
            raise RelationalError(
                f"{at}bad outcome {part.strip()!r}: expected 'p: literals'"
            ) from None
        if not sep:
            raise RelationalError(f"{at}bad outcome {part.strip()!r}: expected 'p: literals'")
        o_text = o_text.strip()
        if o_text == "noise":
            noise += p
        elif o_text == "no change":
            outcomes.append(())
            probs.append(p)
        else:
            outcomes.append(_literals(o_text, f"{at}outcome"))
            probs.append(p)
    total = sum(probs) + noise
    if abs(total - 1.0) > 1e-3:
        raise RelationalError(f"{at}outcome probabilities sum to {total:.6g}, not 1")
    probs = [p / total for p in probs]
    noise = max(0.0, 1.0 - sum(probs))
    try:
        return NIDRule(
            action=action,
            context=context,
            outcomes=tuple(outcomes),
            probabilities=tuple(probs),
            noise=noise,
            default=default,
        )
    except RelationalError as e:  # a rule that parses but is not well formed
        raise RelationalError(f"{at}{e}") from None


def parse_rules(text: str) -> RuleSet:
    """Parse blocks of rules separated by blank lines (``#`` starts a comment line).

    Raises:
        RelationalError: Naming the line where the failing rule starts.
    """
    rules = []
    block: list[str] = []
    start = 0
    for i, line in enumerate([*text.splitlines(), ""], start=1):
        if line.strip().startswith("#"):
            continue
        if line.strip():
            if not block:
                start = i
            block.append(line)
        elif block:
            rules.append(parse_rule(" ".join(block), f"line {start}"))
            block = []
    return RuleSet(rules)
