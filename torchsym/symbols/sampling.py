"""Scenes for a symbol's data, sampled by worker processes: the same scenes for any number.

Scene ``i`` of a ``(task, seed)`` comes from its own random stream
(:func:`scenegen.samplers.scene_rng`), so :func:`sample_stages` can hand the scenes to a pool of
processes and still return exactly what one process samples, in order. The bank and test set of
experiment 1 (:func:`~torchsym.symbols.data.symbol_data`) and of ``torchsym learn``
(:func:`~torchsym.active.learning_setup`) are sampled through it.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor

from scenegen.samplers import sample_scene, scene_rng
from scenegen.scene import Scene

__all__ = ["StageProgress", "sample_stages"]

StageProgress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``: called once before a stage's first scene (``done = 0``)
and after each of its scenes."""


def _draw(job: tuple[str, int, int]) -> Scene:
    """Scene ``index`` of ``task`` with ``seed`` (a worker's job: module level, so it pickles)."""
    task, seed, index = job
    return sample_scene(task, scene_rng(seed, task, index))


def sample_stages(
    task: str,
    stages: Sequence[tuple[str, int, int]],
    workers: int = 1,
    progress: StageProgress | None = None,
) -> dict[str, list[Scene]]:
    """The scenes of each ``(stage, n, seed)``, sampled by ``workers`` processes, in order.

    Args:
        task: The sampler's task (a symbol's name).
        stages: ``(name, n, seed)`` for each set of scenes, e.g. the bank and the test set.
        workers: Processes (``1``: this one). Each starts by importing torch (about 2 s), so
            more pay only where cores are idle; any number gives the same scenes.
        progress: Called as :data:`StageProgress` says.

    Returns:
        The scenes of each stage by its name, scene ``i`` of a stage from the stream
        ``(seed, task, i)``.

    Raises:
        ValueError: For ``workers < 1``.
    """
    if workers < 1:
        raise ValueError(f"sample_stages: workers must be at least 1, got {workers}")
    jobs = [[(task, seed, i) for i in range(n)] for _, n, seed in stages]
    out: dict[str, list[Scene]] = {}

    def collect(results: Callable[[list[tuple[str, int, int]]], Iterator[Scene]]) -> None:
        for (stage, n, _), stage_jobs in zip(stages, jobs, strict=True):
            if progress is not None:
                progress(stage, 0, n)
            got = out[stage] = []
            for scene in results(stage_jobs):
                got.append(scene)
                if progress is not None:
                    progress(stage, len(got), n)

    if workers == 1 or sum(n for _, n, _ in stages) < 2:
        collect(lambda js: map(_draw, js))
        return out
    # spawn: a fresh interpreter per worker (no fork of a process that holds torch's threads);
    # an executor, not a Pool: a worker that dies raises BrokenProcessPool instead of hanging
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=context) as pool:
        collect(lambda js: pool.map(_draw, js, chunksize=8))
    return out
