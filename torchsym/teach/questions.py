"""A teaching session's questions: what is on screen, in words and in pictures.

:class:`Question` is the question on screen (its id, the situation, the learner's belief and
expected gain, how the robot built it); :func:`object_labels` gives the objects readable names
(``"ball 1"``), :func:`describe_situation` a text description for the terminal and
:func:`render_question` two pictures for the page.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from pathlib import Path

from scenegen.scene import Scene
from torchsym.active.base import Build, Offer, Proposal
from torchsym.symbols.features import Situation
from torchsym.teach.records import Phase

__all__ = [
    "VIEWS",
    "Question",
    "describe_situation",
    "object_labels",
    "render_question",
]

VIEWS: tuple[tuple[str, float, float], ...] = (("front", 25.0, -60.0), ("above", 62.0, 35.0))
"""The two viewpoints of a question's pictures: ``(name, elevation, azimuth)`` in degrees."""


def object_labels(scene: Scene) -> dict[str, str]:
    """Readable names of a scene's objects: kind and number, ``{"s1": "ball 1", ...}``.

    The number is the one the scene name ends with (``c2`` is ``cylinder 2``) where those
    are distinct within the kind; otherwise objects are numbered per kind in scene order.

    Example:
        >>> from scenegen.samplers import sample_scenes
        >>> scene = next(sample_scenes("on", 1, seed=0))
        >>> sorted(object_labels(scene).items())[:2]
        [('b1', 'box 1'), ('c1', 'cylinder 1')]
    """
    by_kind: dict[str, list[str]] = {}
    for o in scene.objects:
        by_kind.setdefault(o.kind, []).append(o.name)
    out = {}
    for kind, names in by_kind.items():
        numbers = [re.search(r"(\d+)$", n) for n in names]
        digits = [m.group(1).lstrip("0") or "0" for m in numbers if m is not None]
        ordinal = len(digits) < len(names) or len(set(digits)) < len(digits)
        for i, n in enumerate(names):
            out[n] = f"{kind} {i + 1 if ordinal else digits[i]}"
    return {o.name: out[o.name] for o in scene.objects}


def _readable_scene(scene: Scene) -> Scene:
    """The scene with its objects (and query) renamed to their readable names."""
    labels = object_labels(scene)
    objs = tuple(dataclasses.replace(o, name=labels[o.name]) for o in scene.objects)
    query = scene.query
    if query is not None:
        query = dataclasses.replace(query, args=tuple(labels[a] for a in query.args))
    return dataclasses.replace(scene, objects=objs, query=query)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Question:
    """The question on screen.

    Attributes:
        id: Identifies the question in answers (its number and bank index).
        number: 1-based number of the question in the session.
        phase: ``"initial"`` (looking for a first positive) or ``"query"``.
        index: Index of the situation in the bank.
        situation: The situation asked about.
        symbol: The symbol's name.
        belief: The model's probability that the symbol holds here (``None`` in the
            initial phase).
        gain: The acquisition value, how much the learner expects to learn (``None`` in the
            initial phase).
        asked: When it was first shown (Unix seconds).
        offer: The situation as the candidate source gave it (its features are what the
            learner learns from).
        proposal: The learner's proposal (``None`` in the initial phase).
    """

    id: str
    number: int
    phase: Phase
    index: int
    situation: Situation
    symbol: str
    belief: float | None
    gain: float | None
    asked: float
    offer: Offer
    proposal: Proposal | None = None

    @property
    def build(self) -> Build | None:
        """How the robot built ``situation``, else ``None``.

        In robot sessions ``index`` is then the chosen re-arrangement among the question's
        candidates.
        """
        return self.offer.build

    @property
    def names(self) -> tuple[str, ...]:
        """Readable names of the arguments, e.g. ``("ball 1", "box 1")``."""
        labels = object_labels(self.situation.scene)
        return tuple(labels[a] for a in self.situation.args)

    @property
    def text(self) -> str:
        """The question in words: ``"Is on(ball 1, box 1) true here?"``."""
        return f"Is {self.symbol}({', '.join(self.names)}) true here?"

    @property
    def build_text(self) -> str | None:
        """How the robot built the situation, in words (``None`` if it did not)."""
        b = self.build
        if b is None:
            return None
        return (
            f"the robot built this in {b.operations} operations ({b.failed_operations} "
            f"failed, {b.seconds:.1f} s); what it sensed is {b.feature_error:.3f} (feature "
            "distance) from what it planned"
        )


def describe_situation(situation: Situation) -> list[str]:
    """A text description of a situation, one line per object (for the terminal).

    Each line names the object (readable name and scene name), its position in cm, its size
    and its tilt; the situation's arguments are marked with ``*``.
    """
    labels = object_labels(situation.scene)
    lines = []
    for o in situation.scene.objects:
        x, y, z = (100.0 * float(v) for v in o.position)
        size = 200.0 * float(max(o.shape.half_extents()))
        tilt = o.tilt()
        mark = "*" if o.name in situation.args else " "
        color = f" {o.color}" if o.color else ""
        where = f"at x {x:+6.1f} y {y:+6.1f} z {z:5.1f} cm, size {size:4.1f} cm"
        lean = "" if tilt is None else f", tilted {math.degrees(tilt):4.1f} deg"
        lines.append(f"{mark} {labels[o.name]:<11} ({o.name}{color}) {where}{lean}")
    return lines


def render_question(question: Question, folder: str | os.PathLike[str]) -> list[Path]:
    """Draw a question's situation from the two :data:`VIEWS` into PNG files.

    The objects carry their readable names; the arguments are outlined and in bold.

    Args:
        question: The question.
        folder: Where to write (created if needed); files are ``q0003-front.png`` etc.

    Returns:
        The PNG paths, one per view.
    """
    from scenegen.render import render_scene

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    scene = _readable_scene(question.situation.scene)
    out = []
    for name, elev, azim in VIEWS:
        path = folder / f"q{question.number:04d}-{name}.png"
        if not path.exists():
            tmp = path.with_name(path.name + ".tmp")
            render_scene(
                scene,
                tmp,
                elev=elev,
                azim=azim,
                size=(5.2, 4.0),
                dpi=90,
                title=f"{question.text}  ({name})",
                highlight=question.names,
            )
            os.replace(tmp, path)  # never a half-written picture on a page
        out.append(path)
    return out
