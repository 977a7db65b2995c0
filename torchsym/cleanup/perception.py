"""What the robot perceives of the clean-up world: its symbolic state and belief.

The symbolic state of a :class:`~torchsym.cleanup.snapshot.Snapshot` holds

- type and colour atoms of every object, the held one included: ``box(X)``, ``ball(X)``,
  ``tray(X)`` and ``red(X)``, ``blue(X)`` (boxes and balls have random colours and may be red
  or blue too);
- ``inhand(X)`` for the held object;
- ``on(X,Y)`` by the oracle (:data:`scenegen.oracles.ORACLES`) over ordered pairs of objects
  on the table;
- ``inside(X,T)`` for every object X on the table that is not a tray and every tray T, by the
  *grounding*: ``"oracle"`` (0 or 1) or a learned :class:`~torchsym.symbols.symbol.Symbol` (its
  probability; the state holds the atom when it exceeds 0.5).

The held object is not on the table: no ``on`` or ``inside`` atom mentions it. The *belief* is
the state's atoms with probability 1 plus every ``inside`` pair with its probability.
:func:`perceive` does many snapshots with one classifier call; :func:`observe` does one.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

from scenegen.oracles import ORACLES
from scenegen.scene import Scene
from scenegen.shapes import Tray
from torchsym.cleanup.snapshot import Snapshot
from torchsym.relational.atoms import Atom, State
from torchsym.symbols.features import Situation
from torchsym.symbols.symbol import Symbol

__all__ = ["COLOR_PREDICATES", "Grounding", "observe", "perceive"]

COLOR_PREDICATES = ("red", "blue")
"""The colours the robot perceives as atoms (the trays' colours)."""

Grounding = str | Symbol
"""A grounding of ``inside``: ``"oracle"`` or a learned binary :class:`Symbol`."""


def _check_grounding(grounding: Grounding) -> None:
    if isinstance(grounding, str):
        if grounding != "oracle":
            raise ValueError(
                f"grounding: expected 'oracle' or a learned inside Symbol, got {grounding!r}"
            )
        return
    if not isinstance(grounding, Symbol) or grounding.arity != 2:
        raise ValueError(
            f"grounding: expected 'oracle' or a binary Symbol, got {type(grounding).__name__}"
        )


def _fixed_atoms(snap: Snapshot) -> set[Atom]:
    """Type, colour, inhand and on atoms (everything but inside)."""
    out: set[Atom] = set()
    for o in snap.objects:
        out.add(Atom(o.kind, (o.name,)))
        if o.color in COLOR_PREDICATES:
            out.add(Atom(str(o.color), (o.name,)))
    if snap.held is not None:
        out.add(Atom("inhand", (snap.held.name,)))
    on = ORACLES["on"]
    scene = snap.scene
    for x, y in itertools.permutations(scene.names, 2):
        if on(scene, x, y):
            out.add(Atom("on", (x, y)))
    return out


def _inside_pairs(scene: Scene) -> list[tuple[str, str]]:
    trays = [o.name for o in scene if isinstance(o.shape, Tray)]
    return [(o.name, t) for o in scene if not isinstance(o.shape, Tray) for t in trays]


def perceive(
    snapshots: Sequence[Snapshot], grounding: Grounding = "oracle"
) -> list[tuple[State, dict[Atom, float]]]:
    """The perceived states and beliefs of many snapshots (one classifier call for all).

    Args:
        snapshots: ``N`` true worlds.
        grounding: ``"oracle"`` or a learned ``inside`` :class:`Symbol`.

    Returns:
        ``N`` pairs ``(state, belief)``: the belief maps every atom of the state to 1 and every
        ``inside(X,T)`` pair (X on the table, not a tray; T a tray) to its probability.

    Raises:
        ValueError: For a grounding that is neither ``"oracle"`` nor a binary symbol.
    """
    _check_grounding(grounding)
    pairs = [_inside_pairs(s.scene) for s in snapshots]
    if isinstance(grounding, str):
        inside = ORACLES["inside"]
        probs = [
            [float(inside(s.scene, *p)) for p in ps] for s, ps in zip(snapshots, pairs, strict=True)
        ]
    else:
        flat = [Situation(s.scene, p) for s, ps in zip(snapshots, pairs, strict=True) for p in ps]
        p_all = grounding.probability(flat).reshape(-1).tolist() if flat else []
        probs, i = [], 0
        for ps in pairs:
            probs.append([float(v) for v in p_all[i : i + len(ps)]])
            i += len(ps)
    out = []
    for snap, ps, pr in zip(snapshots, pairs, probs, strict=True):
        atoms = _fixed_atoms(snap)
        belief: dict[Atom, float] = dict.fromkeys(atoms, 1.0)
        for (x, t), p in zip(ps, pr, strict=True):
            a = Atom("inside", (x, t))
            belief[a] = p
            if p > 0.5:
                atoms.add(a)
        out.append((frozenset(atoms), belief))
    return out


def observe(snapshot: Snapshot, grounding: Grounding = "oracle") -> tuple[State, dict[Atom, float]]:
    """The perceived state and belief of one snapshot (see :func:`perceive`)."""
    return perceive([snapshot], grounding)[0]
