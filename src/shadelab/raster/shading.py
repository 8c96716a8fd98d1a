"""Shading: the local illumination model, evaluated where the shading mode says.

One lighting function (:func:`local_illumination`) serves all three modes,

    L = ka La + sum_j f_r(wi_j, wo) E_j cos(theta_j) (+ Le from the front of emissive faces),

with f_r and ka from the compiled BRDF kernels and E_j, wi_j from the lights. The modes differ only in
where it is evaluated:

* FLAT: once per visible face (:func:`shade_faces`), at its centroid, with the geometric normal;
* GOURAUD: once per shading point (:func:`shade_points`) -- a (vertex, material) pair, so that a vertex
  shared by faces of different materials gets each material's colour -- with the vertex normal, for the
  points of visible faces; the samples blend their face's three point colours with the
  perspective-correct barycentrics;
* PHONG: normal and position interpolated, the normal renormalised, lighting at every sample.

A texture modulates every sample in every mode (see :func:`_light_point`).

Facing: a face whose geometric normal points away from the viewer is a back face. Two-sided materials
flip the normals to face the viewer (smooth glass keeps them); one-sided materials are black from behind.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from ..brdf import record as R
from ..brdf.frame import orthonormal_basis, to_local
from ..brdf.jit import JIT, PARALLEL_JIT
from ..brdf.kernels import brdf_ambient, brdf_eval
from ..scene.lights import light_incidence
from .shadows import occluded
from .textures import sample_texture

FLAT = 0
GOURAUD = 1
PHONG = 2
SHADING_MODES = {"flat": FLAT, "gouraud": GOURAUD, "phong": PHONG}
ROW_GROUPS = 64


MIN_VIEW_COS = 1e-4
SMALL_BLOB = 1 << 16  # measured-BRDF tables up to this many values are copied per thread


class SurfaceArrays(NamedTuple):
    """The merged geometry as the shading kernels read it (world space, metres, linear RGB).

    positions, normals : (V, 3) float64; uvs : (V, 2) float64; faces : (F, 3) int64;
    face_material : (F,) int32; face_normals : (F, 3) float64 unit geometric normals (front side);
    records : (M, RECORD_SIZE) float64 BRDF records; records0 : the same with a zero base colour
    (see :func:`_light_point`); emission : (M, 3) float64 W/(sr m^2); two_sided : (M,) bool;
    texture_info : (M, 3) int64 (offset, width, height) into texels : (T, 3) float32.
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    faces: np.ndarray
    face_material: np.ndarray
    face_normals: np.ndarray
    records: np.ndarray
    records0: np.ndarray
    emission: np.ndarray
    two_sided: np.ndarray
    texture_info: np.ndarray
    texels: np.ndarray


class LightingInputs(NamedTuple):
    """What the local model reads besides the surface point, the same for every sample of a frame.

    blob : (B,) float64 measured-BRDF tables of the records; lights : (N, LIGHT_RECORD_SIZE) float64
    (see :mod:`shadelab.scene.lights`); ambient : (3,) float64 La, W/(sr m^2);
    shadows : trace shadow rays toward the lights; offset : metres a shadow ray starts off the surface;
    bvh_bounds, bvh_links, bvh_triangles : the occluder of the shadow rays (see :mod:`.shadows`);
    camera : (6,) float64 the eye (world, metres) and the unit view axis; orthographic : parallel view.

    The hot loops take blob, lights and ambient out of the bundle once per thread (see
    :func:`thread_arrays`): reading an array out of a tuple touches its reference count.
    """

    blob: np.ndarray
    lights: np.ndarray
    ambient: np.ndarray
    shadows: bool
    offset: float
    bvh_bounds: np.ndarray
    bvh_links: np.ndarray
    bvh_triangles: np.ndarray
    camera: np.ndarray
    orthographic: bool


@nb.njit(inline="always", **JIT)
def thread_arrays(env):
    """(blob, lights, ambient) of ``env`` for one thread: its own copies of the light table and of a
    small blob, since a reference count the threads share is a cache line they fight over."""
    blob = env.blob.copy() if env.blob.size <= SMALL_BLOB else env.blob
    return blob, env.lights.copy(), env.ambient.copy()


@nb.njit(**JIT)
def onto_horizon(w):
    """Local direction w moved up to z = MIN_VIEW_COS, keeping its azimuth.

    An interpolated (vertex or Phong) normal can face away from the viewer near the silhouette of a
    front face; the lecture's local model L = ka La + Li (kd s.n + ks (r.v)^ke) does not depend on
    the sign of n.v there, while a BRDF is 0 for a view below its horizon (black notches). Back faces of
    one-sided materials never get here: they are black before lighting.
    """
    s2 = w[0] * w[0] + w[1] * w[1]
    if s2 <= 0.0:
        return (0.0, 0.0, 1.0)
    k = math.sqrt((1.0 - MIN_VIEW_COS * MIN_VIEW_COS) / s2)
    return (w[0] * k, w[1] * k, MIN_VIEW_COS)


@nb.njit(inline="always", **JIT)  # inlined into the shading loops (measurably faster)
def local_illumination(rec, blob, lights, ambient, env, p, n, g, v):
    """Reflected radiance (r, g, b), W/(sr m^2), at point p (world, metres) toward the viewer.

    n : unit shading normal; g : unit geometric normal (both on the viewer's side); v : unit direction
    toward the viewer (3-tuples, world space). rec, blob : the BRDF record and tables; lights, ambient :
    the thread's (see :func:`thread_arrays`); env : the :class:`LightingInputs`, read for the shadow
    rays (with ``env.shadows`` a ray toward each light, started ``env.offset`` metres off the surface,
    must reach it unblocked).
    """
    t, b = orthonormal_basis(n[0], n[1], n[2])
    wo = to_local(t, b, n, v)
    if wo[2] < MIN_VIEW_COS and rec[R.MODEL] != R.DIELECTRIC:
        wo = onto_horizon(wo)
    ka_r, ka_g, ka_b = brdf_ambient(rec, blob, wo[2])
    r, gr, bl = ka_r * ambient[0], ka_g * ambient[1], ka_b * ambient[2]
    for j in range(lights.shape[0]):
        wx, wy, wz, er, eg, eb, dist = light_incidence(lights[j], p[0], p[1], p[2])
        cos_i = n[0] * wx + n[1] * wy + n[2] * wz
        if cos_i <= 0.0 or er + eg + eb <= 0.0:
            continue
        if env.shadows:
            offset = env.offset
            side = offset if g[0] * wx + g[1] * wy + g[2] * wz >= 0.0 else -offset
            ox, oy, oz = p[0] + side * g[0], p[1] + side * g[1], p[2] + side * g[2]
            bvh = env.bvh_bounds, env.bvh_links, env.bvh_triangles
            if occluded(*bvh, ox, oy, oz, wx, wy, wz, dist - offset):
                continue
        fr, fg, fb = brdf_eval(rec, blob, to_local(t, b, n, (wx, wy, wz)), wo)
        r += fr * er * cos_i
        gr += fg * eg * cos_i
        bl += fb * eb * cos_i
    return r, gr, bl


@nb.njit(inline="always", **JIT)
def view_direction(px, py, pz, camera, orthographic):
    """Unit direction from p toward the viewer; camera : (6,) position, then the view axis (forward)."""
    if orthographic:
        return -camera[3], -camera[4], -camera[5]
    dx, dy, dz = camera[0] - px, camera[1] - py, camera[2] - pz
    inv = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
    return dx * inv, dy * inv, dz * inv


@nb.njit(**JIT)
def _unit(x, y, z):
    length2 = x * x + y * y + z * z
    if length2 <= 0.0:
        return 0.0, 0.0, 1.0
    inv = 1.0 / math.sqrt(length2)
    return x * inv, y * inv, z * inv


@nb.njit(**JIT)
def _textured_record(scratch, m, u, v, records, texture_info, texels):
    """Fill scratch with the record of material m, its base colour times the texture at (u, v)."""
    tr, tg, tb = sample_texture(texels, texture_info[m, 0], texture_info[m, 1], texture_info[m, 2], u, v)
    scratch[:] = records[m]
    scratch[R.COLOR_A] *= tr
    scratch[R.COLOR_A + 1] *= tg
    scratch[R.COLOR_A + 2] *= tb


@nb.njit(**JIT)
def _light_point(rec, rec0, textured, blob, lights, ambient, env, p, n, g, out, row):
    """Light one shading point and store (L, L0) in out[row, 0:6]; returns 1 (one point lit).

    The reflected radiance is affine in each channel of the base colour, L(t c) = L0 + t (L(c) - L0)
    with L0 = L(0), so lighting evaluated at a vertex or centroid can still be modulated by the texel t
    of every sample. L0 (from rec0: the record with a zero base colour) is only evaluated when
    ``textured``, else stored as 0. p, n, g : point, shading and geometric normal (world, unit normals);
    blob, lights, ambient : the thread's (see :func:`thread_arrays`); env : the rest of
    :class:`LightingInputs`.
    """
    v = view_direction(p[0], p[1], p[2], env.camera, env.orthographic)
    r, gr, b = local_illumination(rec, blob, lights, ambient, env, p, n, g, v)
    out[row, 0], out[row, 1], out[row, 2] = r, gr, b
    r, gr, b = (0.0, 0.0, 0.0)
    if textured:
        r, gr, b = local_illumination(rec0, blob, lights, ambient, env, p, n, g, v)
    out[row, 3], out[row, 4], out[row, 5] = r, gr, b
    return 1


@nb.njit(**PARALLEL_JIT)
def mark_visible_faces(face_id, visible):
    """visible[f] = 1 for every face f that owns a sample of face_id (Hs, Ws); visible (F,) uint8 = 0."""
    for i in nb.prange(face_id.shape[0]):
        for j in range(face_id.shape[1]):
            f = face_id[i, j]
            if f >= 0:
                visible[f] = 1  # threads may store the same 1 concurrently: harmless


def zero_base_records(records: np.ndarray) -> np.ndarray:
    """(M, RECORD_SIZE) copy of the BRDF records with the base colour set to 0 (see _light_point)."""
    records0 = records.copy()
    records0[:, R.COLOR_A : R.COLOR_A + 3] = 0.0
    return records0


@nb.njit(**PARALLEL_JIT)
def shade_faces(mode, visible, surf, env, corner_point, face_side, face_light, point_needed):
    """Per visible face (visible (F,) uint8): its facing, and for FLAT its lighting, once per face.

    surf : :class:`SurfaceArrays`; env : :class:`LightingInputs`.
    face_side (F,) int8 <- 1 when the face's front (the side of face_normals) faces the viewer, else 0
    (a plane faces the same way from all its points). FLAT: face_light (F, 6) <- (L, L0) at the centroid
    with the geometric normal (flipped toward the viewer on two-sided back faces, 0 on one-sided ones).
    GOURAUD: point_needed[corner_point[f, k]] <- 1 (corner_point (F, 3), see :func:`shading_points`).
    Returns the number of points lit (lighting evaluations).
    """
    faces, positions = surf.faces, surf.positions
    n_faces = faces.shape[0]
    lit = np.zeros(ROW_GROUPS, dtype=np.int64)
    for c in nb.prange(ROW_GROUPS):
        blob, lights, ambient = thread_arrays(env)
        local_records, local_records0 = surf.records.copy(), surf.records0.copy()
        count = 0
        for f in range(c * n_faces // ROW_GROUPS, (c + 1) * n_faces // ROW_GROUPS):
            if visible[f] == 0:
                continue
            v0, v1, v2 = faces[f, 0], faces[f, 1], faces[f, 2]
            q = (
                (positions[v0, 0] + positions[v1, 0] + positions[v2, 0]) / 3.0,
                (positions[v0, 1] + positions[v1, 1] + positions[v2, 1]) / 3.0,
                (positions[v0, 2] + positions[v1, 2] + positions[v2, 2]) / 3.0,
            )
            gx, gy, gz = surf.face_normals[f, 0], surf.face_normals[f, 1], surf.face_normals[f, 2]
            vx, vy, vz = view_direction(q[0], q[1], q[2], env.camera, env.orthographic)
            front = gx * vx + gy * vy + gz * vz > 0.0
            face_side[f] = 1 if front else 0
            if mode == GOURAUD:
                for k in range(3):
                    point_needed[corner_point[f, k]] = 1
                continue
            m = surf.face_material[f]
            if not front and not surf.two_sided[m]:
                for k in range(6):
                    face_light[f, k] = 0.0
                continue
            sign = -1.0 if not front and surf.records[m, R.MODEL] != R.DIELECTRIC else 1.0
            g = (sign * gx, sign * gy, sign * gz)
            rec, rec0, textured = local_records[m], local_records0[m], surf.texture_info[m, 1] > 0
            count += _light_point(rec, rec0, textured, blob, lights, ambient, env, q, g, g, face_light, f)
        lit[c] = count
    return lit.sum()


@nb.njit(**PARALLEL_JIT)
def shade_points(point_needed, point_vertex, point_material, surf, env, front_light, back_light):
    """GOURAUD: light every needed shading point (a (vertex, material) pair, see :func:`shading_points`)
    once, with its vertex normal (which also offsets shadow rays).

    point_needed (S,) uint8; point_vertex, point_material (S,) int64; surf : :class:`SurfaceArrays`;
    env : :class:`LightingInputs`. front_light (S, 6) <- (L, L0) of the front side; back_light (S, 6) <-
    the same with the normal flipped, for two-sided materials (smooth glass keeps the normal).
    Returns the number of points lit.
    """
    n_points = point_vertex.shape[0]
    lit = np.zeros(ROW_GROUPS, dtype=np.int64)
    for c in nb.prange(ROW_GROUPS):
        blob, lights, ambient = thread_arrays(env)
        local_records, local_records0 = surf.records.copy(), surf.records0.copy()
        count = 0
        for s in range(c * n_points // ROW_GROUPS, (c + 1) * n_points // ROW_GROUPS):
            if point_needed[s] == 0:
                continue
            v, m = point_vertex[s], point_material[s]
            p = (surf.positions[v, 0], surf.positions[v, 1], surf.positions[v, 2])
            n = (surf.normals[v, 0], surf.normals[v, 1], surf.normals[v, 2])
            textured = surf.texture_info[m, 1] > 0
            rec, rec0 = local_records[m], local_records0[m]
            # two-sided materials are lit a second time with the flipped normal, for their back faces
            for side in range(2 if surf.two_sided[m] else 1):
                if side == 1 and surf.records[m, R.MODEL] != R.DIELECTRIC:
                    n = (-n[0], -n[1], -n[2])
                out = front_light if side == 0 else back_light
                count += _light_point(rec, rec0, textured, blob, lights, ambient, env, p, n, n, out, s)
        lit[c] = count
    return lit.sum()


def shading_points(faces: np.ndarray, face_material: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gouraud's shading points: the distinct (vertex, material) pairs of the faces' corners.

    A vertex shared by faces of different materials needs each material's colour, so it becomes one
    point per material. faces (F, 3), face_material (F,). Returns corner_point (F, 3) int64 (the point
    of each face corner), point_vertex (S,) int64 and point_material (S,) int64.
    """
    n_materials = int(face_material.max()) + 1 if len(face_material) else 1
    keys = faces.astype(np.int64) * n_materials + face_material.astype(np.int64)[:, None]
    if n_materials == 1:
        unique, inverse = np.arange(int(faces.max()) + 1 if faces.size else 0), keys
    else:
        unique, inverse = np.unique(keys.ravel(), return_inverse=True)
    return (
        np.ascontiguousarray(inverse.reshape(faces.shape), dtype=np.int64),
        unique // n_materials,
        unique % n_materials,
    )


@nb.njit(**PARALLEL_JIT)
def shade_samples(
    mode,
    face_id,
    bary,
    surf,
    env,
    background,
    face_side,
    face_light,
    corner_point,
    front_light,
    back_light,
    color,
    depth,
    normal,
):
    """Shade every sample of the visibility buffer.

    face_id (Hs, Ws), bary (Hs, Ws, 2): the :class:`~shadelab.raster.types.Fragments`;
    surf : :class:`SurfaceArrays`; env : :class:`LightingInputs`; background (3,) radiance.
    PHONG lights every sample; FLAT reads face_side and face_light (from :func:`shade_faces`),
    GOURAUD face_side and, through corner_point (F, 3), the point colours front_light / back_light
    (S, 6) (from :func:`shade_points`), blended with the perspective-correct barycentrics. The texture
    modulates every sample in every mode.
    Writes color (Hs, Ws, 3) radiance, depth (Hs, Ws) view-axis distance in metres, normal (Hs, Ws, 3).
    """
    # arrays out of the bundles once: reading one out of a tuple touches its reference count
    positions, normals, uvs, faces = surf.positions, surf.normals, surf.uvs, surf.faces
    face_material, face_normals = surf.face_material, surf.face_normals
    records, emission, texels = surf.records, surf.emission, surf.texels
    texture_info, two_sided = surf.texture_info, surf.two_sided
    camera, orthographic = env.camera, env.orthographic
    n_rows = face_id.shape[0]
    for group in nb.prange(ROW_GROUPS):  # interleaved rows: every thread gets a share of the busy ones
        # per-thread copies: views into thread-local arrays keep the threads off each other's refcounts
        blob, lights, ambient = thread_arrays(env)
        local_records = records.copy()
        rec = local_records[0].copy()
        rec_m = 0
        for i in range(group, n_rows, ROW_GROUPS):
            for j in range(face_id.shape[1]):
                f = face_id[i, j]
                if f < 0:
                    for c in range(3):
                        color[i, j, c] = background[c]
                        normal[i, j, c] = 0.0
                    depth[i, j] = np.inf
                    continue
                m = face_material[f]
                textured = texture_info[m, 1] > 0
                b1, b2 = bary[i, j, 0], bary[i, j, 1]
                b0 = 1.0 - b1 - b2
                v0, v1, v2 = faces[f, 0], faces[f, 1], faces[f, 2]
                px = b0 * positions[v0, 0] + b1 * positions[v1, 0] + b2 * positions[v2, 0]
                py = b0 * positions[v0, 1] + b1 * positions[v1, 1] + b2 * positions[v2, 1]
                pz = b0 * positions[v0, 2] + b1 * positions[v1, 2] + b2 * positions[v2, 2]
                depth[i, j] = (
                    (px - camera[0]) * camera[3] + (py - camera[1]) * camera[4] + (pz - camera[2]) * camera[5]
                )
                gx, gy, gz = face_normals[f, 0], face_normals[f, 1], face_normals[f, 2]
                vx, vy, vz = view_direction(px, py, pz, camera, orthographic)
                if mode == PHONG:
                    front = gx * vx + gy * vy + gz * vz > 0.0
                else:
                    front = face_side[f] == 1
                sign = 1.0
                if not front:
                    if not two_sided[m]:
                        sign = 0.0  # one-sided back face: black, but the normal image still shows it
                    elif records[m, R.MODEL] != R.DIELECTRIC:
                        sign = -1.0
                # the interpolated normal, on the viewer's side like the geometric one
                nx, ny, nz = _unit(
                    b0 * normals[v0, 0] + b1 * normals[v1, 0] + b2 * normals[v2, 0],
                    b0 * normals[v0, 1] + b1 * normals[v1, 1] + b2 * normals[v2, 1],
                    b0 * normals[v0, 2] + b1 * normals[v1, 2] + b2 * normals[v2, 2],
                )
                if sign == 0.0:
                    for c in range(3):
                        color[i, j, c] = 0.0
                    normal[i, j, 0], normal[i, j, 1], normal[i, j, 2] = nx, ny, nz
                    continue
                nx, ny, nz = sign * nx, sign * ny, sign * nz
                gx, gy, gz = sign * gx, sign * gy, sign * gz
                if mode == FLAT or mode == GOURAUD:
                    # (L, L0): lighting from the face or its corners' points, interpolated
                    if mode == FLAT:
                        lr, lg, lb = face_light[f, 0], face_light[f, 1], face_light[f, 2]
                        zr, zg, zb = face_light[f, 3], face_light[f, 4], face_light[f, 5]
                        nx, ny, nz = gx, gy, gz
                    else:
                        s0, s1, s2 = corner_point[f, 0], corner_point[f, 1], corner_point[f, 2]
                        side = front_light if front else back_light
                        lr = b0 * side[s0, 0] + b1 * side[s1, 0] + b2 * side[s2, 0]
                        lg = b0 * side[s0, 1] + b1 * side[s1, 1] + b2 * side[s2, 1]
                        lb = b0 * side[s0, 2] + b1 * side[s1, 2] + b2 * side[s2, 2]
                        zr = b0 * side[s0, 3] + b1 * side[s1, 3] + b2 * side[s2, 3]
                        zg = b0 * side[s0, 4] + b1 * side[s1, 4] + b2 * side[s2, 4]
                        zb = b0 * side[s0, 5] + b1 * side[s1, 5] + b2 * side[s2, 5]
                    if textured:
                        u = b0 * uvs[v0, 0] + b1 * uvs[v1, 0] + b2 * uvs[v2, 0]
                        v = b0 * uvs[v0, 1] + b1 * uvs[v1, 1] + b2 * uvs[v2, 1]
                        tr, tg, tb = sample_texture(
                            texels, texture_info[m, 0], texture_info[m, 1], texture_info[m, 2], u, v
                        )
                        r, g, b = zr + tr * (lr - zr), zg + tg * (lg - zg), zb + tb * (lb - zb)
                    else:
                        r, g, b = lr, lg, lb
                else:
                    if textured:
                        u = b0 * uvs[v0, 0] + b1 * uvs[v1, 0] + b2 * uvs[v2, 0]
                        v = b0 * uvs[v0, 1] + b1 * uvs[v1, 1] + b2 * uvs[v2, 1]
                        _textured_record(rec, m, u, v, local_records, texture_info, texels)
                        rec_m = -1
                    elif m != rec_m:
                        rec[:] = local_records[m]
                        rec_m = m
                    r, g, b = local_illumination(
                        rec,
                        blob,
                        lights,
                        ambient,
                        env,
                        (px, py, pz),
                        (nx, ny, nz),
                        (gx, gy, gz),
                        (vx, vy, vz),
                    )
                if front or two_sided[m]:
                    r += emission[m, 0]
                    g += emission[m, 1]
                    b += emission[m, 2]
                color[i, j, 0], color[i, j, 1], color[i, j, 2] = r, g, b
                normal[i, j, 0], normal[i, j, 1], normal[i, j, 2] = nx, ny, nz
