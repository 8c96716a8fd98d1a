"""Texture lookups shared by the rasterizer and the tracers: one bilinear fetch, and a material's record
with its textures applied at a point.

A material's textures lie in one atlas, ``texels`` (T, 3) float32, each texture row-major with row 0 =
top of the image (v = 1); ``texture_info`` (M, TEXTURE_INFO_SIZE) int64 holds per material and texture
kind (offset into texels, width, height), offset -1 where the material has no such texture:

- BASE_COLOR (linear RGB, decoded from sRGB): multiplies the base colour (albedo / kd / base_color);
  for ``metallic-roughness`` also the metal's F0, mix(0.16 reflectance^2, base colour, metallic);
- METALLIC_ROUGHNESS (linear, as stored; glTF's channels): blue multiplies metallic, green roughness;
- NORMAL (tangent-space unit-less vectors, decoded when packed: x, y = (2 c - 1) normal_scale, z =
  2 c - 1): the shading normal becomes x T + y B + z n, normalised, with T and B the face's directions
  of growing u and v (from its positions and texture coordinates) made orthonormal to n.

A record's tables (directional albedo, the coat's energy) stay those of the material's own factors.
Flat and Gouraud shading light faces and vertices with those factors and scale the light by the base
colour's texel; Phong shading and the tracers apply every texture at every point.
"""

from __future__ import annotations

import math

import numba as nb

from ..brdf import record as R
from ..brdf.jit import JIT

BASE_COLOR = 0  # columns 0..2 of texture_info
METALLIC_ROUGHNESS = 3  # columns 3..5
NORMAL = 6  # columns 6..8
TEXTURE_INFO_SIZE = 9


@nb.njit(**JIT, inline="always")
def sample_texture(texels, offset, width, height, u, v):
    """Linear RGB of the texture at (u, v), bilinear, wrapping (repeat).

    texels : (T, 3) float32 linear RGB, each texture row-major with row 0 = top of the image (v = 1);
    this texture starts at row ``offset`` and has ``width`` x ``height`` texels. u grows to the right,
    v upward.
    """
    x = (u - math.floor(u)) * width - 0.5
    y = (1.0 - (v - math.floor(v))) * height - 0.5
    x0f, y0f = math.floor(x), math.floor(y)
    fx, fy = x - x0f, y - y0f
    x0, y0 = int(x0f) % width, int(y0f) % height
    x1, y1 = (x0 + 1) % width, (y0 + 1) % height
    k00, k01 = offset + y0 * width + x0, offset + y0 * width + x1
    k10, k11 = offset + y1 * width + x0, offset + y1 * width + x1
    w00, w01, w10, w11 = (1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy
    r = w00 * texels[k00, 0] + w01 * texels[k01, 0] + w10 * texels[k10, 0] + w11 * texels[k11, 0]
    g = w00 * texels[k00, 1] + w01 * texels[k01, 1] + w10 * texels[k10, 1] + w11 * texels[k11, 1]
    b = w00 * texels[k00, 2] + w01 * texels[k01, 2] + w10 * texels[k10, 2] + w11 * texels[k11, 2]
    return r, g, b


@nb.njit(**JIT, inline="always")
def is_textured(texture_info, m):
    """Whether material m has any texture."""
    return (
        texture_info[m, BASE_COLOR] >= 0
        or texture_info[m, METALLIC_ROUGHNESS] >= 0
        or texture_info[m, NORMAL] >= 0
    )


@nb.njit(**JIT, inline="always")
def mapped_normal(n, texture_info, texels, m, f, faces, positions, uvs, u, v):
    """The unit shading normal n (3-tuple, world) of face f of material m bent by its normal texture
    at texture coordinates (u, v) (see the module docstring); n itself where the material has none or
    the face's texture coordinates are degenerate. faces (F, 3), positions (V, 3), uvs (V, 2)."""
    offset = texture_info[m, NORMAL]
    if offset < 0:
        return n
    i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
    P = positions
    e1x, e1y, e1z = P[i1, 0] - P[i0, 0], P[i1, 1] - P[i0, 1], P[i1, 2] - P[i0, 2]
    e2x, e2y, e2z = P[i2, 0] - P[i0, 0], P[i2, 1] - P[i0, 1], P[i2, 2] - P[i0, 2]
    du1, dv1 = uvs[i1, 0] - uvs[i0, 0], uvs[i1, 1] - uvs[i0, 1]
    du2, dv2 = uvs[i2, 0] - uvs[i0, 0], uvs[i2, 1] - uvs[i0, 1]
    det = du1 * dv2 - du2 * dv1
    if det == 0.0:
        return n
    nx, ny, nz = n[0], n[1], n[2]
    tx, ty, tz = e1x * dv2 - e2x * dv1, e1y * dv2 - e2y * dv1, e1z * dv2 - e2z * dv1  # det dp/du
    bx, by, bz = e2x * du1 - e1x * du2, e2y * du1 - e1y * du2, e2z * du1 - e1z * du2  # det dp/dv
    if det < 0.0:
        tx, ty, tz, bx, by, bz = -tx, -ty, -tz, -bx, -by, -bz
    tn = tx * nx + ty * ny + tz * nz
    tx, ty, tz = tx - tn * nx, ty - tn * ny, tz - tn * nz
    lt = math.sqrt(tx * tx + ty * ty + tz * tz)
    if not lt > 0.0:
        return n
    tx, ty, tz = tx / lt, ty / lt, tz / lt
    cx, cy, cz = ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx  # n x t
    if cx * bx + cy * by + cz * bz < 0.0:
        cx, cy, cz = -cx, -cy, -cz
    w, h = texture_info[m, NORMAL + 1], texture_info[m, NORMAL + 2]
    x, y, z = sample_texture(texels, offset, w, h, u, v)
    wx, wy, wz = x * tx + y * cx + z * nx, x * ty + y * cy + z * ny, x * tz + y * cz + z * nz
    lw = math.sqrt(wx * wx + wy * wy + wz * wz)
    if not lw > 0.0:
        return n
    return (wx / lw, wy / lw, wz / lw)


@nb.njit(**JIT, inline="always")
def textured_record(dst, records, m, u, v, texture_info, texels):
    """dst (RECORD_SIZE,) <- the record of material m (row m of records (M, RECORD_SIZE)) with its
    textures applied at texture coordinates (u, v) (see the module docstring). Copied element by
    element: a slice assignment between views of one array allocates a temporary."""
    for q in range(dst.shape[0]):
        dst[q] = records[m, q]
    offset = texture_info[m, BASE_COLOR]
    if offset >= 0:
        w, h = texture_info[m, BASE_COLOR + 1], texture_info[m, BASE_COLOR + 2]
        tr, tg, tb = sample_texture(texels, offset, w, h, u, v)
        dst[R.COLOR_A] *= tr
        dst[R.COLOR_A + 1] *= tg
        dst[R.COLOR_A + 2] *= tb
    if int(dst[R.MODEL]) != R.METALLIC_ROUGHNESS:
        return
    offset = texture_info[m, METALLIC_ROUGHNESS]
    if offset >= 0:
        w, h = texture_info[m, METALLIC_ROUGHNESS + 1], texture_info[m, METALLIC_ROUGHNESS + 2]
        _, tg, tb = sample_texture(texels, offset, w, h, u, v)
        dst[R.METALLIC] *= min(max(tb, 0.0), 1.0)
        # ALPHA = roughness^2 (at least ALPHA_MIN): roughness times the texel's green, squared
        g = min(max(tg, 0.0), 1.0)
        alpha = max(dst[R.ALPHA_U] * g * g, R.ALPHA_MIN)
        dst[R.ALPHA_U] = alpha
        dst[R.ALPHA_V] = alpha
    metallic, f0 = dst[R.METALLIC], dst[R.F0_DIELECTRIC]
    for k in range(3):
        dst[R.FRESNEL_A + k] = (1.0 - metallic) * f0 + metallic * dst[R.COLOR_A + k]
