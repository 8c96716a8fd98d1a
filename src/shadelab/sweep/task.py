"""What a worker runs for one job: build its scene, render it, hand back the image.

The function is a plain module-level one, so that any ``concurrent.futures.Executor`` (a process pool,
a Dask client's executor) can send it by name. A worker keeps the meshes of the last scene it built
(:class:`shadelab.scene.loader.MeshCache`), so the jobs of one sweep read and build them once per
worker process. A worker needs the scene's files at the same path as the client (one machine or a
shared file system); it writes nothing: the client writes every image.
"""

from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass

import numpy as np

from .jobs import Job

_CACHES: dict = {}  # scene path -> MeshCache of this worker process; only the last scene's is kept


@dataclass(frozen=True)
class JobResult:
    """A rendered job: image (H, W, 3) float32 linear radiance, the tone map its PNG uses, the render's
    wall-clock seconds (scene build excluded), the seconds of the whole task on the worker, and where it
    ran (``host:pid``)."""

    index: int
    key: str
    image: np.ndarray
    tonemap: str
    render_seconds: float
    task_seconds: float
    worker: str


def _mesh_cache(scene_path: str):
    from ..scene.loader import MeshCache

    if scene_path not in _CACHES:
        _CACHES.clear()
        _CACHES[scene_path] = MeshCache()
    return _CACHES[scene_path]


def render_job(job: Job) -> JobResult:
    """Render one job through the public API. A render stopped by Ctrl-C raises KeyboardInterrupt
    rather than returning a partial image."""
    from .. import load_scene
    from ..api import render_outputs

    started = time.perf_counter()
    scene = load_scene(job.scene_path, document=job.document, cache=_mesh_cache(job.scene_path))
    t0 = time.perf_counter()
    result = render_outputs(scene)
    render_seconds = time.perf_counter() - t0
    if getattr(result, "interrupted", False):
        raise KeyboardInterrupt
    image = np.ascontiguousarray(result.image, dtype=np.float32)
    return JobResult(
        job.index,
        job.key,
        image,
        scene.render.tonemap,
        render_seconds,
        time.perf_counter() - started,
        f"{socket.gethostname()}:{os.getpid()}",
    )
