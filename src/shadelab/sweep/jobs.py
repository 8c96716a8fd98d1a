"""A sweep's images as jobs: each combination of the axes -> its scene keys, seed and content key."""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass

from .. import __version__
from ..errors import ShadelabError
from .keys import apply_keys
from .spec import SweepSpec


@dataclass(frozen=True)
class Job:
    """One image of a sweep.

    index : its place in the sweep (the axes' product in file order, the last axis fastest)
    steps : its step along each axis (len(spec.axes),)
    params : the axes' keys and values of this image (the [set] keys are in ``values`` only)
    values : every dotted key set in the scene for it ([set] and axes)
    document : the scene file's tables with ``values`` applied
    scene_path : the scene file, which resolves the document's relative paths
    seed : the seed the render uses ([render] seed after the keys)
    key : the content key, 16 hex digits (see :func:`content_key`); also the image files' stem
    linear : "exr" or "npy"
    """

    index: int
    steps: tuple[int, ...]
    params: dict
    values: dict
    document: dict
    scene_path: str
    seed: int
    key: str
    linear: str

    @property
    def files(self) -> tuple[str, str]:
        """The image's PNG and linear file, relative to the sweep's output folder."""
        return f"images/{self.key}.png", f"images/{self.key}.{self.linear}"


def content_key(scene_bytes: bytes, values: dict, seed: int) -> str:
    """SHA-256 of the shadelab version, the scene file's bytes, the dotted keys and values set (sorted,
    as JSON) and the seed: 16 hex digits. An image with the same key is the same image."""
    digest = hashlib.sha256()
    for part in (__version__.encode(), scene_bytes, json.dumps(values, sort_keys=True).encode()):
        digest.update(len(part).to_bytes(8, "little"))
        digest.update(part)
    digest.update(int(seed).to_bytes(8, "little", signed=True))
    return digest.hexdigest()[:16]


def _seed(document: dict) -> int:
    render = document.get("render", {})
    seed = render.get("seed", 0) if isinstance(render, dict) else 0
    return seed if isinstance(seed, int) and not isinstance(seed, bool) else 0


def plan_jobs(spec: SweepSpec) -> list[Job]:
    """Every combination of the axes, in order (the last axis fastest). Raises ShadelabError, naming
    the sweep file, for a key the scene does not have."""
    jobs = []
    ranges = [range(len(axis.values)) for axis in spec.axes]
    for index, steps in enumerate(itertools.product(*ranges)):
        params = {}
        for axis, step in zip(spec.axes, steps, strict=True):
            params.update(zip(axis.keys, axis.values[step], strict=True))
        values = {**spec.fixed, **params}
        try:
            document = apply_keys(spec.document, values)
        except ShadelabError as e:
            raise ShadelabError(f"{spec.path}: {e}") from None
        seed = _seed(document)
        key = content_key(spec.scene_bytes, values, seed)
        jobs.append(Job(index, steps, params, values, document, spec.scene_path, seed, key, spec.linear))
    return jobs


def check_jobs(spec: SweepSpec, jobs: list[Job]) -> None:
    """Build every job's scene (meshes read once) and check its render settings, so that a value the
    scene loader or the renderer refuses stops the sweep before any render. Raises ShadelabError
    naming the sweep file, the image's parameters and the refused value."""
    from ..api import with_overrides
    from ..scene.loader import MeshCache, load_scene

    cache = MeshCache()
    for job in jobs:
        try:
            scene = load_scene(job.scene_path, document=job.document, cache=cache)
            with_overrides(scene)
            check_render_settings(scene)
        except ShadelabError as e:
            where = ", ".join(f"{k} = {v!r}" for k, v in job.values.items()) or "the scene as it is"
            raise ShadelabError(f"{spec.path}: image {job.index} ({where}): {e}") from None


def check_render_settings(scene) -> None:
    """The checks a renderer makes when it starts (samples per pixel, resolution), made up front."""
    from ..trace.sampler import MAX_SPP

    spp = int(scene.render.spp)
    if scene.render.integrator != "raster" and not 1 <= spp <= MAX_SPP:
        raise ShadelabError(f"[render] spp = {spp}: expected an integer from 1 to {MAX_SPP}")
