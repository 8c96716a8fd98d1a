"""Texture lookup: bilinear filtering of a base-colour texture, repeating outside [0, 1]."""

from __future__ import annotations

import math

import numba as nb

from ..brdf.jit import JIT


@nb.njit(**JIT)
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
    r, g, b = 0.0, 0.0, 0.0
    for yy, wy in ((y0, 1.0 - fy), (y1, fy)):
        for xx, wx in ((x0, 1.0 - fx), (x1, fx)):
            k = offset + yy * width + xx
            w = wx * wy
            r += w * texels[k, 0]
            g += w * texels[k, 1]
            b += w * texels[k, 2]
    return r, g, b
