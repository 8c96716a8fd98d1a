"""Delta lobes: the ideal mirror and smooth glass (reflection + refraction, Snell and Fresnel).

The lecture's mirror f = delta(theta_i - theta_o) delta(phi_i - phi_o - pi) / cos(theta_i) is not a
function, so ``eval`` and ``pdf`` are 0 and only sampling carries light: the sampled weight is F.
"""

from __future__ import annotations

import math

import numba as nb

from . import record as R
from .fresnel import dielectric, fresnel_rgb
from .jit import JIT


@nb.njit(**JIT)
def mirror_sample(rec, wo):
    """(wi, weight) of the ideal mirror: wi = reflection of wo about +z, weight = F(cos theta_o)."""
    wi = (-wo[0], -wo[1], wo[2])
    if wo[2] <= 0.0:
        return wi, (0.0, 0.0, 0.0)
    return wi, fresnel_rgb(rec, wo[2])


@nb.njit(**JIT)
def refract_z(wo, eta):
    """Refraction of wo through the interface z = 0 of relative index eta (inside / outside).

    wo may lie on either side (wo.z < 0: inside). Returns (wi, eta_ratio, ok): the transmitted
    direction on the other side, the ratio n(wo side) / n(wi side), and False under total internal
    reflection.
    """
    if wo[2] >= 0.0:
        ratio = 1.0 / eta  # n_outside / n_inside
        sign = 1.0
    else:
        ratio = eta
        sign = -1.0
    cos_o = abs(wo[2])
    sin2_t = ratio * ratio * max(0.0, 1.0 - cos_o * cos_o)
    if sin2_t >= 1.0:
        return (0.0, 0.0, 1.0), ratio, False
    cos_t = math.sqrt(1.0 - sin2_t)
    return (-ratio * wo[0], -ratio * wo[1], -sign * cos_t), ratio, True


@nb.njit(**JIT)
def glass_sample(rec, wo, u1):
    """(wi, weight) of smooth glass: reflect with probability F, else refract.

    The refracted weight carries the radiance scaling (n_wo / n_wi)^2 of a camera path.
    """
    eta = rec[R.ETA]
    f = dielectric(wo[2], eta)
    if u1 < f:
        return (-wo[0], -wo[1], wo[2]), (1.0, 1.0, 1.0)
    wi, ratio, ok = refract_z(wo, eta)
    if not ok:
        return (-wo[0], -wo[1], wo[2]), (1.0, 1.0, 1.0)
    s = ratio * ratio
    return wi, (s, s, s)
