"""``render_raster``: the whole rasterization pipeline, one stage per call.

world-space geometry -> vertex stage (camera transform, projection) -> clipping -> viewport -> culling
-> binning -> rasterization + depth test (visibility buffer) -> shading (perspective-correct
interpolation, local illumination) -> resolve (box filter over the spp samples).

Each stage is one function taking and returning explicit data (see :mod:`shadelab.raster.types`).
"""

from __future__ import annotations

import os

import numpy as np
from tqdm import tqdm

from ..errors import ShadelabError
from ..scene.geometry import MergedGeometry
from ..scene.types import Scene
from .binning import bin_stage
from .buffers import frame_buffer
from .clipping import clip_stage
from .culling import cull_stage
from .geometry import RasterInputs, raster_inputs
from .rasterize import raster_stage
from .resolve import box_filter, centre_samples, sample_grid
from .shading import SHADING_MODES, shade_samples
from .shadows import build_occluder, empty_occluder
from .transform import vertex_stage
from .types import Fragments, RasterResult, ScreenTriangles, ShadedSamples
from .viewport import viewport_stage

MAX_GRID_SIDE = 16384  # samples per side; keeps the snapped edge functions exact
BYTES_PER_SAMPLE = 60  # face id, barycentrics, depth (8 bytes each) + colour, depth, normal (float32)
BYTES_PER_PIXEL = 60  # the resolved image, depth, normal, face id + filter temporaries
SHADOW_OFFSET = 1e-4  # shadow rays start this fraction of the scene's size off the surface


def available_memory() -> int:
    """Bytes of memory the system can still give us (MemAvailable, else the physical size)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def check_settings(scene: Scene) -> tuple[int, int, int, int, int]:
    """Validate resolution, spp and shading before anything is allocated.

    Returns (width, height, spp, sx, sy). Raises ShadelabError naming the bad value.
    """
    width, height = scene.camera.resolution
    if int(width) != width or int(height) != height or width < 1 or height < 1:
        raise ShadelabError(f"[camera] resolution = {width}x{height}: expected two positive integers")
    spp = scene.render.spp
    if int(spp) != spp or spp < 1:
        raise ShadelabError(f"[render] spp = {spp!r}: expected a positive integer")
    if scene.render.shading not in SHADING_MODES:
        raise ShadelabError(
            f"[render] shading = {scene.render.shading!r}: expected one of flat, gouraud, phong"
        )
    width, height, spp = int(width), int(height), int(spp)
    sx, sy = sample_grid(spp)
    need = width * height * (spp * BYTES_PER_SAMPLE + BYTES_PER_PIXEL)
    avail = available_memory()
    if need > avail or width * sx > MAX_GRID_SIDE or height * sy > MAX_GRID_SIDE:
        raise ShadelabError(
            f"resolution {width}x{height} with spp={spp} needs {need} bytes ({need / 2**30:.1f} GiB) of "
            f"frame buffers and a {width * sx}x{height * sy} sample grid; available: {avail / 2**30:.1f} GiB "
            f"and at most {MAX_GRID_SIDE} samples per side"
        )
    return width, height, spp, sx, sy


def screen_stage(geom: MergedGeometry, scene: Scene, grid_w: int, grid_h: int) -> ScreenTriangles:
    """Vertex stage, clipping, viewport and culling: world-space faces -> rasterizable triangles."""
    clip = vertex_stage(geom.positions, scene.camera).clip
    clipped = clip_stage(clip, geom.faces, grid_w, grid_h)
    screen, clipped_screen = viewport_stage(clip, clipped.clip, grid_w, grid_h)
    alive, bounds = cull_stage(
        geom.faces, clipped.face_state, screen, clipped_screen, grid_w, grid_h, scene.render.cull_backfaces
    )
    return ScreenTriangles(
        screen=screen,
        clipped_screen=clipped_screen,
        clipped_weights=clipped.weights,
        clipped_face=clipped.face,
        alive=alive,
        bounds=bounds,
        width=grid_w,
        height=grid_h,
    )


def rasterize_scene(geom: MergedGeometry, scene: Scene, grid_w: int, grid_h: int) -> Fragments:
    """The visibility buffer of the scene on a grid_w x grid_h sample grid."""
    triangles = screen_stage(geom, scene, grid_w, grid_h)
    bins = bin_stage(triangles.alive, triangles.bounds, grid_w, grid_h)
    return raster_stage(triangles, geom.faces, bins)


def shade_stage(inputs: RasterInputs, fragments: Fragments, scene: Scene) -> ShadedSamples:
    """Shade every sample of the visibility buffer in the scene's shading mode (see :mod:`.shading`)."""
    geom = inputs.merged
    camera = scene.camera
    camera_axes = np.concatenate([np.asarray(camera.position, float), -camera.basis()[2]])
    extent = float(np.ptp(geom.positions, axis=0).max()) if len(geom.positions) else 1.0
    occ = build_occluder(geom.positions, geom.faces) if scene.render.shadows else empty_occluder()
    grid_h, grid_w = fragments.face_id.shape
    color = frame_buffer("color", (grid_h, grid_w, 3), np.float32)
    depth = frame_buffer("depth", (grid_h, grid_w), np.float32)
    normal = frame_buffer("normal", (grid_h, grid_w, 3), np.float32)
    shade_samples(
        SHADING_MODES[scene.render.shading],
        fragments.face_id,
        fragments.bary,
        geom.positions,
        geom.normals,
        geom.uvs,
        geom.faces,
        geom.face_material,
        geom.face_normals,
        geom.records,
        geom.blob,
        geom.emission,
        geom.two_sided,
        geom.texture_table,
        geom.texels,
        inputs.lights,
        inputs.ambient,
        occ.bounds,
        occ.links,
        occ.triangles,
        bool(scene.render.shadows),
        SHADOW_OFFSET * extent,
        camera_axes,
        camera.projection == "orthographic",
        np.broadcast_to(np.asarray(scene.background, dtype=np.float64), 3).copy(),
        color,
        depth,
        normal,
    )
    return ShadedSamples(color=color, depth=depth, normal=normal)


def resolve_stage(shaded: ShadedSamples, fragments: Fragments, sx: int, sy: int) -> RasterResult:
    """Box-filter the colour over each pixel's sx x sy samples; the other buffers take the centre sample."""
    return RasterResult(
        image=box_filter(shaded.color, sx, sy) if sx * sy > 1 else shaded.color,
        depth=centre_samples(shaded.depth, sx, sy),
        normal=centre_samples(shaded.normal, sx, sy),
        face_id=centre_samples(fragments.face_id, sx, sy),
        fragments=fragments,
    )


def render_raster(scene: Scene, progress: bool = False) -> RasterResult:
    """Render ``scene`` with the rasterizer (local illumination: primary light sources only).

    Returns a :class:`RasterResult`: image (H, W, 3) float32 linear radiance, depth (H, W) metres,
    normal (H, W, 3) world space, face_id (H, W) (-1 = background), row 0 at the top.
    ``progress`` shows a progress bar over the stages when the frame takes over a second.
    """
    width, height, spp, sx, sy = check_settings(scene)
    with tqdm(total=4, desc="raster", unit="stage", delay=1.0, disable=not progress, leave=False) as bar:
        inputs = raster_inputs(scene)
        bar.update(1)
        fragments = rasterize_scene(inputs.merged, scene, width * sx, height * sy)
        bar.update(1)
        shaded = shade_stage(inputs, fragments, scene)
        bar.update(1)
        result = resolve_stage(shaded, fragments, sx, sy)
        bar.update(1)
    return result
