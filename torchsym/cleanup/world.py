"""The clean-up world of the paper's experiment 3 (Fig. 4): a table and the robot's hand.

:class:`CleanupWorld` holds the true geometry, a :class:`~scenegen.scene.Scene` of what is on
the table (a clean-up table from :func:`scenegen.samplers.sample_scenes`: tray ``t1`` red,
``t2`` blue, 3-6 boxes ``b*`` and balls ``s*``), and the object in the hand, which is off the
table. Three motor primitives change it, each a method and each callable by its action atom
through :meth:`CleanupWorld.step`:

- ``closeHandAround(X)``: grab X. Needs an empty hand and X neither a tray nor unknown. Fails
  (nothing changes) with probability :attr:`CleanupNoise.grasp_failure`. The grabbed object
  leaves the table; whatever rested on it falls onto what is below (the settle rules of
  :func:`scenegen.settle.settle_scene`).
- ``openHandOver(X)``: release the held object over X (X another object on the table).

  - X a tray: the hand aims at the free spot of the tray's floor farthest from the objects
    already in it and releases with placement noise, a world-xy offset
    ``N(0, place_sigma^2 I)``. If the object's centre lands within the tray's inner area it
    slides (or rolls) against the walls as needed and comes to rest on the floor or on what is
    below it; if it lands beyond the inner wall it ends on the table beside the tray. A ball
    also rolls out of the tray with probability :attr:`CleanupNoise.roll_out` (it ends beside
    the tray, on the side it was released towards).
  - X a box or a ball: the hand aims at the centre of X's top and releases with the same
    noise; the object lands on top of X if it is steady there, else it falls beside it (on the
    table, at the free spot nearest to where it was).
- ``openHandAt(X)``: X is the held object: release it at a random free spot of the table.

An invalid action (an open with an empty hand, a close with a full one, closing around a tray,
opening over the held object itself or an unknown object, ``openHandAt`` of an object that is
not held) changes nothing: the rules must learn that. A release that the settle rules cannot
make steady (no free spot left) also changes nothing. The result of every release is settled
analytically (:func:`~scenegen.settle.settle_scene` with ``method="analytic"``, about 10 ms a
step); pass a :class:`~scenegen.settle.SettleConfig` with ``method="mujoco"`` to simulate
instead.

What the robot perceives is :mod:`torchsym.cleanup.perception` (:meth:`CleanupWorld.observe`);
the reward is :mod:`torchsym.cleanup.goals` (:meth:`CleanupWorld.in_place`).

Example:
    >>> from scenegen.samplers import sample_scenes
    >>> world = CleanupWorld(next(sample_scenes("cleanup", 1, seed=0)), seed=0)
    >>> sorted(a for a in map(str, world.observe()[0]) if a.startswith(("tray", "red")))
    ['red(t1)', 'tray(t1)', 'tray(t2)']
    >>> state = world.step("closeHandAround(b1)")
    >>> world.held, parse_atom("inhand(b1)") in state
    ('b1', True)
    >>> world.step("closeHandAround(b2)") == state  # the hand is full: nothing changes
    True
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from scenegen.collision import signed_distance
from scenegen.errors import Retry, SettleError
from scenegen.samplers.placement import Workspace, free_spot, yaw
from scenegen.scene import Scene, SceneObject
from scenegen.settle import SettleConfig, settle_scene
from scenegen.shapes import Ball, Box, Tray
from scenegen.transforms import quat_from_matrix, quat_multiply
from torchsym.cleanup.goals import objects_in_place
from torchsym.cleanup.perception import Grounding, observe
from torchsym.cleanup.snapshot import Snapshot
from torchsym.relational.atoms import Atom, State, parse_atom

__all__ = ["ACTIONS", "CleanupNoise", "CleanupWorld"]

ACTIONS = ("closeHandAround", "openHandOver", "openHandAt")
"""The motor primitives, each an action predicate of arity 1."""

Array = NDArray[np.float64]


@dataclasses.dataclass(frozen=True, kw_only=True)
class CleanupNoise:
    """The noise of the motor primitives.

    Attributes:
        grasp_failure: Probability that ``closeHandAround`` fails (nothing changes).
        place_sigma: Standard deviation (metres) of the release point, per world axis x, y.
        roll_out: Probability that a ball released over a tray rolls out of it.
        yaw_sigma: Standard deviation (radians) of the turn of a released object about the
            vertical.
    """

    grasp_failure: float = 0.1
    place_sigma: float = 0.015
    roll_out: float = 0.1
    yaw_sigma: float = math.radians(10.0)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"CleanupNoise.{f.name} must be a finite number, got {v!r}")
            if v < 0:
                raise ValueError(f"CleanupNoise.{f.name} must be >= 0, got {v!r}")
        for name in ("grasp_failure", "roll_out"):
            if getattr(self, name) > 1:
                raise ValueError(
                    f"CleanupNoise.{name} is a probability in [0, 1], got {getattr(self, name)}"
                )

    @classmethod
    def none(cls) -> CleanupNoise:
        """Every action succeeds exactly as intended."""
        return cls(grasp_failure=0.0, place_sigma=0.0, roll_out=0.0, yaw_sigma=0.0)


class CleanupWorld:
    """A clean-up table, the robot's hand and its three motor primitives.

    Args:
        scene: The initial table (e.g. from ``sample_scenes("cleanup", n, seed)``); nothing is
            held at the start.
        seed: Seed (or a ``numpy.random.Generator``) of the action noise.
        noise: The noise of the primitives (default :class:`CleanupNoise`).
        settle: How releases are settled (default analytic).

    Attributes:
        scene: What is on the table now.
        held_object: The object in the hand (off the table), or ``None``.
        last_event: What the last action did, in words (for logs).
    """

    def __init__(
        self,
        scene: Scene,
        seed: int | np.random.Generator = 0,
        noise: CleanupNoise | None = None,
        settle: SettleConfig | None = None,
    ) -> None:
        if not isinstance(scene, Scene):
            raise TypeError(f"CleanupWorld: scene must be a Scene, got {type(scene).__name__}")
        self.scene = scene
        self._names = tuple(scene.names)
        self.held_object: SceneObject | None = None
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.noise = noise if noise is not None else CleanupNoise()
        self.settle_config = settle if settle is not None else SettleConfig(method="analytic")
        self.last_event = "start"

    # ------------------------------------------------------------------ state
    @property
    def held(self) -> str | None:
        """The name of the held object, or ``None``."""
        return None if self.held_object is None else self.held_object.name

    @property
    def names(self) -> list[str]:
        """Every object's name, in the order of the initial scene."""
        return list(self._names)

    def snapshot(self) -> Snapshot:
        """The true world now (immutable)."""
        return Snapshot(scene=self.scene, held=self.held_object)

    def restore(self, snapshot: Snapshot) -> None:
        """Put the world back into a snapshot's state (the noise stream is not rewound).

        Raises:
            ValueError: If the snapshot holds other objects than the world.
        """
        if sorted(snapshot.names) != sorted(self._names):
            raise ValueError(
                f"restore: the snapshot's objects {snapshot.names} are not the world's "
                f"{list(self._names)}"
            )
        self.scene, self.held_object = snapshot.scene, snapshot.held

    def actions(self) -> list[Atom]:
        """Every ground action: each primitive applied to each object (many are invalid)."""
        return [Atom(a, (n,)) for a in ACTIONS for n in self.names]

    def valid_actions(self) -> list[Atom]:
        """The actions that can change something now (what a random explorer tries most)."""
        if self.held_object is None:
            return [
                Atom("closeHandAround", (o.name,))
                for o in self.scene
                if not isinstance(o.shape, Tray)
            ]
        return [Atom("openHandOver", (n,)) for n in self.scene.names] + [
            Atom("openHandAt", (self.held_object.name,))
        ]

    def observe(self, grounding: Grounding = "oracle") -> tuple[State, dict[Atom, float]]:
        """The symbolic state and belief the robot perceives (see the module docstring).

        Args:
            grounding: ``"oracle"`` or a learned ``inside`` :class:`Symbol`.

        Returns:
            ``(state, belief)``.
        """
        return observe(self.snapshot(), grounding)

    def in_place(self) -> int:
        """:func:`objects_in_place` of the world now."""
        return objects_in_place(self)

    # ------------------------------------------------------------------ acting
    def step(self, action: Atom | str) -> State:
        """Apply an action atom (``closeHandAround(b1)``) and return the oracle state after.

        Raises:
            RelationalError: If the action is not an atom.
        """
        a = parse_atom(action, "action")
        fn = {
            "closeHandAround": self.closeHandAround,
            "openHandOver": self.openHandOver,
            "openHandAt": self.openHandAt,
        }.get(a.predicate)
        if fn is None or a.arity != 1:
            self.last_event = f"{a}: unknown action, nothing changes"
        else:
            fn(a.args[0])
        return self.observe()[0]

    def closeHandAround(self, x: str) -> bool:  # noqa: N802 - the paper's primitive name
        """Grab X (see the module docstring).

        Returns:
            Whether anything changed.
        """
        if self.held_object is not None:
            return self._nothing(f"closeHandAround({x}): the hand holds {self.held}")
        if x not in self.scene:
            return self._nothing(f"closeHandAround({x}): no such object on the table")
        if isinstance(self.scene[x].shape, Tray):
            return self._nothing(f"closeHandAround({x}): a tray cannot be grabbed")
        if self.rng.random() < self.noise.grasp_failure:
            return self._nothing(f"closeHandAround({x}): the grasp failed")
        obj = self.scene[x]
        rest = self.scene.replace(objects=tuple(o for o in self.scene if o.name != x))
        try:
            settled, outcome = settle_scene(rest, None, self.settle_config)
        except SettleError as e:  # pragma: no cover - removing an object frees room
            return self._nothing(f"closeHandAround({x}): {e}")
        self.scene, self.held_object = settled, obj
        self.last_event = "; ".join((f"grabbed {x}", *outcome.events))
        return True

    def openHandOver(self, x: str) -> bool:  # noqa: N802 - the paper's primitive name
        """Release the held object over X (see the module docstring).

        Returns:
            Whether anything changed.
        """
        h = self.held_object
        if h is None:
            return self._nothing(f"openHandOver({x}): the hand is empty")
        if x not in self.scene:
            what = "the held object itself" if x == h.name else "no such object on the table"
            return self._nothing(f"openHandOver({x}): {what}")
        target = self.scene[x]
        noise = self.rng.normal(0.0, 1.0, size=2) * self.noise.place_sigma
        if isinstance(target.shape, Tray):
            rolls = isinstance(h.shape, Ball) and self.rng.random() < self.noise.roll_out
            placed, how = self._over_tray(h, target, noise, rolls)
        else:
            placed, how = self._over_object(self._turned(h), target, noise), f"over {x}"
        return self._release(placed, how)

    def openHandAt(self, x: str) -> bool:  # noqa: N802 - the paper's primitive name
        """Release the held object X at a random free spot of the table.

        Returns:
            Whether anything changed.
        """
        h = self.held_object
        if h is None or h.name != x:
            return self._nothing(f"openHandAt({x}): {x} is not in the hand")
        obj = self._turned(h)
        try:
            placed = free_spot(
                self.rng, Workspace(self.scene.table), list(self.scene), obj, obj.quaternion
            )
        except Retry:
            return self._nothing(f"openHandAt({x}): no free spot on the table")
        return self._release(placed, "on the table")

    # ------------------------------------------------------------------ helpers
    def _nothing(self, why: str) -> bool:
        self.last_event = f"{why}: nothing changes"
        return False

    def _turned(self, h: SceneObject) -> SceneObject:
        """The held object turned about the vertical by the yaw noise."""
        if self.noise.yaw_sigma == 0.0 or isinstance(h.shape, Ball):
            return h
        q = quat_multiply(yaw(float(self.rng.normal(0.0, self.noise.yaw_sigma))), h.quaternion)
        return h.moved(quaternion=q / np.linalg.norm(q))

    def _release(self, placed: SceneObject, how: str) -> bool:
        scene = self.scene.replace(objects=(*self.scene.objects, placed))
        try:
            settled, outcome = settle_scene(scene, placed.name, self.settle_config)
        except SettleError as e:
            return self._nothing(f"release of {placed.name} {how}: {e}")
        self.scene, self.held_object = settled, None
        self.last_event = "; ".join((f"released {placed.name} {how}", *outcome.events))
        return True

    def _landing(self, obj: SceneObject, xy: Array, ignore: str | None, floor: float) -> float:
        """Height at which the object, lowered straight down at ``xy``, first touches a top.

        The highest top of an object under it whose geometry it would actually hit (not just
        its bounding box); at least ``floor``. One object is ignored (the tray it goes into).
        """
        h = obj.world_half_extents()
        lo, hi = xy - h[:2], xy + h[:2]
        tops = []
        for o in self.scene:
            if o.name == ignore:
                continue
            olo, ohi = o.aabb()
            if np.all(olo[:2] < hi) and np.all(lo < ohi[:2]) and o.top_z() > floor:
                tops.append((o.top_z(), o))
        for z, o in sorted(tops, key=lambda t: -t[0]):
            if signed_distance(self._at(obj, xy, z - 2e-3), o) < 0.0:
                return z
        return floor

    def _at(self, obj: SceneObject, xy: Array, bottom: float) -> SceneObject:
        h = obj.world_half_extents()
        return obj.moved(np.array([xy[0], xy[1], bottom + h[2]]))

    def _over_object(self, obj: SceneObject, target: SceneObject, noise: Array) -> SceneObject:
        xy = target.position[:2] + noise
        return self._at(obj, xy, self._landing(obj, xy, None, 0.0))

    def _over_tray(
        self, h: SceneObject, tray: SceneObject, noise: Array, rolls: bool
    ) -> tuple[SceneObject, str]:
        shape = tray.shape
        if not isinstance(shape, Tray):
            raise TypeError(f"_over_tray: {tray.name} is a {tray.kind}, not a tray")
        rot = tray.rotation[:2, :2]
        inner = shape.inner_half_extents()[:2]
        # the intended placement: a box laid flat along the tray's axes, at the best free spot
        best = max((self._aim(o, tray) for o in _flat_in_tray(h, tray)), key=lambda t: t[0])
        obj = self._turned(best[2])
        ext = _half_in(obj, tray.rotation)[:2]
        room = np.maximum(inner - ext - 1e-3, 0.0)
        local = best[1] + rot.T @ noise
        if rolls or np.any(np.abs(local) >= inner):
            # beyond the inner wall (or a ball rolling out): beside the tray, on the table
            k = int(np.argmax(np.abs(local) / inner))
            side = math.copysign(1.0, local[k]) if local[k] != 0 else 1.0
            outer = 0.5 * np.asarray(shape.extents[:2], dtype=np.float64)
            local = np.clip(local, -outer, outer)
            local[k] = side * (outer[k] + ext[k] + 0.005)
            xy = tray.position[:2] + rot @ local
            why = "rolled out of" if rolls else "missed"
            return self._at(obj, xy, 0.0), f"over {tray.name} ({why} it)"
        local = np.clip(local, -room, room)  # it slides or rolls against the wall
        xy = tray.position[:2] + rot @ local
        floor = tray.bottom_z() + shape.wall
        return self._at(obj, xy, self._landing(obj, xy, tray.name, floor)), f"into {tray.name}"

    def _aim(self, obj: SceneObject, tray: SceneObject) -> tuple[float, Array, SceneObject]:
        """The floor spot (tray-local xy) farthest from the objects already in the tray.

        Returns:
            ``(clearance, local xy, obj)``; the clearance is the smallest xy gap to another
            object in the tray (``inf`` if there is none, negative if the spot overlaps one).
        """
        shape = tray.shape
        if not isinstance(shape, Tray):
            raise TypeError(f"_aim: {tray.name} is a {tray.kind}, not a tray")
        ext = _half_in(obj, tray.rotation)[:2]
        room = shape.inner_half_extents()[:2] - ext - 1e-3
        if np.any(room <= 0):
            return -math.inf, np.zeros(2), obj
        outer = 0.5 * np.asarray(shape.extents[:2], dtype=np.float64)
        others = [
            o
            for o in self.scene
            if o.name != tray.name and np.all(np.abs(tray.to_local(o.position)[:2]) < outer)
        ]
        if not others:
            return math.inf, np.zeros(2), obj
        g = np.linspace(-1.0, 1.0, 9)
        local = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2) * room
        c = np.array([tray.to_local(o.position)[:2] for o in others])  # K x 2, tray axes
        e = np.array([_half_in(o, tray.rotation)[:2] for o in others])
        gap = np.max(np.abs(local[:, None] - c[None]) - (ext + e)[None], -1)  # G x K
        score = gap.min(-1) - 1e-6 * np.linalg.norm(local, axis=-1)  # ties: nearest the centre
        i = int(np.argmax(score))
        return float(score[i]), local[i], obj


def _half_in(obj: SceneObject, frame: Array) -> Array:
    """Half extents (shape ``3``) of an object's bounding box along the axes of ``frame``.

    Exact for boxes and balls (a box's own box seen in another frame), else from the world
    bounding box.
    """
    if isinstance(obj.shape, Ball):
        return np.full(3, obj.shape.radius)
    if isinstance(obj.shape, Box):
        return np.abs(frame.T @ obj.rotation) @ obj.shape.half_extents()  # type: ignore[no-any-return]
    return np.abs(frame.T) @ obj.world_half_extents()  # type: ignore[no-any-return]


def _flat_in_tray(obj: SceneObject, tray: SceneObject) -> list[SceneObject]:
    """How the hand means to put an object into a tray.

    A box goes with its shortest edge vertical and its longest along the tray's x or y axis
    (two candidates); anything else keeps its orientation.
    """
    if not isinstance(obj.shape, Box):
        return [obj]
    e = np.asarray(obj.shape.extents, dtype=np.float64)
    lo, mid, hi = (int(i) for i in np.argsort(e, kind="stable"))
    tx, ty = tray.rotation[:, 0].copy(), tray.rotation[:, 1].copy()
    tx[2] = ty[2] = 0.0
    tx, ty = tx / np.linalg.norm(tx), ty / np.linalg.norm(ty)
    out = []
    for along in (tx, ty):
        r = np.zeros((3, 3))
        r[:, lo] = (0.0, 0.0, 1.0)
        r[:, hi] = along
        r[:, mid] = np.cross(r[:, lo], along)
        if np.linalg.det(r) < 0:
            r[:, mid] = -r[:, mid]
        out.append(obj.moved(quaternion=quat_from_matrix(r)))
    return out
