"""Samplers of physically feasible, steady situations, one per symbol task.

Each task sampler builds a scene by construction (objects resting on the table, stacked, in a
tray, leaning) and the scene is kept only if the analytic check
(:func:`scenegen.stability.check_steady`) finds it steady and free of penetration; otherwise
the draw is repeated with the same random stream. Scene ``i`` of a run with seed ``s`` is drawn
from its own stream ``SeedSequence([s, task, i])``, so the same ``seed`` and ``n`` give
byte-identical files, and the first ``k`` scenes do not depend on ``n``.

Tasks: ``upright``, ``on``, ``close``, ``inside`` (each scene carries its ``query``) and
``cleanup`` (the table of the paper's experiment 3). Pass ``objects`` to re-arrange exactly
those objects (the robot can only build scenes from what is on the table).
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from scenegen.errors import Retry, SamplerError
from scenegen.samplers.cleanup import sample_cleanup
from scenegen.samplers.close import sample_close
from scenegen.samplers.inside import sample_inside
from scenegen.samplers.on import sample_on
from scenegen.samplers.placement import round_scene
from scenegen.samplers.upright import sample_upright
from scenegen.scene import Scene, SceneObject, Table
from scenegen.stability import check_steady

__all__ = ["TASKS", "sample_scene", "sample_scenes", "scene_rng"]

Sampler = Callable[[np.random.Generator, Table | None, Sequence[SceneObject] | None], Scene]

TASKS: dict[str, Sampler] = {
    "upright": sample_upright,
    "on": sample_on,
    "close": sample_close,
    "inside": sample_inside,
    "cleanup": sample_cleanup,
}
"""The task samplers by name."""

MAX_DRAWS = 500


def scene_rng(seed: int, task: str, index: int) -> np.random.Generator:
    """The random stream of scene ``index`` of a run with ``seed`` for ``task``.

    ``SeedSequence([seed, crc32(task), index])`` with PCG64: the same on every machine, and
    independent of how many scenes the run makes or how many processes make them.
    """
    tag = zlib.crc32(task.encode())
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, tag, index])))


def sample_scene(
    task: str,
    rng: np.random.Generator,
    table: Table | None = None,
    objects: Sequence[SceneObject] | None = None,
    max_draws: int = MAX_DRAWS,
) -> Scene:
    """One steady scene for a task.

    Args:
        task: A name in :data:`TASKS`.
        rng: Random generator (advanced by the draws).
        table: The table (default 1.2 x 0.8 m).
        objects: Re-arrange exactly these objects instead of making new ones.
        max_draws: How many draws to try before giving up.

    Returns:
        The scene, positions rounded to 1 µm.

    Raises:
        ValueError: For an unknown task or objects that cannot make the task's situation.
        SamplerError: If no steady scene was found within ``max_draws`` draws.
    """
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {sorted(TASKS)}")
    fn = TASKS[task]
    for _ in range(max_draws):
        try:
            scene = round_scene(fn(rng, table, objects))
        except Retry:
            continue
        if check_steady(scene).steady:
            return scene
    raise SamplerError(f"{task}: no steady scene in {max_draws} draws")


def sample_scenes(
    task: str,
    n: int,
    seed: int = 0,
    table: Table | None = None,
    objects: Sequence[SceneObject] | None = None,
) -> Iterator[Scene]:
    """``n`` steady scenes for a task, reproducibly.

    Args:
        task: A name in :data:`TASKS`.
        n: How many scenes.
        seed: The seed; scene ``i`` comes from its own stream ``(seed, task, i)``.
        table: The table (default 1.2 x 0.8 m).
        objects: Re-arrange exactly these objects in every scene.

    Yields:
        The scenes, one at a time (so a caller can write each as it arrives).

    Raises:
        ValueError: For an unknown task, a negative ``n`` or unusable ``objects``.
    """
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {sorted(TASKS)}")
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    for i in range(n):
        yield sample_scene(task, scene_rng(seed, task, i), table, objects)
