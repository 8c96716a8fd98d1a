"""``shadelab warmup``: compile every kernel a first render needs ahead of time, in parallel processes.

Each job renders (or evaluates) something small that needs one group of kernels, in a process of its
own: Numba's compiler lock serialises compilation within a process, separate processes compile side by
side. What they compile lands in the disk cache (:mod:`shadelab.kernel_cache`), from which every later
process loads it in well under a second. Run it once after installing or after changing the sources;
a render without it compiles what it needs on first use, and says so.
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context

import numpy as np

FIXED_MODEL_SPECS = {
    "lambert": {"brdf": "lambert", "albedo": 0.8},
    "phong": {"brdf": "phong"},
    "blinn-phong": {"brdf": "blinn-phong"},
    "microfacet": {"brdf": "microfacet", "distribution": "ggx", "alpha": 0.3, "fresnel": "gold"},
}
"""The models whose large raster frames use a kernel compiled for them (raster.shading.shade_kernel)."""


def warmup_scene(spec=None):
    """A small closed room (a 2 m cube, 12 inward triangles) with an emissive ceiling patch, a cube on the
    floor and a point light: it reaches every kernel a path, Whitted or raster render of a typical scene
    uses. ``spec`` : the BRDF of every surface (default Lambert 0.7)."""
    from .brdf import from_spec
    from .scene.normals import smooth_vertex_normals
    from .scene.types import Camera, Light, Material, Mesh, RenderSettings, Scene

    def box(lo, hi, inward):
        corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        faces = [f for a, b, c, d in quads for f in ((a, b, c), (a, c, d))]
        faces = np.array(faces, np.int64)
        return corners, faces[:, ::-1].copy() if inward else faces

    def mesh(name, positions, faces, material):
        normals = smooth_vertex_normals(positions, faces)
        return Mesh(name, positions, normals, faces, np.full(len(faces), material, np.int32))

    brdf = from_spec(spec or {"brdf": "lambert", "albedo": 0.7})
    room = box((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0), inward=True)
    cube = box((-0.3, -1.0, -0.3), (0.3, -0.4, 0.3), inward=False)
    lamp = np.array([[-0.2, 0.99, -0.2], [0.2, 0.99, -0.2], [0.2, 0.99, 0.2], [-0.2, 0.99, 0.2]])
    meshes = (
        mesh("room", *room, 0),
        mesh("cube", *cube, 0),
        mesh("lamp", lamp, np.array([[0, 1, 2], [0, 2, 3]], np.int64), 1),
    )
    materials = (Material("surface", brdf), Material("lamp", brdf, emission=np.full(3, 10.0)))
    camera = Camera(np.array([0.0, 0.0, 0.95]), np.zeros(3), np.array([0.0, 1.0, 0.0]), 70.0, (16, 16))
    light = Light("point", np.full(3, 2.0), position=np.array([0.0, 0.8, 0.0]))
    return Scene(camera, materials, meshes, (light,), RenderSettings())


def _render(integrator: str, **overrides) -> None:
    from .api import render

    render(warmup_scene(overrides.pop("spec", None)), integrator=integrator, **overrides)


def _brdf_analysis() -> None:
    from .brdf import from_spec

    rng = np.random.default_rng(0)
    wo = np.array([[0.3, 0.1, 0.95]]) / np.linalg.norm([0.3, 0.1, 0.95])
    for spec in (*FIXED_MODEL_SPECS.values(), {"brdf": "plastic"}, {"brdf": "metallic-roughness"}):
        brdf = from_spec(spec)
        wi, _, _ = brdf.sample(wo, rng.random((1, 2)))
        brdf.eval(wi, wo)
        brdf.pdf(wo, wi)
    from .analysis import directional_albedo, reciprocity_error
    from .analysis.fresnel_curves import fresnel_curves
    from .analysis.plots import lobe_in_plane

    brdf = from_spec(FIXED_MODEL_SPECS["microfacet"])
    directional_albedo(brdf, n_samples=256)
    reciprocity_error(brdf, n_pairs=256)
    fresnel_curves(brdf)
    lobe_in_plane(brdf, 45.0)


JOBS = {
    "path tracer": lambda: _render("path", spp=16),  # both samplers share the kernel
    "Whitted tracer": lambda: _render("whitted", spp=2),  # no frustum table: the path job compiles it
    "rasterizer": lambda: [_render("raster", shading=s, shadows=True) for s in ("flat", "gouraud", "phong")],
    **{
        f"rasterizer, {name} frames of 1M samples": (
            lambda spec=spec: _render("raster", spec=spec, resolution=(1024, 1024))
        )
        for name, spec in FIXED_MODEL_SPECS.items()
    },
    "BRDF evaluation and analysis": _brdf_analysis,
}
"""Job name -> what it runs; longest first (the pool starts them in this order)."""


def _run_job(name: str) -> tuple[str, float]:
    started = time.perf_counter()
    JOBS[name]()
    return name, time.perf_counter() - started


def warmup(jobs: int | None = None, names=None, progress: bool = True) -> dict[str, float]:
    """Run the warm-up ``names`` (default: all of :data:`JOBS`) in ``jobs`` processes (default: the
    number of cores). Returns job name -> seconds."""
    from tqdm import tqdm

    names = list(JOBS) if names is None else list(names)
    workers = max(1, min(jobs or os.cpu_count() or 1, len(names)))
    seconds = {}
    context = get_context("spawn")  # a fresh interpreter: nothing compiled, nothing inherited
    with ProcessPoolExecutor(workers, mp_context=context) as pool:
        futures = [pool.submit(_run_job, name) for name in names]
        with tqdm(total=len(names), desc="compiling kernels", unit="job", disable=not progress) as bar:
            for future in as_completed(futures):
                name, took = future.result()
                seconds[name] = took
                bar.set_postfix_str(name)
                bar.update(1)
    return seconds


def add_parser(sub) -> None:
    """Register ``shadelab warmup``."""
    p = sub.add_parser(
        "warmup",
        help="compile every kernel ahead (once after installing), in parallel processes",
        description="Compile every kernel a first render needs ahead of time, in parallel processes.",
    )
    p.add_argument("--jobs", type=int, help="processes (default: one per core)")
    p.add_argument(
        "--prune", action="store_true", help="first delete cached kernels of sources that no longer exist"
    )
    p.set_defaults(func=run_warmup)


def run_warmup(args) -> int:
    """``shadelab warmup``."""
    from .errors import ShadelabError
    from .kernel_cache import cache_root, stale_folders

    if args.jobs is not None and args.jobs < 1:
        raise ShadelabError(f"--jobs {args.jobs}: expected an integer >= 1")
    if args.prune:
        stale = stale_folders()
        for folder in stale:
            shutil.rmtree(folder, ignore_errors=True)
        print(f"pruned {len(stale)} stale kernel folders")
    started = time.perf_counter()
    seconds = warmup(args.jobs)
    slowest = max(seconds, key=seconds.get)
    print(
        f"compiled in {time.perf_counter() - started:.1f} s ({len(seconds)} jobs, slowest: {slowest} "
        f"{seconds[slowest]:.1f} s) -> {cache_root()}",
        file=sys.stdout,
    )
    return 0
