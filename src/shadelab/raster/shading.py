"""Shading: the local illumination model, evaluated where the shading mode says.

One lighting function (:func:`shadelab.scene.illumination.local_illumination`, the tracers' too)
serves all three modes,

    L = ka La + sum_j f_r(wi_j, wo) E_j cos(theta_j) (+ Le from the front of emissive faces),

with f_r and ka from the compiled BRDF kernels and E_j, wi_j from the lights. The modes differ only in
where it is evaluated:

* FLAT: once per visible face (:func:`shade_faces`), at its centroid, with the geometric normal;
* GOURAUD: once per shading point (:func:`shade_points`) -- a (vertex, material) pair, so that a vertex
  shared by faces of different materials gets each material's colour -- with the vertex normal, for the
  points of visible faces; the samples blend their face's three point colours with the
  perspective-correct barycentrics;
* PHONG: normal and position interpolated, the normal renormalised, lighting at every sample
  (untextured samples in runs, :func:`light_run`: the same sum, one step per loop).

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
from ..brdf import specialize
from ..brdf.batch import ANY, FIXED_MODEL, fixed_eval, fixed_ids
from ..brdf.frame import orthonormal_basis, to_local
from ..brdf.jit import JIT, PARALLEL_JIT, UNCOUNTED_JIT
from ..brdf.kernels import brdf_ambient, brdf_eval, transmits
from ..brdf.specialize import record_tuple
from ..scene.illumination import light_cosine, local_illumination, offset_origin
from ..scene.lights import light_incidence
from ..scene.texturing import is_textured, mapped_normal, sample_texture, textured_record
from ..trace.aggregate import aggregate_of_bvh, occluded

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
    texture_info : (M, 9) int64 (offset, width, height) into texels : (T, 3) float32 of the base-colour,
    metallic-roughness and normal textures (see :mod:`shadelab.scene.texturing`).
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
    shadows : trace shadow rays toward the lights (from
    :func:`~shadelab.scene.illumination.offset_origin`); occluder_nodes, occluder_links,
    occluder_groups, occluder_lane_face, shadow_stack : the BVH whose aggregate
    (:func:`shadelab.trace.aggregate.aggregate_of_bvh`) answers them, and the stack entries they need;
    camera : (6,) float64 the eye (world, metres) and the unit view axis; orthographic : parallel view.

    The hot loops take blob, lights and ambient out of the bundle once per thread (see
    :func:`thread_arrays`): reading an array out of a tuple touches its reference count.
    """

    blob: np.ndarray
    lights: np.ndarray
    ambient: np.ndarray
    shadows: bool
    occluder_nodes: np.ndarray
    occluder_links: np.ndarray
    occluder_groups: np.ndarray
    occluder_lane_face: np.ndarray
    shadow_stack: int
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


@nb.njit(inline="always", **JIT)
def shadow_blocked(env, stack, o, d, t_max):
    """The rasterizer's shadow query for :func:`~shadelab.scene.illumination.local_illumination`: with
    ``env.shadows`` (env : :class:`LightingInputs`), True when a triangle of the occluder lies on
    o + t d for 0 < t < t_max (world, metres); stack : (env.shadow_stack,) float64."""
    if not env.shadows:
        return False
    aggregate = aggregate_of_bvh(
        env.occluder_nodes, env.occluder_links, env.occluder_groups, env.occluder_lane_face
    )
    return occluded(aggregate, stack, -1, o, d, t_max, False)


@nb.njit(inline="always", **JIT)  # inlined into the shading loops: no call per sample
def reflected_radiance(rec, blob, lights, ambient, env, p, n, g, v, stack):
    """Reflected radiance (r, g, b), W/(sr m^2), at point p (world, metres) toward the viewer: the
    local model (:func:`shadelab.scene.illumination.local_illumination`) in the shading frame of n,
    with the view moved onto its horizon where it is below it (:func:`onto_horizon`, smooth glass
    excepted).

    n : unit shading normal; g : unit geometric normal (both on the viewer's side); v : unit direction
    toward the viewer (3-tuples, world space). rec, blob : the BRDF record and tables; lights, ambient :
    the thread's (see :func:`thread_arrays`); env : the :class:`LightingInputs`, read for the shadow
    rays (:func:`shadow_blocked`); stack : (env.shadow_stack,) float64 work space of those rays.
    """
    t, b = orthonormal_basis(n[0], n[1], n[2])
    wo = to_local(t, b, n, v)
    if wo[2] < MIN_VIEW_COS and not transmits(int(rec[R.MODEL])):
        wo = onto_horizon(wo)
    return local_illumination(rec, blob, lights, ambient, p, g, (t, b, n), wo, shadow_blocked, env, stack)


# A run: up to RUN_SAMPLES consecutive samples of a row on faces of one material, which PHONG shading
# lights together (gather_run, light_run, store_run), each step a loop over the samples that LLVM can
# vectorise. The run's scratch is one flat array, a row of RUN_SAMPLES values per quantity (constant
# offsets, which LLVM can tell apart; rows of a 2-d array it cannot): point, interpolated normal,
# geometric normal, depth (gather_run); the side's sign, local view direction, tangent, bitangent, light
# direction (world, local), irradiance, cos theta, distance to the light and the radiance (light_run).
RUN_P, RUN_N, RUN_SIGN, RUN_G, RUN_DEPTH = 0, 3, 6, 7, 10
RUN_WO, RUN_T, RUN_B, RUN_W, RUN_WI, RUN_E, RUN_COS, RUN_DIST, RUN_L = 11, 14, 17, 20, 23, 26, 29, 30, 31
RUN_ROWS = 34
RUN_SAMPLES = 128  # the scratch (34 KB) stays in the L1/L2 caches (and off mmap)


@nb.njit(inline="always", **JIT)
def run_get(run, row, k):
    """Sample k's values in rows row, row + 1, row + 2 of a run's scratch, as a 3-tuple."""
    return run[row * RUN_SAMPLES + k], run[(row + 1) * RUN_SAMPLES + k], run[(row + 2) * RUN_SAMPLES + k]


@nb.njit(inline="always", **JIT)
def run_set(run, row, k, v):
    """Store the 3-tuple v as sample k's values in rows row .. row + 2 of a run's scratch (one statement
    per row: a loop over the tuple's items, LLVM does not vectorise)."""
    run[row * RUN_SAMPLES + k] = v[0]
    run[(row + 1) * RUN_SAMPLES + k] = v[1]
    run[(row + 2) * RUN_SAMPLES + k] = v[2]


@nb.njit(inline="always", **JIT)
def surface_at(faces, positions, normals, f, b1, b2):
    """(p, n): point (world, metres) and interpolated normal (not unit) of face f at the perspective-
    correct barycentrics (1 - b1 - b2, b1, b2); faces, positions, normals : see :class:`SurfaceArrays`.
    The corners are indexed unsigned: Numba wraps signed indices around (negative from the end), which
    costs instructions per load."""
    b0 = 1.0 - b1 - b2
    v0, v1, v2 = np.uint64(faces[f, 0]), np.uint64(faces[f, 1]), np.uint64(faces[f, 2])
    p = (
        b0 * positions[v0, 0] + b1 * positions[v1, 0] + b2 * positions[v2, 0],
        b0 * positions[v0, 1] + b1 * positions[v1, 1] + b2 * positions[v2, 1],
        b0 * positions[v0, 2] + b1 * positions[v1, 2] + b2 * positions[v2, 2],
    )
    n = (
        b0 * normals[v0, 0] + b1 * normals[v1, 0] + b2 * normals[v2, 0],
        b0 * normals[v0, 1] + b1 * normals[v1, 1] + b2 * normals[v2, 1],
        b0 * normals[v0, 2] + b1 * normals[v1, 2] + b2 * normals[v2, 2],
    )
    return p, n


@nb.njit(inline="always", **JIT)
def view_depth(p, camera):
    """Distance of p (world, metres) in front of the camera along its view axis (camera : (6,))."""
    return (p[0] - camera[0]) * camera[3] + (p[1] - camera[1]) * camera[4] + (p[2] - camera[2]) * camera[5]


@nb.njit(**UNCOUNTED_JIT)
def gather_run(i, cols, fids, count, bary, surf_arrays, camera, run):
    """The surface at the ``count`` samples of a run in sample row i, into rows RUN_P, RUN_N (not yet
    unit), RUN_G (the face's) and RUN_DEPTH (view-axis distance, metres) of ``run``.

    cols, fids (RUN_SAMPLES,) int64: the samples' columns and faces; bary (Hs, Ws, 2) the fragments'
    barycentrics; surf_arrays : (faces, positions, normals, face_normals) of :class:`SurfaceArrays`;
    camera : (6,) see :class:`LightingInputs`. Loads and sums only: LLVM keeps this loop scalar (it
    cannot rule out that the surface arrays overlap ``run``), so the rest waits for light_run's loops.
    """
    faces, positions, normals, face_normals = surf_arrays
    for k in range(count):
        j, f = np.uint64(cols[k]), np.uint64(fids[k])  # unsigned: see surface_at
        p, n = surface_at(faces, positions, normals, f, bary[i, j, 0], bary[i, j, 1])
        run[RUN_DEPTH * RUN_SAMPLES + k] = view_depth(p, camera)
        run_set(run, RUN_P, k, p)
        run_set(run, RUN_N, k, n)
        run_set(run, RUN_G, k, (face_normals[f, 0], face_normals[f, 1], face_normals[f, 2]))


@nb.njit(**UNCOUNTED_JIT)
def light_run(rec, blob, lights, ambient, env, back, run, count, stack):
    """:func:`reflected_radiance` at the ``count`` samples of a run (rows RUN_P, RUN_N, RUN_G filled by
    :func:`gather_run`): writes RUN_SIGN (the side seen: 1 the front, else ``back``: 0 a one-sided
    material, black, -1 two-sided, +1 smooth glass), RUN_N (the unit shading normal on that side) and
    RUN_L (radiance r, g, b, W/(sr m^2)). The same arithmetic, sample for sample, one step per loop
    (the same :func:`~shadelab.scene.illumination.light_cosine` and shadow rays).

    rec, blob : the material's BRDF record and tables; lights, ambient : the thread's (see
    :func:`thread_arrays`); env : :class:`LightingInputs`; stack : (env.shadow_stack,) float64 for the
    shadow rays. LLVM vectorises the loops of the frames, the ambient term and the light directions; the
    BRDF loop calls the generic brdf_eval, except in the variants compiled for one model (FIXED_MODEL,
    see :func:`shade_kernel`), where it is one straight piece of code that LLVM vectorises too.
    """
    transmitting = transmits(int(rec[R.MODEL]))
    camera, orthographic = env.camera, env.orthographic
    for k in range(count):
        p, g = run_get(run, RUN_P, k), run_get(run, RUN_G, k)
        v = view_direction(p[0], p[1], p[2], camera, orthographic)
        sign = 1.0 if g[0] * v[0] + g[1] * v[1] + g[2] * v[2] > 0.0 else back
        run[RUN_SIGN * RUN_SAMPLES + k] = sign
        run_set(run, RUN_G, k, (sign * g[0], sign * g[1], sign * g[2]))
        sign = 1.0 if sign == 0.0 else sign  # a black back face: lit anyway (store_run drops it)
        nx, ny, nz = _unit(*run_get(run, RUN_N, k))
        n = (sign * nx, sign * ny, sign * nz)
        t, b = orthonormal_basis(n[0], n[1], n[2])
        wo = to_local(t, b, n, v)
        if wo[2] < MIN_VIEW_COS and not transmitting:
            wo = onto_horizon(wo)
        run_set(run, RUN_N, k, n)
        run_set(run, RUN_T, k, t)
        run_set(run, RUN_B, k, b)
        run_set(run, RUN_WO, k, wo)
    params = record_tuple(rec)  # the record's values in registers: no store in the loops may alias them
    for k in range(count):
        ka = brdf_ambient(params, blob, abs(run[(RUN_WO + 2) * RUN_SAMPLES + k]))
        run_set(run, RUN_L, k, (ka[0] * ambient[0], ka[1] * ambient[1], ka[2] * ambient[2]))
    for j in range(lights.shape[0]):
        light = lights[j]
        for k in range(count):
            n, p = run_get(run, RUN_N, k), run_get(run, RUN_P, k)
            wx, wy, wz, er, eg, eb, dist = light_incidence(light, p[0], p[1], p[2])
            wi = to_local(run_get(run, RUN_T, k), run_get(run, RUN_B, k), n, (wx, wy, wz))
            cos_i = light_cosine(wi[2], run_get(run, RUN_G, k), (wx, wy, wz))
            if er + eg + eb <= 0.0:
                cos_i = 0.0
            run_set(run, RUN_W, k, (wx, wy, wz))
            run_set(run, RUN_WI, k, wi)
            run_set(run, RUN_E, k, (er, eg, eb))
            run[RUN_COS * RUN_SAMPLES + k], run[RUN_DIST * RUN_SAMPLES + k] = cos_i, dist
        if env.shadows:
            for k in range(count):
                if run[RUN_COS * RUN_SAMPLES + k] <= 0.0:
                    continue
                w, g, p = run_get(run, RUN_W, k), run_get(run, RUN_G, k), run_get(run, RUN_P, k)
                if shadow_blocked(env, stack, offset_origin(p, g, w), w, run[RUN_DIST * RUN_SAMPLES + k]):
                    run[RUN_COS * RUN_SAMPLES + k] = 0.0
        for k in range(count):
            cos_i = run[RUN_COS * RUN_SAMPLES + k]
            if FIXED_MODEL == ANY:
                if cos_i <= 0.0:
                    continue
                f = brdf_eval(rec, blob, run_get(run, RUN_WI, k), run_get(run, RUN_WO, k))
            else:  # evaluated everywhere (no branch), kept where lit
                f = fixed_eval(params, run_get(run, RUN_WI, k), run_get(run, RUN_WO, k))
            e, lit = run_get(run, RUN_E, k), cos_i > 0.0
            run[RUN_L * RUN_SAMPLES + k] += f[0] * e[0] * cos_i if lit else 0.0
            run[(RUN_L + 1) * RUN_SAMPLES + k] += f[1] * e[1] * cos_i if lit else 0.0
            run[(RUN_L + 2) * RUN_SAMPLES + k] += f[2] * e[2] * cos_i if lit else 0.0


@nb.njit(**UNCOUNTED_JIT)
def store_run(i, cols, count, run, emission, color, depth, normal):
    """Write the ``count`` samples of a run (after :func:`light_run`) into row i of the frame buffers
    (see :func:`shade_samples`): radiance plus ``emission`` (3-tuple, the material's), or black on a
    one-sided back face (RUN_SIGN 0), the unit normal and the depth."""
    row = np.uint64(i)  # unsigned indices: no wrap-around of negative ones to compute per sample
    for k in range(count):
        c = np.uint64(cols[k])
        lit = run[RUN_SIGN * RUN_SAMPLES + k] != 0.0
        radiance = run_get(run, RUN_L, k)
        color[row, c, 0] = radiance[0] + emission[0] if lit else 0.0
        color[row, c, 1] = radiance[1] + emission[1] if lit else 0.0
        color[row, c, 2] = radiance[2] + emission[2] if lit else 0.0
        normal[row, c, 0], normal[row, c, 1], normal[row, c, 2] = run_get(run, RUN_N, k)
        depth[row, c] = run[RUN_DEPTH * RUN_SAMPLES + k]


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


@nb.njit(inline="always", **JIT)
def copy_record(dst, records, m):
    """dst (RECORD_SIZE,) = records[m], element by element (a slice assignment may allocate a copy, which
    the uncounted kernels cannot)."""
    for q in range(dst.shape[0]):
        dst[q] = records[m, q]


@nb.njit(**JIT)
def _textured_record(scratch, m, u, v, records, texture_info, texels):
    """Fill scratch with the record of material m with its textures applied at (u, v)
    (:func:`shadelab.scene.texturing.textured_record`, the tracers' lookup too)."""
    textured_record(scratch, records, m, u, v, texture_info, texels)


@nb.njit(**JIT)
def _light_point(rec, rec0, textured, blob, lights, ambient, env, p, n, g, out, row, stack):
    """Light one shading point and store (L, L0) in out[row, 0:6]; returns 1 (one point lit).

    The reflected radiance is affine in each channel of the base colour, L(t c) = L0 + t (L(c) - L0)
    with L0 = L(0), so lighting evaluated at a vertex or centroid can still be modulated by the texel t
    of every sample. L0 (from rec0: the record with a zero base colour) is only evaluated when
    ``textured``, else stored as 0. p, n, g : point, shading and geometric normal (world, unit normals);
    blob, lights, ambient : the thread's (see :func:`thread_arrays`); env : the rest of
    :class:`LightingInputs`; stack : the shadow rays' (see :func:`reflected_radiance`).
    """
    v = view_direction(p[0], p[1], p[2], env.camera, env.orthographic)
    r, gr, b = reflected_radiance(rec, blob, lights, ambient, env, p, n, g, v, stack)
    out[row, 0], out[row, 1], out[row, 2] = r, gr, b
    r, gr, b = (0.0, 0.0, 0.0)
    if textured:
        r, gr, b = reflected_radiance(rec0, blob, lights, ambient, env, p, n, g, v, stack)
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
    # a metal's F0 is affine in the base colour too: mix(F0 dielectric, base colour, metallic)
    mr = records[:, R.MODEL] == R.METALLIC_ROUGHNESS
    for k in range(3):
        records0[mr, R.FRESNEL_A + k] = (1.0 - records[mr, R.METALLIC]) * records[mr, R.F0_DIELECTRIC]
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
        stack = np.empty(env.shadow_stack)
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
            sign = -1.0 if not front and not transmits(int(surf.records[m, R.MODEL])) else 1.0
            g = (sign * gx, sign * gy, sign * gz)
            rec, rec0, textured = local_records[m], local_records0[m], surf.texture_info[m, 1] > 0
            count += _light_point(
                rec, rec0, textured, blob, lights, ambient, env, q, g, g, face_light, f, stack
            )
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
        stack = np.empty(env.shadow_stack)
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
                if side == 1 and not transmits(int(surf.records[m, R.MODEL])):
                    n = (-n[0], -n[1], -n[2])
                out = front_light if side == 0 else back_light
                count += _light_point(rec, rec0, textured, blob, lights, ambient, env, p, n, n, out, s, stack)
        lit[c] = count
    return lit.sum()


FIXED_MIN_SAMPLES = 1 << 20
"""Frames with at least this many samples (1024 x 1024 at one sample per pixel) shade with a kernel
compiled for their model (:func:`shade_kernel`): it is compiled once per model and then loaded from the
disk cache, which pays off only on frames this large."""


def shade_kernel(mode: int, records: np.ndarray, samples: int):
    """The :func:`shade_samples` to run: for PHONG shading of one material whose model has a fixed
    kernel (:func:`shadelab.brdf.batch.fixed_ids`: Lambert, Phong, Blinn-Phong, microfacet) on a frame
    of ``samples`` >= FIXED_MIN_SAMPLES samples, the variant compiled for that model, whose BRDF loop
    in :func:`light_run` LLVM vectorises; else the generic kernel. records : (M, RECORD_SIZE) the
    frame's BRDF records.
    """
    if mode != PHONG or records.shape[0] != 1 or samples < FIXED_MIN_SAMPLES:
        return shade_samples
    ids = fixed_ids(records[0])
    return specialize.variant(shade_samples, np.float64, ids) if ids else shade_samples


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
    n_rows, width = face_id.shape
    lighting = face_side, face_light, corner_point, front_light, back_light
    frame = color, depth, normal
    for group in nb.prange(ROW_GROUPS):  # interleaved rows: every thread gets a share of the busy ones
        work = thread_work(env, surf.records, width)
        for i in range(group, n_rows, ROW_GROUPS):
            shade_row(i, mode, face_id, bary, surf, env, background, lighting, frame, work)


@nb.njit(inline="always", **JIT)
def thread_work(env, records, width):
    """One thread's arrays for :func:`shade_row`: (blob, lights, ambient) (:func:`thread_arrays`), its
    copy of the records (M, RECORD_SIZE), the record of the run and that of a textured sample
    (RECORD_SIZE,) each, a run's scratch (RUN_ROWS * RUN_SAMPLES,), its columns and faces (RUN_SAMPLES,)
    int64 and a shadow ray's stack (env.shadow_stack,) float64. Views into thread-local arrays keep the
    threads off each other's reference counts."""
    blob, lights, ambient = thread_arrays(env)
    local_records = records.copy()
    rec, tex_rec = local_records[0].copy(), local_records[0].copy()
    run = np.empty(RUN_ROWS * RUN_SAMPLES)
    cols, fids = np.empty(RUN_SAMPLES, dtype=np.int64), np.empty(RUN_SAMPLES, dtype=np.int64)
    return blob, lights, ambient, local_records, rec, tex_rec, run, cols, fids, np.empty(env.shadow_stack)


@nb.njit(**UNCOUNTED_JIT)
def shade_row(i, mode, face_id, bary, surf, env, background, lighting, frame, work):
    """Shade sample row i of the visibility buffer (see :func:`shade_samples`, whose arguments these are,
    lighting and frame bundled in tuples); work : the thread's arrays (:func:`thread_work`).

    Compiled without Numba's runtime: nothing it reads out of the bundles or passes on is
    reference-counted (a record sliced per sample would cost two atomic updates). PHONG collects
    consecutive untextured samples of one material into a run (columns ``cols``, record ``rec``) and
    lights them together (gather_run, light_run, store_run) when the material changes, the run is full
    or the row ends; the other modes and textured samples are lit one by one (``tex_rec``: the record
    with the texel in its base colour).
    """
    positions, normals, uvs, faces = surf.positions, surf.normals, surf.uvs, surf.faces
    face_material, face_normals = surf.face_material, surf.face_normals
    records, emission, texels = surf.records, surf.emission, surf.texels
    texture_info, two_sided = surf.texture_info, surf.two_sided
    camera, orthographic = env.camera, env.orthographic
    surf_arrays = faces, positions, normals, face_normals
    face_side, face_light, corner_point, front_light, back_light = lighting
    color, depth, normal = frame
    blob, lights, ambient, local_records, rec, tex_rec, run, cols, fids, stack = work
    width = face_id.shape[1]
    run_m = -1
    count = 0
    for j in range(width + 1):
        f = face_id[i, j] if j < width else -1
        m = face_material[f] if f >= 0 else -1
        if count > 0 and (m != run_m or j == width or count == RUN_SAMPLES):
            back = 0.0
            if two_sided[run_m]:
                back = 1.0 if transmits(int(records[run_m, R.MODEL])) else -1.0
            gather_run(i, cols, fids, count, bary, surf_arrays, camera, run)
            light_run(rec, blob, lights, ambient, env, back, run, count, stack)
            glow = (emission[run_m, 0], emission[run_m, 1], emission[run_m, 2])
            store_run(i, cols, count, run, glow, color, depth, normal)
            count = 0
        if j == width:
            break
        if f < 0:
            for c in range(3):
                color[i, j, c] = background[c]
                normal[i, j, c] = 0.0
            depth[i, j] = np.inf
            continue
        if mode == PHONG and not is_textured(texture_info, m):
            if m != run_m:
                copy_record(rec, local_records, m)
                run_m = m
            cols[count], fids[count] = j, f
            count += 1
            continue
        textured = texture_info[m, 1] > 0
        b1, b2 = bary[i, j, 0], bary[i, j, 1]
        b0 = 1.0 - b1 - b2
        v0, v1, v2 = faces[f, 0], faces[f, 1], faces[f, 2]  # for the texture coordinates
        (px, py, pz), raw_normal = surface_at(faces, positions, normals, f, b1, b2)
        depth[i, j] = view_depth((px, py, pz), camera)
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
            elif not transmits(int(records[m, R.MODEL])):
                sign = -1.0
        # the interpolated normal, on the viewer's side like the geometric one
        nx, ny, nz = _unit(*raw_normal)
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
        else:  # PHONG, textured
            u = b0 * uvs[v0, 0] + b1 * uvs[v1, 0] + b2 * uvs[v2, 0]
            v = b0 * uvs[v0, 1] + b1 * uvs[v1, 1] + b2 * uvs[v2, 1]
            _textured_record(tex_rec, m, u, v, local_records, texture_info, texels)
            # the normal texture bends the front side's normal
            fx, fy, fz = mapped_normal(
                (sign * nx, sign * ny, sign * nz), texture_info, texels, m, f, faces, positions, uvs, u, v
            )
            nx, ny, nz = sign * fx, sign * fy, sign * fz
            p, n, g = (px, py, pz), (nx, ny, nz), (gx, gy, gz)
            r, g, b = reflected_radiance(tex_rec, blob, lights, ambient, env, p, n, g, (vx, vy, vz), stack)
        if front or two_sided[m]:
            r += emission[m, 0]
            g += emission[m, 1]
            b += emission[m, 2]
        color[i, j, 0], color[i, j, 1], color[i, j, 2] = r, g, b
        normal[i, j, 0], normal[i, j, 1], normal[i, j, 2] = nx, ny, nz
