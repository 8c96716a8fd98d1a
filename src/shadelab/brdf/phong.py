"""Phong and Blinn-Phong: Lambert plus an empirical cosine-power highlight.

Classic (the lecture): L = Li (kd (s.n) + ks (r.v)^ke), i.e. f = kd + ks (r.v)^ke / (s.n): neither
reciprocal (the 1/(s.n) factor) nor energy conserving. Normalized (modified Phong, Lafortune and Willems
1994): f = kd / pi + ks (ke + 2) / (2 pi) (r.v)^ke, reciprocal and energy conserving for kd + ks <= 1.
Blinn-Phong replaces (r.v) by (n.h). Its normalised form is often quoted with (ke + 8) / (8 pi)
(Real-Time Rendering), an approximation that reflects up to 7.5 % more than it receives (ke = 10,
measured); shadelab uses the exact factor (ke + 2)(ke + 4) / (8 pi (2^(-ke/2) + ke)), which makes the
albedo at normal incidence exactly ks and tends to (ke + 8) / (8 pi) for large ke.

Sampling (for :func:`shadelab.brdf.kernels.brdf_sample`): the highlight lobe with probability
SPEC_WEIGHT, else the cosine-weighted diffuse lobe. Phong's lobe is a cosine power about the mirror
direction of wo; Blinn-Phong's samples the half vector with density (ke + 1) / (2 pi) (n.h)^ke and
reflects wo about it. The sampling functions are inlined into the dispatch of
:mod:`shadelab.brdf.kernels`, which compiles them as code written there.
"""

from __future__ import annotations

import math

import numba as nb

from . import record as R
from . import specialize
from .jit import JIT
from .microfacet import MIN_COS as MIN_HALF_COS
from .microfacet import half_vector, reflect
from .sampling import cosine_power_around, cosine_power_pdf, unit_circle

INV_PI = 1.0 / math.pi
MIN_COS = 1e-9
MAX_SQUARING_EXPONENT = 1024
SQUARING_STEPS = 11  # bits of MAX_SQUARING_EXPONENT
FIXED_WHOLE_EXPONENT = specialize.constant("FIXED_WHOLE_EXPONENT")
"""GENERIC (-1: test the exponent) as compiled from this source; 1 in the variants compiled for a record
whose exponent cosine_power squares (a whole number up to MAX_SQUARING_EXPONENT), 0 for the others
(see :func:`shadelab.brdf.batch.fixed_ids` and :mod:`shadelab.brdf.specialize`)."""


@nb.njit(**JIT)
def cosine_power(c, e):
    """c^e for c in (0, 1]. A whole exponent up to MAX_SQUARING_EXPONENT (the usual Phong exponents) is
    done by repeated squaring, cheaper than pow, with a relative error below e 2^-52 (2e-13 at
    e = 1000); any other exponent by pow.

    The squaring takes SQUARING_STEPS steps whatever the exponent and has no branch (a step past the
    exponent's highest bit multiplies by 1; the base then stays 1, so that no square underflows into
    the slow subnormal numbers); the products are those of the usual loop, in its order. In a variant
    compiled with FIXED_WHOLE_EXPONENT = 1 (see :func:`shadelab.brdf.batch.fixed_ids`) the pow branch
    is gone too, and a loop of evaluations vectorises.
    """
    n = int(e)
    if FIXED_WHOLE_EXPONENT != 1 and (n != e or n < 0 or n > MAX_SQUARING_EXPONENT):
        return c**e
    result = 1.0
    for _ in range(SQUARING_STEPS):
        result *= c if n & 1 else 1.0
        n >>= 1
        c = c * c if n > 0 else 1.0
    return result


@nb.njit(**JIT)
def phong_highlight(rec, wi, wo):
    """The cosine power: (r.v)^ke with r the mirror direction of wi (Phong) or (n.h)^ke (Blinn-Phong)."""
    e = rec[R.EXPONENT]
    if int(rec[R.MODEL]) == R.PHONG:
        c = -wi[0] * wo[0] - wi[1] * wo[1] + wi[2] * wo[2]
    else:
        c = half_vector(wi, wo)[2]
    return cosine_power(c, e) if c > 0.0 else 0.0


@nb.njit(**JIT)
def blinn_phong_normalization(e):
    """(e + 2)(e + 4) / (8 pi (2^(-e/2) + e)): makes ks (n.h)^e reflect exactly ks at normal incidence."""
    return (e + 2.0) * (e + 4.0) * 0.125 * INV_PI / (2.0 ** (-0.5 * e) + e)


@nb.njit(**JIT)
def phong_eval(rec, wi, wo):
    """f_r of (Blinn-)Phong, classic or normalized (rec[NORMALIZED])."""
    if wi[2] <= 0.0 or wo[2] <= 0.0:
        return 0.0, 0.0, 0.0
    e = rec[R.EXPONENT]
    h = phong_highlight(rec, wi, wo)
    a, b = R.COLOR_A, R.COLOR_B
    if rec[R.NORMALIZED] != 0.0:
        if int(rec[R.MODEL]) == R.PHONG:
            s = h * (e + 2.0) * 0.5 * INV_PI
        else:
            s = h * blinn_phong_normalization(e)
        return (
            rec[a] * INV_PI + rec[b] * s,
            rec[a + 1] * INV_PI + rec[b + 1] * s,
            rec[a + 2] * INV_PI + rec[b + 2] * s,
        )
    s = h / max(wi[2], MIN_COS)
    return rec[a] + rec[b] * s, rec[a + 1] + rec[b + 1] * s, rec[a + 2] + rec[b + 2] * s


@nb.njit(inline="always", **JIT)
def phong_lobe_probability(rec):
    """Probability that a sample takes the highlight lobe (the diffuse lobe otherwise)."""
    return rec[R.SPEC_WEIGHT]


@nb.njit(inline="always", **JIT)
def phong_lobe_pdf(rec, wo, wi):
    """Solid-angle density (1/sr) with which :func:`phong_lobe_sample` returns wi for wo (local frame)."""
    return cosine_power_pdf(-wo[0] * wi[0] - wo[1] * wi[1] + wo[2] * wi[2], rec[R.EXPONENT])


@nb.njit(inline="always", **JIT)
def phong_lobe_sample(rec, wo, u1, u2):
    """A direction wi (local frame, unit) from Phong's highlight lobe, a cosine power about the mirror
    direction of wo, with uniform numbers u1, u2."""
    return cosine_power_around((-wo[0], -wo[1], wo[2]), rec[R.EXPONENT], u1, u2)


@nb.njit(inline="always", **JIT)
def blinn_phong_lobe_pdf(rec, wo, wi):
    """Solid-angle density (1/sr) with which :func:`blinn_phong_lobe_sample` returns wi for wo."""
    h = half_vector(wi, wo)
    c = wo[0] * h[0] + wo[1] * h[1] + wo[2] * h[2]
    if c <= 0.0:
        return 0.0
    return cosine_power_pdf(h[2], rec[R.EXPONENT]) / (4.0 * max(c, MIN_HALF_COS))  # finite for subnormal wo.h


@nb.njit(inline="always", **JIT)
def blinn_phong_lobe_sample(rec, wo, u1, u2):
    """A direction wi (local frame, unit) from Blinn-Phong's highlight lobe: wo reflected about a half
    vector of density (ke + 1) / (2 pi) (n.h)^ke, with uniform numbers u1, u2."""
    e = rec[R.EXPONENT]
    cos_t = u1 ** (1.0 / (e + 1.0))
    sin_t = math.sqrt(max(0.0, 1.0 - cos_t * cos_t))
    c, s = unit_circle(u2)
    return reflect(wo, (sin_t * c, sin_t * s, cos_t))
