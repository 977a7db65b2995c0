"""Beliefs of the planner: independent atom marginals and their columns in a tensor.

A *belief* is a probability per ground atom (closed world: a missing atom is 0), given as a
mapping ``{atom: p}`` or as the set of true atoms (a 0/1 belief). :func:`parse_belief` checks one;
:class:`AtomIndex` gives each ground atom its column in an ``N x A`` belief tensor.

Example:
    >>> b = parse_belief({"inside(b1,t2)": 0.7, "ball(b1)": 1})
    >>> idx = AtomIndex(sorted(b))
    >>> idx.atoms, idx["inside(b1,t2)"]
    ((ball(b1), inside(b1,t2)), 1)
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping

from torchsym.errors import RelationalError
from torchsym.relational.atoms import Atom, parse_atom

__all__ = ["AtomDict", "AtomIndex", "Belief", "parse_belief"]

Belief = Mapping[str | Atom, float] | Iterable[str | Atom]
"""A belief: ground atom -> probability (missing atoms: 0), or a set of true atoms."""


class AtomIndex:
    """Column positions of ground atoms in a belief tensor (``N x A``).

    Args:
        atoms: The ground atoms, in column order (duplicates are dropped).

    Example:
        >>> idx = AtomIndex([parse_atom("on(a,b)"), parse_atom("ball(a)")])
        >>> len(idx), idx["ball(a)"], "on(b,a)" in idx
        (2, 1, False)
    """

    def __init__(self, atoms: Iterable[Atom]) -> None:
        self._pos: dict[Atom, int] = {}
        for a in atoms:
            self._pos.setdefault(a, len(self._pos))
        self.atoms: tuple[Atom, ...] = tuple(self._pos)

    def __len__(self) -> int:
        return len(self.atoms)

    def __contains__(self, atom: object) -> bool:
        if isinstance(atom, str):
            atom = parse_atom(atom)
        return atom in self._pos

    def __getitem__(self, atom: Atom | str) -> int:
        return self._pos[parse_atom(atom)]

    def get(self, atom: Atom | str, default: int | None = None) -> int | None:
        """The column of an atom, or ``default`` if it is not indexed."""
        return self._pos.get(parse_atom(atom), default)

    def extended(self, atoms: Iterable[Atom]) -> AtomIndex:
        """This index with further atoms appended (existing columns unchanged)."""
        return AtomIndex(itertools.chain(self.atoms, atoms))


def parse_belief(belief: Belief, where: str = "belief") -> dict[Atom, float]:
    """Atom -> probability from a mapping or a set of true atoms.

    Args:
        belief: ``{atom: p}`` (str or :class:`Atom` keys) or an iterable of true atoms.
        where: For error messages.

    Returns:
        Ground atom -> probability in ``[0, 1]``.

    Raises:
        RelationalError: If a probability is not a number in ``[0, 1]`` (names the atom), or an
            atom is malformed or not ground (a ``ValueError``).

    Example:
        >>> parse_belief({"inside(b1,t2)": 0.7, "ball(b1)": 1})
        {inside(b1,t2): 0.7, ball(b1): 1.0}
    """
    items: Iterable[tuple[str | Atom, object]]
    if isinstance(belief, str):
        raise RelationalError(f"{where}: expected a mapping or a set of atoms, got {belief!r}")
    items = belief.items() if isinstance(belief, Mapping) else ((a, 1.0) for a in belief)
    out: dict[Atom, float] = {}
    for key, value in items:
        atom = parse_atom(key, where)
        if not atom.ground:
            raise RelationalError(f"{where}: atom {atom} has a variable")
        try:
            p = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise RelationalError(
                f"{where}: probability of {atom} is not a number: {value!r}"
            ) from None
        if not (0.0 <= p <= 1.0):  # also NaN
            raise RelationalError(f"{where}: probability of {atom} must be in [0, 1], got {p}")
        if atom in out and out[atom] != p:
            raise RelationalError(f"{where}: {atom} given twice ({out[atom]} and {p})")
        out[atom] = p
    return out


class AtomDict(dict):  # type: ignore[type-arg]
    """A dict keyed by :class:`Atom` that also accepts atom strings.

    Example:
        >>> d = AtomDict({parse_atom("on(a,b)"): 0.5})
        >>> d["on(a,b)"], d.get("on(b,a)")
        (0.5, None)
    """

    def __getitem__(self, key: object) -> float:
        return super().__getitem__(parse_atom(key) if isinstance(key, str) else key)

    def get(self, key: object, default: float | None = None) -> float | None:  # type: ignore[override]
        """The probability of an atom (or its string), or ``default`` if it is not indexed."""
        return super().get(parse_atom(key) if isinstance(key, str) else key, default)
