"""Shading: the local illumination model, evaluated where the shading mode says.

One lighting function (:func:`local_illumination`) serves all three modes,

    L = ka La + sum_j f_r(wi_j, wo) E_j cos(theta_j) (+ Le from the front of emissive faces),

with f_r and ka from the compiled BRDF kernels and E_j, wi_j from the lights. The modes differ only in
where it is evaluated:

* FLAT: once per face, at its centroid, with the geometric normal;
* GOURAUD: at the face's three vertices with their vertex normals; the colours are blended with the
  perspective-correct barycentrics (evaluated for the visible faces only, which equals shading every
  vertex once per face corner);
* PHONG: normal and position interpolated, the normal renormalised, lighting at every sample.

Facing: a face whose geometric normal points away from the viewer is a back face. Two-sided materials
flip the normals to face the viewer (smooth glass keeps them); one-sided materials are black from behind.
"""

from __future__ import annotations

import math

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


@nb.njit(inline="always", **JIT)  # inlined into the shading loops (measurably faster)
def local_illumination(
    rec,
    blob,
    lights,
    ambient,
    bvh_bounds,
    bvh_links,
    bvh_triangles,
    shadows,
    offset,
    px,
    py,
    pz,
    nx,
    ny,
    nz,
    gx,
    gy,
    gz,
    vx,
    vy,
    vz,
):
    """Reflected radiance (r, g, b), W/(sr m^2), at point p (world, metres) toward the viewer.

    n : unit shading normal; g : unit geometric normal (both on the viewer's side); v : unit direction
    toward the viewer. rec, blob : the BRDF record and blob; lights : (N, LIGHT_RECORD_SIZE);
    ambient : (3,) La. With ``shadows`` a ray toward each light, started ``offset`` metres off the
    surface, must reach it unblocked.
    """
    t, b = orthonormal_basis(nx, ny, nz)
    n = (nx, ny, nz)
    wo = to_local(t, b, n, (vx, vy, vz))
    ka_r, ka_g, ka_b = brdf_ambient(rec, blob, wo[2])
    r, g, bl = ka_r * ambient[0], ka_g * ambient[1], ka_b * ambient[2]
    for j in range(lights.shape[0]):
        wx, wy, wz, er, eg, eb, dist = light_incidence(lights[j], px, py, pz)
        cos_i = nx * wx + ny * wy + nz * wz
        if cos_i <= 0.0 or er + eg + eb <= 0.0:
            continue
        if shadows:
            side = offset if gx * wx + gy * wy + gz * wz >= 0.0 else -offset
            ox, oy, oz = px + side * gx, py + side * gy, pz + side * gz
            if occluded(bvh_bounds, bvh_links, bvh_triangles, ox, oy, oz, wx, wy, wz, dist - offset):
                continue
        fr, fg, fb = brdf_eval(rec, blob, to_local(t, b, n, (wx, wy, wz)), wo)
        r += fr * er * cos_i
        g += fg * eg * cos_i
        bl += fb * eb * cos_i
    return r, g, bl


@nb.njit(**JIT)
def textured_illumination(
    rec,
    rec0,
    textured,
    tr,
    tg,
    tb,
    blob,
    lights,
    ambient,
    bvh_bounds,
    bvh_links,
    bvh_triangles,
    shadows,
    offset,
    px,
    py,
    pz,
    nx,
    ny,
    nz,
    gx,
    gy,
    gz,
    vx,
    vy,
    vz,
):
    """local_illumination with the base colour scaled by the texel (tr, tg, tb) of the current sample.

    The reflected radiance is affine in each channel of the base colour, L(t c) = L(0) + t (L(c) - L(0)),
    so lighting evaluated at a vertex or centroid can still be modulated by the texture at every sample.
    rec0 : rec with COLOR_A..COLOR_A+2 set to 0 (read only when ``textured``).
    """
    r, g, b = local_illumination(
        rec,
        blob,
        lights,
        ambient,
        bvh_bounds,
        bvh_links,
        bvh_triangles,
        shadows,
        offset,
        px,
        py,
        pz,
        nx,
        ny,
        nz,
        gx,
        gy,
        gz,
        vx,
        vy,
        vz,
    )
    if not textured:
        return r, g, b
    r0, g0, b0 = local_illumination(
        rec0,
        blob,
        lights,
        ambient,
        bvh_bounds,
        bvh_links,
        bvh_triangles,
        shadows,
        offset,
        px,
        py,
        pz,
        nx,
        ny,
        nz,
        gx,
        gy,
        gz,
        vx,
        vy,
        vz,
    )
    return r0 + tr * (r - r0), g0 + tg * (g - g0), b0 + tb * (b - b0)


@nb.njit(**JIT)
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


@nb.njit(**PARALLEL_JIT)
def shade_samples(
    mode,
    face_id,
    bary,
    positions,
    normals,
    uvs,
    faces,
    face_material,
    face_normals,
    records,
    blob,
    emission,
    two_sided,
    texture_info,
    texels,
    lights,
    ambient,
    bvh_bounds,
    bvh_links,
    bvh_triangles,
    shadows,
    offset,
    camera,
    orthographic,
    background,
    color,
    depth,
    normal,
):
    """Shade every sample of the visibility buffer.

    face_id (Hs, Ws), bary (Hs, Ws, 2): the :class:`~shadelab.raster.types.Fragments`; mesh arrays as in
    :class:`~shadelab.scene.geometry.MergedGeometry` (texture_info = its texture_table);
    camera (6,): position and unit view axis.
    Writes color (Hs, Ws, 3) radiance, depth (Hs, Ws) view-axis distance in metres, normal (Hs, Ws, 3).
    """
    n_rows = face_id.shape[0]
    for group in nb.prange(ROW_GROUPS):  # interleaved rows: every thread gets a share of the busy ones
        # per-thread copies: views into thread-local arrays keep the threads off each other's refcounts
        scratch = np.empty(records.shape[1])
        local_records = records.copy()
        local_lights = lights.copy()
        last_m = 0
        plain = local_records[0]  # the record of material last_m, re-sliced only when the material changes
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
                if m != last_m:
                    plain = local_records[m]
                    last_m = m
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
                front = gx * vx + gy * vy + gz * vz > 0.0
                sign = 1.0
                if not front:
                    if not two_sided[m]:
                        for c in range(3):
                            color[i, j, c] = 0.0
                        nx, ny, nz = _unit(
                            b0 * normals[v0, 0] + b1 * normals[v1, 0] + b2 * normals[v2, 0],
                            b0 * normals[v0, 1] + b1 * normals[v1, 1] + b2 * normals[v2, 1],
                            b0 * normals[v0, 2] + b1 * normals[v1, 2] + b2 * normals[v2, 2],
                        )
                        normal[i, j, 0], normal[i, j, 1], normal[i, j, 2] = nx, ny, nz
                        continue
                    if records[m, R.MODEL] != R.DIELECTRIC:
                        sign = -1.0
                gx, gy, gz = sign * gx, sign * gy, sign * gz
                r, g, b = 0.0, 0.0, 0.0
                if mode == FLAT or mode == GOURAUD:
                    # lighting at the centroid or the corners; the texture still modulates every sample
                    tr, tg, tb = 1.0, 1.0, 1.0
                    if textured:
                        u = b0 * uvs[v0, 0] + b1 * uvs[v1, 0] + b2 * uvs[v2, 0]
                        v = b0 * uvs[v0, 1] + b1 * uvs[v1, 1] + b2 * uvs[v2, 1]
                        tr, tg, tb = sample_texture(
                            texels, texture_info[m, 0], texture_info[m, 1], texture_info[m, 2], u, v
                        )
                        scratch[:] = plain
                        scratch[R.COLOR_A] = 0.0
                        scratch[R.COLOR_A + 1] = 0.0
                        scratch[R.COLOR_A + 2] = 0.0
                    points = 1 if mode == FLAT else 3
                    for k in range(points):
                        if mode == FLAT:
                            wk = 1.0
                            qx = (positions[v0, 0] + positions[v1, 0] + positions[v2, 0]) / 3.0
                            qy = (positions[v0, 1] + positions[v1, 1] + positions[v2, 1]) / 3.0
                            qz = (positions[v0, 2] + positions[v1, 2] + positions[v2, 2]) / 3.0
                            qnx, qny, qnz = gx, gy, gz
                        else:
                            vk = faces[f, k]
                            wk = b0 if k == 0 else (b1 if k == 1 else b2)
                            qx, qy, qz = positions[vk, 0], positions[vk, 1], positions[vk, 2]
                            qnx, qny, qnz = (
                                sign * normals[vk, 0],
                                sign * normals[vk, 1],
                                sign * normals[vk, 2],
                            )
                        wx, wy, wz = view_direction(qx, qy, qz, camera, orthographic)
                        kr, kg, kb = textured_illumination(
                            plain,
                            scratch,
                            textured,
                            tr,
                            tg,
                            tb,
                            blob,
                            local_lights,
                            ambient,
                            bvh_bounds,
                            bvh_links,
                            bvh_triangles,
                            shadows,
                            offset,
                            qx,
                            qy,
                            qz,
                            qnx,
                            qny,
                            qnz,
                            gx,
                            gy,
                            gz,
                            wx,
                            wy,
                            wz,
                        )
                        r += wk * kr
                        g += wk * kg
                        b += wk * kb
                if mode == FLAT:
                    nx, ny, nz = gx, gy, gz
                elif mode == GOURAUD:
                    nx, ny, nz = _unit(
                        sign * (b0 * normals[v0, 0] + b1 * normals[v1, 0] + b2 * normals[v2, 0]),
                        sign * (b0 * normals[v0, 1] + b1 * normals[v1, 1] + b2 * normals[v2, 1]),
                        sign * (b0 * normals[v0, 2] + b1 * normals[v1, 2] + b2 * normals[v2, 2]),
                    )
                else:
                    nx, ny, nz = _unit(
                        sign * (b0 * normals[v0, 0] + b1 * normals[v1, 0] + b2 * normals[v2, 0]),
                        sign * (b0 * normals[v0, 1] + b1 * normals[v1, 1] + b2 * normals[v2, 1]),
                        sign * (b0 * normals[v0, 2] + b1 * normals[v1, 2] + b2 * normals[v2, 2]),
                    )
                    u = b0 * uvs[v0, 0] + b1 * uvs[v1, 0] + b2 * uvs[v2, 0]
                    v = b0 * uvs[v0, 1] + b1 * uvs[v1, 1] + b2 * uvs[v2, 1]
                    rec = plain
                    if textured:
                        _textured_record(scratch, m, u, v, local_records, texture_info, texels)
                        rec = scratch
                    r, g, b = local_illumination(
                        rec,
                        blob,
                        local_lights,
                        ambient,
                        bvh_bounds,
                        bvh_links,
                        bvh_triangles,
                        shadows,
                        offset,
                        px,
                        py,
                        pz,
                        nx,
                        ny,
                        nz,
                        gx,
                        gy,
                        gz,
                        vx,
                        vy,
                        vz,
                    )
                if front or two_sided[m]:
                    r += emission[m, 0]
                    g += emission[m, 1]
                    b += emission[m, 2]
                color[i, j, 0], color[i, j, 1], color[i, j, 2] = r, g, b
                normal[i, j, 0], normal[i, j, 1], normal[i, j, 2] = nx, ny, nz
