"""What a worker runs for one job: build its scene, render it, hand back the image.

The function is a plain module-level one, so that any ``concurrent.futures.Executor`` (a process pool,
a Dask client's executor) can send it by name. A worker keeps the meshes of the last scene it built
(:class:`shadelab.scene.loader.MeshCache`), so the jobs of one sweep read and build them once per
worker process. A worker needs the scene's files at the same path as the client (one machine or a
shared file system). It encodes the image's PNG and linear file in memory
(:func:`shadelab.image.encode_image`) and hands back their bytes: the encoding runs in parallel on
the workers, and the client only writes the bytes into DIR.
"""

from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass

import numpy as np

from .executors import use_task_threads
from .jobs import Job

# zlib level of a sweep's PNGs: the encoding is on every task's path, and the linear file holds the data
SWEEP_PNG_COMPRESS_LEVEL = 1
_CACHES: dict = {}  # scene path -> MeshCache of this worker process; only the last scene's is kept


@dataclass(frozen=True)
class JobResult:
    """A rendered job: the bytes of its PNG (sRGB, tone mapped with ``tonemap``) and of its linear file
    (EXR or NPY of the (H, W, 3) float32 radiance), the render's wall-clock seconds (scene build and
    encoding excluded), the seconds of the whole task on the worker, the CPU seconds of the task beyond
    the render (scene build and encoding: a figure the machine's load does not inflate), and where it ran
    (``host:pid``)."""

    index: int
    key: str
    png: bytes
    linear: bytes
    tonemap: str
    render_seconds: float
    task_seconds: float
    overhead_cpu_seconds: float
    worker: str


def _mesh_cache(scene_path: str):
    from ..scene.loader import MeshCache

    if scene_path not in _CACHES:
        _CACHES.clear()
        _CACHES[scene_path] = MeshCache()
    return _CACHES[scene_path]


def _encoded(image: np.ndarray, tonemap: str, linear: str) -> tuple[bytes, bytes]:
    """The PNG bytes (tone mapped with ``tonemap``, zlib level SWEEP_PNG_COMPRESS_LEVEL) and the linear
    file's (``linear``: "exr" or "npy")."""
    from ..image.io import encode_image

    png = encode_image(image, ".png", tonemap=tonemap, compress_level=SWEEP_PNG_COMPRESS_LEVEL)
    return png, encode_image(image, f".{linear}")


def render_job(job: Job) -> JobResult:
    """Render one job through the public API. A render stopped by Ctrl-C raises KeyboardInterrupt
    rather than returning a partial image."""
    from .. import load_scene
    from ..api import render_outputs

    started, cpu_started = time.perf_counter(), time.process_time()
    use_task_threads()
    scene = load_scene(job.scene_path, document=job.document, cache=_mesh_cache(job.scene_path))
    t0, cpu0 = time.perf_counter(), time.process_time()
    result = render_outputs(scene)
    render_seconds, render_cpu = time.perf_counter() - t0, time.process_time() - cpu0
    if getattr(result, "interrupted", False):
        raise KeyboardInterrupt
    png, linear = _encoded(np.asarray(result.image, np.float32), scene.render.tonemap, job.linear)
    return JobResult(
        job.index,
        job.key,
        png,
        linear,
        scene.render.tonemap,
        render_seconds,
        time.perf_counter() - started,
        time.process_time() - cpu_started - render_cpu,
        f"{socket.gethostname()}:{os.getpid()}",
    )
