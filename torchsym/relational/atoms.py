"""Ground atoms, literals and symbolic states of the relational level.

An atom is a predicate applied to arguments and is written ``pred(a,b)``; arguments that start
with an upper-case letter or ``_`` are variables (``on(X,Y)``), the others are objects
(``on(b1,t2)``). A nullary atom is written ``pred()`` (``pred`` alone is accepted when
parsing). A literal is an atom or its negation, written with a leading ``-``: ``-inhand(X)``.

A symbolic state is the set of true ground atoms (closed world: everything else is false) and
an action is a ground atom such as ``closeHandAround(b1)``. States are ``frozenset`` of
:class:`Atom`; :func:`parse_state` builds one from strings.

Example:
    >>> a = parse_atom("on(b1, t2)")
    >>> a, a.predicate, a.args
    (on(b1,t2), 'on', ('b1', 't2'))
    >>> parse_literal("-inhand(X)")
    -inhand(X)
    >>> sorted(map(str, parse_state(["ball(b1)", "on(b1,t1)"])))
    ['ball(b1)', 'on(b1,t1)']
"""

from __future__ import annotations

import dataclasses
import re
import typing
from collections.abc import Iterable, Mapping

from torchsym.errors import RelationalError

__all__ = [
    "Atom",
    "Literal",
    "RelationalError",
    "Signature",
    "State",
    "Transition",
    "is_variable",
    "objects_of",
    "parse_atom",
    "parse_literal",
    "parse_state",
    "parse_transition",
]

_NAME = r"[A-Za-z_][A-Za-z0-9_\-]*"
_ATOM = re.compile(rf"^\s*({_NAME})\s*(?:\(\s*([^()]*?)\s*\))?\s*$")
_ARG = re.compile(rf"^{_NAME}$")


def is_variable(name: str) -> bool:
    """Whether an argument is a variable (starts with an upper-case letter or ``_``)."""
    return name[:1].isupper() or name[:1] == "_"


@dataclasses.dataclass(frozen=True, order=True)
class Atom:
    """A predicate applied to arguments: ``on(b1,t2)``.

    Attributes:
        predicate: The predicate name.
        args: The arguments (objects, or variables in rules).
    """

    predicate: str
    args: tuple[str, ...] = ()

    @property
    def arity(self) -> int:
        """The number of arguments."""
        return len(self.args)

    @property
    def ground(self) -> bool:
        """Whether no argument is a variable."""
        return not any(is_variable(a) for a in self.args)

    def substitute(self, sigma: Mapping[str, str]) -> Atom:
        """The atom with variables replaced by ``sigma`` (unmapped arguments kept)."""
        return Atom(self.predicate, tuple(sigma.get(a, a) for a in self.args))

    def __str__(self) -> str:
        return f"{self.predicate}({','.join(self.args)})"

    __repr__ = __str__


@dataclasses.dataclass(frozen=True, order=True)
class Literal:
    """An atom or its negation.

    Attributes:
        atom: The atom.
        positive: ``False`` for a negated literal (written ``-atom``).
    """

    atom: Atom
    positive: bool = True

    def substitute(self, sigma: Mapping[str, str]) -> Literal:
        """The literal with variables replaced by ``sigma``."""
        return Literal(self.atom.substitute(sigma), self.positive)

    def holds(self, state: State) -> bool:
        """Whether the (ground) literal is true in a closed-world state."""
        return (self.atom in state) == self.positive

    def negated(self) -> Literal:
        """The opposite literal."""
        return Literal(self.atom, not self.positive)

    def __str__(self) -> str:
        return ("" if self.positive else "-") + str(self.atom)

    __repr__ = __str__


State = frozenset[Atom]


def parse_atom(text: str | Atom, where: str = "") -> Atom:
    """Parse ``pred(a,b)`` (or ``pred`` / ``pred()`` for a nullary atom).

    Args:
        text: The atom text (an :class:`Atom` is returned as is).
        where: Where the text came from, for the error message (``"transition 3, action"``).

    Returns:
        The atom.

    Raises:
        RelationalError: If the text is not an atom.
    """
    if isinstance(text, Atom):
        return text
    at = f"{where}: " if where else ""
    if not isinstance(text, str):
        raise RelationalError(f"{at}expected an atom string like 'on(a,b)', got {text!r}")
    m = _ATOM.match(text)
    if m is None:
        raise RelationalError(f"{at}not an atom: {text!r} (expected 'pred(a,b)')")
    pred, inner = m.group(1), m.group(2)
    if pred.startswith("-"):
        raise RelationalError(f"{at}not an atom: {text!r} (a negation is a literal)")
    args: tuple[str, ...] = ()
    if inner:
        args = tuple(a.strip() for a in inner.split(","))
        bad = [a for a in args if not _ARG.match(a)]
        if bad:
            raise RelationalError(f"{at}bad argument {bad[0]!r} in atom {text!r}")
    return Atom(pred, args)


def parse_literal(text: str | Literal, where: str = "") -> Literal:
    """Parse ``pred(a,b)`` or ``-pred(a,b)`` (also ``¬pred(a,b)``).

    Raises:
        RelationalError: If the text is not a literal.
    """
    if isinstance(text, Literal):
        return text
    if not isinstance(text, str):
        raise RelationalError(f"{where + ': ' if where else ''}expected a literal, got {text!r}")
    s = text.strip()
    positive = True
    if s[:1] in ("-", "¬", "~"):
        positive, s = False, s[1:]
    return Literal(parse_atom(s, where), positive)


def parse_state(atoms: Iterable[str | Atom], where: str = "") -> State:
    """A closed-world state from atom strings; every atom must be ground.

    Raises:
        RelationalError: If an atom is malformed or has a variable.
    """
    if isinstance(atoms, str):
        raise RelationalError(
            f"{where + ': ' if where else ''}a state is a collection of atoms, not one string "
            f"({atoms!r})"
        )
    out = []
    for a in atoms:
        atom = parse_atom(a, where)
        if not atom.ground:
            raise RelationalError(
                f"{where + ': ' if where else ''}state atom {atom} has a variable"
            )
        out.append(atom)
    return frozenset(out)


def objects_of(*parts: Iterable[Atom] | Atom) -> frozenset[str]:
    """The objects (non-variable arguments) mentioned by atoms, states or actions."""
    out: set[str] = set()
    for p in parts:
        for a in [p] if isinstance(p, Atom) else p:
            out.update(x for x in a.args if not is_variable(x))
    return frozenset(out)


@dataclasses.dataclass(frozen=True)
class Transition:
    """One experienced step: ``(state, action, next_state)``.

    Attributes:
        state: True atoms before the action.
        action: The ground action atom.
        next_state: True atoms after it.
    """

    state: State
    action: Atom
    next_state: State

    @property
    def objects(self) -> frozenset[str]:
        """Every object mentioned by the transition."""
        return objects_of(self.state, self.action, self.next_state)


def parse_transition(
    t: Transition | tuple[Iterable[str | Atom], str | Atom, Iterable[str | Atom]],
    where: str = "",
) -> Transition:
    """A :class:`Transition` from a ``(state, action, next_state)`` triple of strings.

    Raises:
        RelationalError: If a part is malformed (the message names it).
    """
    if isinstance(t, Transition):
        return t
    try:
        s, a, s2 = t
    except (TypeError, ValueError):
        raise RelationalError(
            f"{where + ': ' if where else ''}a transition is (state, action, next_state), got {t!r}"
        ) from None
    pre = f"{where}, " if where else ""
    action = parse_atom(a, f"{pre}action")
    if not action.ground:
        raise RelationalError(f"{pre}action: {action} has a variable")
    return Transition(parse_state(s, f"{pre}state"), action, parse_state(s2, f"{pre}next_state"))


@dataclasses.dataclass(frozen=True, kw_only=True)
class Signature:
    """The predicates (with arities) and actions a domain knows.

    Example:
        >>> sig = Signature(predicates={"on": 2, "inhand": 1}, actions={"grab": 1})
        >>> sig.check(parse_transition((["on(a,b)"], "grab(a)", ["inhand(a)"])))

    Attributes:
        predicates: State predicate -> arity.
        actions: Action predicate -> arity.
    """

    predicates: Mapping[str, int]
    actions: Mapping[str, int]

    @classmethod
    def infer(cls, transitions: Iterable[Transition]) -> Signature:
        """The signature seen in transitions; an arity clash is an error.

        Raises:
            RelationalError: If a predicate is used with two arities (names the transition).
        """
        preds: dict[str, int] = {}
        acts: dict[str, int] = {}
        for i, t in enumerate(transitions):
            for part, atoms in (("state", t.state), ("next_state", t.next_state)):
                for a in atoms:
                    _note(preds, a, f"transition {i}, {part}")
            _note(acts, t.action, f"transition {i}, action")
        return cls(predicates=preds, actions=acts)

    def check(self, t: Transition, where: str = "") -> None:
        """Raise if a transition uses unknown predicates/actions or wrong arities.

        Raises:
            RelationalError: Naming the transition part and the atom.
        """
        pre = f"{where}, " if where else ""
        for part, atoms in (("state", t.state), ("next_state", t.next_state)):
            for a in sorted(atoms):
                self._check(self.predicates, a, f"{pre}{part}", "predicate")
        self._check(self.actions, t.action, f"{pre}action", "action")

    @staticmethod
    def _check(
        table: Mapping[str, int], a: Atom, where: str, kind: typing.Literal["predicate", "action"]
    ) -> None:
        if a.predicate not in table:
            raise RelationalError(
                f"{where}: unknown {kind} {a.predicate!r} in {a}; known: {sorted(table)}"
            )
        if table[a.predicate] != a.arity:
            raise RelationalError(
                f"{where}: {a} has {a.arity} arguments but {a.predicate!r} takes "
                f"{table[a.predicate]}"
            )


def _note(table: dict[str, int], a: Atom, where: str) -> None:
    k = table.setdefault(a.predicate, a.arity)
    if k != a.arity:
        raise RelationalError(
            f"{where}: {a} has {a.arity} arguments but {a.predicate!r} was used with {k}"
        )
