"""Warps from uniform numbers in [0, 1)^2 to directions in the local frame (normal +z)."""

from __future__ import annotations

import math

import numba as nb

from .frame import orthonormal_basis, to_world
from .jit import JIT

INV_PI = 1.0 / math.pi
HALF_PI = 0.5 * math.pi
# 1 / k! for the Taylor series of sin (odd k) and cos (even k) on [0, pi/4]; the first omitted terms,
# (pi/4)^17 / 17! and (pi/4)^18 / 18!, are below 5e-17
_SIN_TERMS = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(8))
_COS_TERMS = tuple((-1.0) ** k / math.factorial(2 * k) for k in range(9))


# compiled without fast-math flags, which stay on its instructions when it is inlined: every caller then
# rounds the same way (reassociated or fused differently per caller, a 1-ulp change of the azimuth
# would move the pdf of a sharp lobe between the batch and the scalar kernels)
@nb.njit(**{**JIT, "fastmath": False})
def unit_circle(u):
    """(cos 2 pi u, sin 2 pi u) for u in [0, 1): the azimuth of every warp here.

    Branch-free arithmetic, cheaper than a call to libm's sincos, on every sample of the tracers: the
    quarter turn of u is found exactly (4 u - floor(4 u)), the angle folded into [0, pi/4], and the
    Taylor series of sin and cos evaluated there in Estrin's scheme (short dependency chains); within
    3e-16 of the exact values (tested).
    """
    x = 4.0 * u
    quarter = math.floor(x)
    r = x - quarter
    upper = r > 0.5
    a = HALF_PI * (1.0 - r if upper else r)
    y = a * a
    y2 = y * y
    y4 = y2 * y2
    S, C = _SIN_TERMS, _COS_TERMS
    s = (S[0] + S[1] * y) + y2 * (S[2] + S[3] * y) + y4 * ((S[4] + S[5] * y) + y2 * (S[6] + S[7] * y))
    s *= a
    c = (C[0] + C[1] * y) + y2 * (C[2] + C[3] * y) + y4 * ((C[4] + C[5] * y) + y2 * (C[6] + C[7] * y))
    c += y4 * y4 * C[8]
    sin_fold = c if upper else s
    cos_fold = s if upper else c
    q = int(quarter)
    odd = (q & 1) != 0  # a quarter turn swaps the two, then signs follow the quadrant
    cos_v = sin_fold if odd else cos_fold
    sin_v = cos_fold if odd else sin_fold
    cos_v = -cos_v if q == 1 or q == 2 else cos_v
    sin_v = -sin_v if q >= 2 else sin_v
    return cos_v, sin_v


@nb.njit(**JIT)
def cosine_hemisphere(u1, u2):
    """Cosine-weighted direction on the upper hemisphere; pdf = z / pi."""
    r = math.sqrt(u1)
    c, s = unit_circle(u2)
    return (r * c, r * s, math.sqrt(max(0.0, 1.0 - u1)))


@nb.njit(**JIT)
def cosine_power_around(axis, exponent, u1, u2):
    """Direction with density (e + 1) / (2 pi) cos^e(angle to ``axis``) over the sphere (Phong lobe)."""
    cos_a = u1 ** (1.0 / (exponent + 1.0))
    sin_a = math.sqrt(max(0.0, 1.0 - cos_a * cos_a))
    c, s = unit_circle(u2)
    t, b = orthonormal_basis(axis[0], axis[1], axis[2])
    return to_world(t, b, axis, (sin_a * c, sin_a * s, cos_a))


@nb.njit(**JIT)
def cosine_power_pdf(cos_a, exponent):
    """Density of :func:`cosine_power_around` at an angle of cosine cos_a from its axis."""
    if cos_a <= 0.0:
        return 0.0
    return (exponent + 1.0) * 0.5 * INV_PI * cos_a**exponent


@nb.njit(**JIT)
def luminance(r, g, b):
    """Rec. 709 luminance of linear RGB."""
    return 0.2126 * r + 0.7152 * g + 0.0722 * b
