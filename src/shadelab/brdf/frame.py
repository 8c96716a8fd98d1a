"""The local shading frame: normal = +z, tangent = +x, bitangent = +y.

Every BRDF works on directions expressed in this frame. Renderers build the frame from a world-space
normal (and optionally a tangent) with :func:`orthonormal_basis` and convert with :func:`to_local`
and :func:`to_world`. Directions are 3-tuples of float64.
"""

from __future__ import annotations

import math

import numba as nb

from .jit import JIT


@nb.njit(**JIT)
def orthonormal_basis(nx, ny, nz):
    """Tangent and bitangent (t, b), unit 3-tuples, completing unit normal n to a right-handed frame.

    Branchless construction of Duff et al. 2017 ("Building an Orthonormal Basis, Revisited").
    """
    sign = math.copysign(1.0, nz)
    a = -1.0 / (sign + nz)
    bb = nx * ny * a
    t = (1.0 + sign * nx * nx * a, sign * bb, -sign * nx)
    b = (bb, sign + ny * ny * a, -ny)
    return t, b


@nb.njit(**JIT)
def to_local(t, b, n, v):
    """World direction v -> local frame (t, b, n)."""
    return (
        v[0] * t[0] + v[1] * t[1] + v[2] * t[2],
        v[0] * b[0] + v[1] * b[1] + v[2] * b[2],
        v[0] * n[0] + v[1] * n[1] + v[2] * n[2],
    )


@nb.njit(**JIT)
def to_world(t, b, n, v):
    """Local direction v -> world: v.x t + v.y b + v.z n."""
    return (
        v[0] * t[0] + v[1] * b[0] + v[2] * n[0],
        v[0] * t[1] + v[1] * b[1] + v[2] * n[1],
        v[0] * t[2] + v[1] * b[2] + v[2] * n[2],
    )


@nb.njit(**JIT)
def normalize(v):
    """Unit vector along v (v unchanged if it is zero)."""
    n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    if n2 <= 0.0:
        return v
    inv = 1.0 / math.sqrt(n2)
    return (v[0] * inv, v[1] * inv, v[2] * inv)
