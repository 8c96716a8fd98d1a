"""One traced image split into tasks: bands of rows (tiles) times ranges of samples.

Each task renders its tile's samples s_begin .. s_end - 1 (``render_trace(window=, samples=)``) and
returns their float64 sums. Every sample's random numbers come from (seed, pixel index in the whole
image, sample index), so a task traces exactly what the whole render traces there; the merge adds the
parts in a fixed order (sample ranges in order, into their tiles), so the image is the same bit for bit
whatever the executor and the number of workers, and equals the single-process render to float32
rounding (bit for bit with one sample range).
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import re
import time
from dataclasses import dataclass

import numpy as np

from ..errors import ShadelabError
from ..scene.types import Scene
from .executors import use_task_threads

_CACHE: dict = {}  # this worker's last (scene path, overrides) -> Scene


@dataclass(frozen=True)
class PartTask:
    """One task of a split render: the scene (a Scene, or a scene file path and the render overrides
    for it, loaded by the worker), its window (x0, y0, x1, y1) in pixels and sample range."""

    window: tuple[int, int, int, int]
    samples: tuple[int, int]
    scene: Scene | None = None
    scene_path: str | None = None
    overrides: tuple = ()


@dataclass(frozen=True)
class PartResult:
    """A task's radiance sums: (y1 - y0, x1 - x0, 3) float64, the sum of its samples per pixel."""

    window: tuple[int, int, int, int]
    samples: tuple[int, int]
    radiance_sum: np.ndarray
    seconds: float


def parse_split(text: str) -> tuple[int, int]:
    """``"4x2"`` -> (4 tiles, 2 sample ranges)."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text or "")
    if not m or int(m.group(1)) < 1 or int(m.group(2)) < 1:
        raise ShadelabError(f"--split {text!r}: expected TILESxSAMPLES with both >= 1, e.g. 4x2")
    return int(m.group(1)), int(m.group(2))


def _bounds(total: int, parts: int) -> list[tuple[int, int]]:
    edges = [(k * total) // parts for k in range(parts + 1)]
    return list(zip(edges[:-1], edges[1:], strict=True))


def plan_parts(width: int, height: int, spp: int, tiles: int, sample_ranges: int) -> list[tuple]:
    """The (window, samples) of every task: ``tiles`` bands of whole rows, ``sample_ranges`` ranges of
    the spp samples, as even as the counts allow."""
    if tiles > height:
        raise ShadelabError(f"--split: {tiles} tiles for an image {height} rows high: at most one a row")
    if sample_ranges > spp:
        raise ShadelabError(f"--split: {sample_ranges} sample ranges for {spp} spp: at most one a sample")
    return [
        ((0, y0, width, y1), samples)
        for samples in _bounds(spp, sample_ranges)
        for y0, y1 in _bounds(height, tiles)
    ]


def _scene_of(task: PartTask) -> Scene:
    """The task's scene; the tracer keeps its preparation (:mod:`shadelab.trace.preparation_cache`),
    so a worker's later tasks of the same scene reuse it."""
    if task.scene is not None:
        return task.scene
    key = (task.scene_path, task.overrides)
    if key not in _CACHE:
        from .. import load_scene
        from ..api import with_overrides

        scene = with_overrides(load_scene(task.scene_path), **dict(json.loads(task.overrides[0])))
        _CACHE.clear()
        _CACHE[key] = scene
    return _CACHE[key]


def render_part(task: PartTask) -> PartResult:
    """Render one task (a worker runs this)."""
    from ..trace import render_trace

    started = time.perf_counter()
    use_task_threads()
    result = render_trace(_scene_of(task), window=task.window, samples=task.samples)
    if result.interrupted:
        raise KeyboardInterrupt
    return PartResult(task.window, task.samples, result.radiance_sum, time.perf_counter() - started)


def merge_parts(width: int, height: int, spp: int, parts: list[PartResult]) -> np.ndarray:
    """(H, W, 3) float32: the parts' sums added in a fixed order (by sample range, then row), over
    spp."""
    total = np.zeros((height, width, 3))
    for part in sorted(parts, key=lambda p: (p.samples, p.window[1], p.window[0])):
        x0, y0, x1, y1 = part.window
        total[y0:y1, x0:x1] += part.radiance_sum
    return (total / spp).astype(np.float32)


def render_split(
    scene: Scene | str,
    tiles: int,
    sample_ranges: int,
    executor: cf.Executor | None = None,
    **overrides,
) -> np.ndarray:
    """A traced image ((H, W, 3) float32 linear radiance) rendered as tiles x sample_ranges tasks on
    ``executor`` (default: one after another in this process). ``scene`` : a Scene (sent to the
    workers with each task) or the path of a scene file (each worker loads it once); overrides : as
    for ``shadelab.render``."""
    from ..api import with_overrides
    from .executors import InProcessExecutor

    if isinstance(scene, Scene):
        final = with_overrides(scene, **overrides)
        base = {"scene": final}
    else:
        from .. import load_scene

        final = with_overrides(load_scene(scene), **overrides)
        kept = {k: v for k, v in overrides.items() if v is not None}
        base = {"scene_path": str(scene), "overrides": (json.dumps(kept, sort_keys=True),)}
    if final.render.integrator == "raster":
        raise ShadelabError("--split: the rasterizer's image is not split; use integrator path or whitted")
    width, height = final.camera.resolution
    spp = int(final.render.spp)
    tasks = [PartTask(w, s, **base) for w, s in plan_parts(width, height, spp, tiles, sample_ranges)]
    executor = InProcessExecutor() if executor is None else executor
    futures = [executor.submit(render_part, task) for task in tasks]
    try:
        parts = [future.result() for future in futures]
    except BaseException:
        for future in futures:
            future.cancel()
        raise
    return merge_parts(width, height, spp, parts)


def add_split_arguments(p) -> None:
    """``shadelab render``'s options for a split render."""
    p.add_argument(
        "--split", metavar="TILESxSAMPLES", help="render as TILES bands of rows x SAMPLES sample ranges"
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="with --split: run the tasks in N local processes")
    where.add_argument("--scheduler", help="with --split: run the tasks on this Dask scheduler (tcp://...)")


def run_split_render(args, overrides: dict, tonemap: str) -> int:
    """``shadelab render --split``: render the tasks where asked and write the merged image."""
    from ..image import save_image
    from .executors import dask_client, dask_executor, local_processes

    if not args.split:
        raise ShadelabError("--workers and --scheduler go with --split TILESxSAMPLES")
    tiles, sample_ranges = parse_split(args.split)
    client, executor, owned = None, None, None
    if args.scheduler:
        client = dask_client(args.scheduler)
        executor = dask_executor(client)
    elif args.workers:
        executor = owned = local_processes(args.workers)
    start = time.perf_counter()
    try:
        image = render_split(args.scene, tiles, sample_ranges, executor, **overrides)
    finally:
        if owned is not None:
            owned.shutdown(cancel_futures=True)
        if client is not None:
            client.close()
    save_image(args.output, image, tonemap=tonemap)
    tasks = tiles * sample_ranges
    print(f"rendered in {tasks} tasks in {time.perf_counter() - start:.2f} s -> {args.output}")
    return 0
