"""Warps from uniform numbers in [0, 1)^2 to directions in the local frame (normal +z)."""

from __future__ import annotations

import math

import numba as nb

from .frame import orthonormal_basis, to_world
from .jit import JIT

INV_PI = 1.0 / math.pi


@nb.njit(**JIT)
def cosine_hemisphere(u1, u2):
    """Cosine-weighted direction on the upper hemisphere; pdf = z / pi."""
    r = math.sqrt(u1)
    phi = 2.0 * math.pi * u2
    return (r * math.cos(phi), r * math.sin(phi), math.sqrt(max(0.0, 1.0 - u1)))


@nb.njit(**JIT)
def cosine_power_around(axis, exponent, u1, u2):
    """Direction with density (e + 1) / (2 pi) cos^e(angle to ``axis``) over the sphere (Phong lobe)."""
    cos_a = u1 ** (1.0 / (exponent + 1.0))
    sin_a = math.sqrt(max(0.0, 1.0 - cos_a * cos_a))
    phi = 2.0 * math.pi * u2
    t, b = orthonormal_basis(axis[0], axis[1], axis[2])
    return to_world(t, b, axis, (sin_a * math.cos(phi), sin_a * math.sin(phi), cos_a))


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
