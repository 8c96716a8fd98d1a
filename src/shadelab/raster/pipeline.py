"""``render_raster``: the whole rasterization pipeline, one stage per call.

world-space geometry -> vertex stage (camera transform, projection) -> clipping -> viewport -> culling
-> binning -> rasterization + depth test (visibility buffer) -> shading (perspective-correct
interpolation, local illumination) -> resolve (box filter over the spp samples).

Each stage is one function taking and returning explicit data (see :mod:`shadelab.raster.types`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from .. import validate
from ..compilation import runnable
from ..errors import ShadelabError
from ..scene.geometry import MergedGeometry
from ..scene.types import Scene
from .binning import bin_stage
from .buffers import frame_buffer, grow_buffer, growable_buffer
from .clipping import NEEDS_CLIP, clip_listed_faces, clip_stage, guard_planes
from .culling import cull_stage
from .geometry import RasterInputs, per_geometry, raster_inputs
from .rasterize import raster_stage
from .resolve import box_filter, centre_samples, sample_grid
from .setup import cull_clipped, project_vertices, setup_faces
from .shading import (
    FLAT,
    GOURAUD,
    SHADING_MODES,
    LightingInputs,
    SurfaceArrays,
    mark_visible_faces,
    shade_faces,
    shade_kernel,
    shade_points,
    shade_samples,
    shading_points,
    zero_base_records,
)
from .shadows import build_occluder, empty_occluder
from .threads import dynamic_schedule, threads_for
from .transform import projection_matrix, vertex_stage
from .types import Fragments, RasterResult, ScreenTriangles, ShadedSamples
from .viewport import corners_to_screen, viewport_stage

MAX_GRID_SIDE = 16384  # samples per side; keeps the snapped edge functions exact
BYTES_PER_SAMPLE = 60  # face id, barycentrics, depth (8 bytes each) + colour, depth, normal (float32)
BYTES_PER_PIXEL = 60  # the resolved image, depth, normal, face id + filter temporaries


def check_settings(scene: Scene) -> tuple[int, int, int, int, int]:
    """Validate resolution, spp and shading before anything is allocated.

    Returns (width, height, spp, sx, sy). Raises ShadelabError naming the bad value.
    """
    width, height = scene.camera.resolution
    if int(width) != width or int(height) != height or width < 1 or height < 1:
        raise ShadelabError(f"[camera] resolution = {width}x{height}: expected two positive integers")
    validate.render_settings(scene.render)
    spp = scene.render.spp
    width, height, spp = int(width), int(height), int(spp)
    if width * height * spp > MAX_GRID_SIDE**2:  # before sample_grid, whose divisor loop is O(sqrt(spp))
        validate.render_budget(scene)
    sx, sy = sample_grid(spp)
    need = width * height * (spp * BYTES_PER_SAMPLE + BYTES_PER_PIXEL)
    avail = validate.available_memory()
    if need > avail or width * sx > MAX_GRID_SIDE or height * sy > MAX_GRID_SIDE:
        raise ShadelabError(
            f"resolution {width}x{height} with spp={spp} needs {need} bytes ({need / 2**30:.1f} GiB) of "
            f"frame buffers and a {width * sx}x{height * sy} sample grid; available: {avail / 2**30:.1f} GiB "
            f"and at most {MAX_GRID_SIDE} samples per side"
        )
    return width, height, spp, sx, sy


def screen_stage(geom: MergedGeometry, scene: Scene, grid_w: int, grid_h: int) -> ScreenTriangles:
    """Vertex stage, clipping, viewport and culling: world-space faces -> rasterizable triangles."""
    with threads_for(max(len(geom.positions), len(geom.faces))):
        return _screen_stage(geom, scene, grid_w, grid_h)


def _screen_stage(geom: MergedGeometry, scene: Scene, grid_w: int, grid_h: int) -> ScreenTriangles:
    camera = scene.camera
    world_to_clip = projection_matrix(camera) @ camera.world_to_camera()
    planes = guard_planes(grid_w, grid_h)
    n_vertices, n_faces = geom.positions.shape[0], geom.faces.shape[0]
    clip = frame_buffer("clip", (n_vertices, 4), np.float64)
    codes = frame_buffer("outcodes", (n_vertices,), np.int64)
    screen = frame_buffer("screen", (n_vertices, 4), np.float64)
    positions = np.ascontiguousarray(geom.positions, dtype=np.float64)
    project_vertices(positions, world_to_clip, planes, float(grid_w), float(grid_h), clip, codes, screen)
    face_state = frame_buffer("face_state", (n_faces,), np.int8)
    alive = growable_buffer("alive", (n_faces,), np.bool_)
    bounds = growable_buffer("bounds", (n_faces, 4), np.int32)
    cull = bool(scene.render.cull_backfaces)
    n_clip = setup_faces(geom.faces, codes, screen, grid_w, grid_h, cull, face_state, alive, bounds)
    todo = np.flatnonzero(face_state == NEEDS_CLIP) if n_clip else np.zeros(0, np.int64)
    clipped_clip, clipped_weights, clipped_face = clip_listed_faces(clip, geom.faces, todo, planes)
    clipped_screen = corners_to_screen(clipped_clip, grid_w, grid_h)
    alive = grow_buffer("alive", alive, n_faces + len(clipped_face))
    bounds = grow_buffer("bounds", bounds, n_faces + len(clipped_face))
    cull_clipped(n_faces, clipped_screen, grid_w, grid_h, cull, alive, bounds)
    return ScreenTriangles(
        screen=screen,
        clipped_screen=clipped_screen,
        clipped_weights=clipped_weights,
        clipped_face=clipped_face,
        alive=alive,
        bounds=bounds,
        width=grid_w,
        height=grid_h,
    )


def screen_stage_stepwise(geom: MergedGeometry, scene: Scene, grid_w: int, grid_h: int) -> ScreenTriangles:
    """:func:`screen_stage` one step at a time (vertex stage, clipping, viewport, culling): the readable
    reference of the fused passes in :mod:`.setup`."""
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
    with threads_for(len(triangles.alive)):
        bins = bin_stage(triangles.alive, triangles.bounds, grid_w, grid_h)
    return raster_stage(triangles, geom.faces, bins)


@dataclass(frozen=True)
class Lighting:
    """Where FLAT and GOURAUD shading evaluated the lighting (empty arrays where a mode needs none).

    face_side : (F,) int8 1 where the face's front faces the viewer, 0 where not (visible faces only)
    face_light : (F, 6) float64 FLAT: per face (L, L0), radiance W/(sr m^2) with the material's base
        colour and with a zero one (see :func:`shading._light_point`)
    corner_point : (F, 3) int64 GOURAUD: the shading point of each face corner
    front_light, back_light : (S, 6) float64 GOURAUD: (L, L0) per shading point, front / flipped normal
    evaluations : how many points were lit (FLAT: visible faces; GOURAUD: needed points x sides)
    """

    face_side: np.ndarray
    face_light: np.ndarray
    corner_point: np.ndarray
    front_light: np.ndarray
    back_light: np.ndarray
    evaluations: int


def lighting_stage(inputs: RasterInputs, fragments: Fragments, scene: Scene, surf, env) -> Lighting:
    """FLAT: light each visible face once; GOURAUD: light each shading point of a visible face once.

    surf, env : the :class:`SurfaceArrays` and :class:`LightingInputs` of the frame.
    """
    geom = inputs.merged
    mode = SHADING_MODES[scene.render.shading]
    n_faces = geom.faces.shape[0]
    empty6 = np.zeros((0, 6))
    if mode not in (FLAT, GOURAUD):
        return Lighting(np.zeros(0, np.int8), empty6, np.zeros((0, 3), np.int64), empty6, empty6, 0)
    visible = np.zeros(n_faces, dtype=np.uint8)
    with dynamic_schedule(16):
        mark_visible_faces(fragments.face_id, visible)
    face_side = np.zeros(n_faces, dtype=np.int8)
    face_light = np.zeros((n_faces, 6)) if mode == FLAT else empty6
    if mode == GOURAUD:
        corner_point, point_vertex, point_material = per_geometry(
            geom, "points", lambda: shading_points(geom.faces, geom.face_material)
        )
    else:
        corner_point, point_vertex = np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    needed = np.zeros(point_vertex.shape[0], dtype=np.uint8)
    with threads_for(n_faces):
        lit = shade_faces(mode, visible, surf, env, corner_point, face_side, face_light, needed)
    front_light = back_light = empty6
    if mode == GOURAUD:
        front_light = np.zeros((point_vertex.shape[0], 6))
        back_light = np.zeros((point_vertex.shape[0], 6)) if geom.two_sided.any() else front_light
        with threads_for(len(point_vertex)):
            lit = shade_points(needed, point_vertex, point_material, surf, env, front_light, back_light)
    return Lighting(face_side, face_light, corner_point, front_light, back_light, int(lit))


def surface_arrays(geom: MergedGeometry) -> SurfaceArrays:
    """The merged geometry bundled for the shading kernels."""
    return SurfaceArrays(
        geom.positions,
        geom.normals,
        geom.uvs,
        geom.faces,
        geom.face_material,
        geom.face_normals,
        geom.records,
        zero_base_records(geom.records),
        geom.emission,
        geom.two_sided,
        geom.texture_table,
        geom.texels,
    )


def lighting_inputs(inputs: RasterInputs, scene: Scene, occ) -> LightingInputs:
    """The frame's lights, ambient, occluder (``occ``: see :mod:`.shadows`) and camera, bundled."""
    geom = inputs.merged
    return LightingInputs(
        geom.blob,
        inputs.lights,
        inputs.ambient,
        bool(scene.render.shadows),
        *occ.arrays(),
        occ.lane_face,
        occ.stack_size,
        view_axes(scene.camera),
        scene.camera.projection == "orthographic",
    )


def view_axes(camera) -> np.ndarray:
    """(6,) the camera position (world, metres), then its unit view axis (forward)."""
    return np.concatenate([np.asarray(camera.position, float), -camera.basis()[2]])


def shade_stage(inputs: RasterInputs, fragments: Fragments, scene: Scene) -> ShadedSamples:
    """Shade every sample of the visibility buffer in the scene's shading mode (see :mod:`.shading`)."""
    geom = inputs.merged
    if scene.render.shadows:  # one BVH per merged geometry, kept while camera, lights or settings change
        occ = per_geometry(geom, "occluder", lambda: build_occluder(geom.positions, geom.faces))
    else:
        occ = empty_occluder()
    surf, env = surface_arrays(geom), lighting_inputs(inputs, scene, occ)
    lighting = lighting_stage(inputs, fragments, scene, surf, env)
    grid_h, grid_w = fragments.face_id.shape
    color = frame_buffer("color", (grid_h, grid_w, 3), np.float32)
    depth = frame_buffer("depth", (grid_h, grid_w), np.float32)
    normal = frame_buffer("normal", (grid_h, grid_w, 3), np.float32)
    background = np.broadcast_to(np.asarray(scene.background, dtype=np.float64), 3).copy()
    mode = SHADING_MODES[scene.render.shading]
    args = (
        mode,
        fragments.face_id,
        fragments.bary,
        surf,
        env,
        background,
        lighting.face_side,
        lighting.face_light,
        lighting.corner_point,
        lighting.front_light,
        lighting.back_light,
        color,
        depth,
        normal,
    )
    kernel = shade_kernel(mode, geom.records, grid_h * grid_w)
    if kernel is not shade_samples and not runnable(kernel, args):
        kernel = shade_samples  # the frame's own kernel compiles in the background (interactive use)
    with dynamic_schedule():
        kernel(*args)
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
    stages = "{desc}: {n_fmt}/{total_fmt} stages"  # no rate or ETA: the first frame's stages compile
    with tqdm(total=4, desc="raster", bar_format=stages, delay=1.0, disable=not progress, leave=False) as bar:
        inputs = raster_inputs(scene)
        bar.update(1)
        fragments = rasterize_scene(inputs.merged, scene, width * sx, height * sy)
        bar.update(1)
        shaded = shade_stage(inputs, fragments, scene)
        bar.update(1)
        result = resolve_stage(shaded, fragments, sx, sy)
        bar.update(1)
    return result
