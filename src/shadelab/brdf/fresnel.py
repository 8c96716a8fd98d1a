"""Fresnel reflectance: the fraction of light an optically flat interface reflects.

Scalar compiled functions, one channel at a time; ``cos_i`` is the cosine between the incident direction
and the (micro)facet normal. :func:`fresnel_rgb` evaluates the Fresnel term stored in a BRDF record.
"""

from __future__ import annotations

import math

import numba as nb

from . import record as R
from .jit import JIT
from .specialize import branches_on_ids


@nb.njit(**JIT)
def schlick(f0, cos_i):
    """Schlick's approximation F0 + (1 - F0) (1 - cos)^5 (cos clamped to [0, 1])."""
    c = min(max(cos_i, 0.0), 1.0)
    m = 1.0 - c
    m2 = m * m
    return f0 + (1.0 - f0) * (m2 * m2 * m)


@nb.njit(**JIT)
def dielectric(cos_i, eta):
    """Exact unpolarised Fresnel reflectance of a dielectric interface.

    cos_i : cosine of the incident angle, signed: > 0 arriving from the outside (index 1), < 0 from
        inside the medium of relative index ``eta`` = n_inside / n_outside.
    Returns 1 under total internal reflection.
    """
    if cos_i < 0.0:
        eta = 1.0 / eta
        cos_i = -cos_i
    cos_i = min(cos_i, 1.0)
    sin2_t = (1.0 - cos_i * cos_i) / (eta * eta)
    if sin2_t >= 1.0:
        return 1.0
    cos_t = math.sqrt(1.0 - sin2_t)
    r_s = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    r_p = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    return 0.5 * (r_s * r_s + r_p * r_p)


@nb.njit(**JIT)
def conductor(cos_i, eta, k):
    """Exact unpolarised Fresnel reflectance of a conductor of complex index eta + i k (cos_i in [0, 1]),
    in [0, 1]: the rounding that leaves eta = 1, k = 0 a hair below 0 is clamped off."""
    c = min(max(cos_i, 0.0), 1.0)
    cos2 = c * c
    sin2 = 1.0 - cos2
    eta2 = eta * eta
    k2 = k * k
    t0 = eta2 - k2 - sin2
    a2_plus_b2 = math.sqrt(max(t0 * t0 + 4.0 * eta2 * k2, 0.0))
    t1 = a2_plus_b2 + cos2
    a = math.sqrt(max(0.5 * (a2_plus_b2 + t0), 0.0))
    t2 = 2.0 * c * a
    t3 = cos2 * a2_plus_b2 + sin2 * sin2
    t4 = t2 * sin2
    # R_s = (t1 - t2) / (t1 + t2), R_p = R_s (t3 - t4) / (t3 + t4), and (R_s + R_p) / 2 in one division:
    return max((t1 - t2) * t3 / max((t1 + t2) * (t3 + t4), 1e-300), 0.0)


@branches_on_ids
@nb.njit(**JIT)
def fresnel_term(kind, rec, cos_i):
    """Fresnel term ``kind`` (a FRESNEL_* id) with the record's parameters, RGB, at incident cosine cos_i."""
    if kind == R.FRESNEL_SCHLICK:
        a = R.FRESNEL_A
        return schlick(rec[a], cos_i), schlick(rec[a + 1], cos_i), schlick(rec[a + 2], cos_i)
    if kind == R.FRESNEL_DIELECTRIC:
        f = dielectric(cos_i, rec[R.ETA])
        return f, f, f
    if kind == R.FRESNEL_CONDUCTOR:
        a = R.FRESNEL_A
        k = R.FRESNEL_K
        return (
            conductor(cos_i, rec[a], rec[k]),
            conductor(cos_i, rec[a + 1], rec[k + 1]),
            conductor(cos_i, rec[a + 2], rec[k + 2]),
        )
    return 1.0, 1.0, 1.0


@nb.njit(**JIT)
def fresnel_rgb(rec, cos_i):
    """The Fresnel term a record describes (FRESNEL_TYPE), RGB, at incident cosine cos_i."""
    return fresnel_term(int(rec[R.FRESNEL_TYPE]), rec, cos_i)
