"""The compiled BRDF interface every consumer calls: ``brdf_eval``, ``brdf_pdf``, ``brdf_sample``,
``brdf_ambient``, ``brdf_albedo`` and ``transmits`` on a parameter record (see :mod:`shadelab.brdf.record`).

Directions are 3-tuples in the local shading frame (normal +z), both pointing away from the surface:
``wi`` toward the light, ``wo`` toward the viewer. Each model's math lives in its own module; this one
only dispatches on the record's model id and combines lobes for sampling (one-sample mixture: pick a
lobe with a probability that depends on wo only, then weight by the *total* f cos / pdf, so that
``sample``, ``pdf`` and ``eval`` always agree).
"""

from __future__ import annotations

import math

import numba as nb

from . import record as R
from .jit import JIT, UNCOUNTED_JIT
from .lambert import lambert_eval
from .merl import merl_eval
from .phong import (
    blinn_phong_lobe_pdf,
    blinn_phong_lobe_sample,
    phong_eval,
    phong_lobe_pdf,
    phong_lobe_probability,
    phong_lobe_sample,
)
from .rough import (
    metallic_roughness_eval,
    metallic_roughness_lobe_probability,
    microfacet_eval,
    microfacet_lobe_probability,
    plastic_eval,
    plastic_lobe_probability,
    rough_lobe_pdf,
    rough_lobe_sample,
)
from .sampling import cosine_hemisphere
from .specular import glass_sample, mirror_sample

INV_PI = 1.0 / math.pi
ZERO3 = (0.0, 0.0, 0.0)


@nb.njit(inline="always", **JIT)  # inlined into its callers: no call and reference counting per evaluation
def brdf_eval(rec, blob, wi, wo):
    """f_r(wi, wo), RGB in 1/sr, without the cosine factor; 0 below the horizon and for delta lobes."""
    model = int(rec[R.MODEL])
    if model == R.LAMBERT:
        return lambert_eval(rec, wi, wo)
    if model == R.MICROFACET:
        return microfacet_eval(rec, wi, wo)
    if model == R.PHONG or model == R.BLINN_PHONG:
        return phong_eval(rec, wi, wo)
    if model == R.PLASTIC:
        return plastic_eval(rec, wi, wo)
    if model == R.METALLIC_ROUGHNESS:
        return metallic_roughness_eval(rec, wi, wo)
    if model == R.MEASURED:
        return merl_eval(blob, int(rec[R.MEASURED_OFFSET]), wi, wo)
    return ZERO3


@nb.njit(**JIT)
def _lobe_probability(rec, mu_o):
    """Probability of sampling the model's specular (microfacet: single-scattering) lobe rather than its
    cosine-sampled one at view cosine mu_o: each model's own (its module's ``*_lobe_probability``)."""
    model = int(rec[R.MODEL])
    if model == R.PHONG or model == R.BLINN_PHONG:
        return phong_lobe_probability(rec)
    if model == R.MICROFACET:
        return microfacet_lobe_probability(rec, mu_o)
    if model == R.PLASTIC:
        return plastic_lobe_probability(rec, mu_o)
    if model == R.METALLIC_ROUGHNESS:
        return metallic_roughness_lobe_probability(rec, mu_o)
    return 0.0


@nb.njit(**JIT)
def _specular_lobe_pdf(rec, wo, wi):
    model = int(rec[R.MODEL])
    if model == R.PHONG:
        return phong_lobe_pdf(rec, wo, wi)
    if model == R.BLINN_PHONG:
        return blinn_phong_lobe_pdf(rec, wo, wi)
    return rough_lobe_pdf(rec, wo, wi)


@nb.njit(**JIT)
def _specular_lobe_sample(rec, wo, u1, u2):
    model = int(rec[R.MODEL])
    if model == R.PHONG:
        return phong_lobe_sample(rec, wo, u1, u2)
    if model == R.BLINN_PHONG:
        return blinn_phong_lobe_sample(rec, wo, u1, u2)
    return rough_lobe_sample(rec, wo, u1, u2)


@nb.njit(**UNCOUNTED_JIT)
def brdf_pdf(rec, blob, wo, wi):
    """Solid-angle density (1/sr) with which :func:`brdf_sample` returns wi for wo; 0 for delta lobes."""
    if rec[R.IS_DELTA] != 0.0 or wo[2] <= 0.0 or wi[2] <= 0.0:
        return 0.0
    model = int(rec[R.MODEL])
    diffuse = wi[2] * INV_PI
    if model == R.LAMBERT or model == R.MEASURED:
        return diffuse
    p = _lobe_probability(rec, wo[2])
    spec = _specular_lobe_pdf(rec, wo, wi) if p > 0.0 else 0.0
    return p * spec + (1.0 - p) * diffuse


@nb.njit(**UNCOUNTED_JIT)
def brdf_sample(rec, blob, wo, u1, u2):
    """Sample an incident direction for wo with uniform numbers u1, u2 in [0, 1).

    Returns (wi, weight, pdf, is_delta): weight = f_r cos(theta_i) / pdf (RGB); pdf in 1/sr, 1.0 for a
    delta lobe, 0.0 when no direction was produced (then weight is 0).
    """
    model = int(rec[R.MODEL])
    if model == R.DIELECTRIC:
        wi, w = glass_sample(rec, wo, u1)
        return wi, w, 1.0, True
    if model == R.MIRROR or rec[R.IS_DELTA] != 0.0:
        wi, w = mirror_sample(rec, wo)
        return wi, w, (1.0 if wo[2] > 0.0 else 0.0), True
    if wo[2] <= 0.0:
        return (0.0, 0.0, 1.0), ZERO3, 0.0, False
    if model == R.LAMBERT or model == R.MEASURED:
        wi = cosine_hemisphere(u1, u2)
    else:
        p = _lobe_probability(rec, wo[2])
        if u1 < p:
            wi = _specular_lobe_sample(rec, wo, min(u1 / p, 0.99999999), u2)
        else:
            wi = cosine_hemisphere(min((u1 - p) / (1.0 - p), 0.99999999), u2)
    if wi[2] <= 0.0:
        return wi, ZERO3, 0.0, False
    pdf = brdf_pdf(rec, blob, wo, wi)
    if not pdf > 0.0:
        return wi, ZERO3, 0.0, False
    f = brdf_eval(rec, blob, wi, wo)
    s = wi[2] / pdf
    return wi, (f[0] * s, f[1] * s, f[2] * s), pdf, False


@nb.njit(inline="always", **JIT)
def brdf_ambient(rec, blob, mu_o):
    """Ambient reflectance for the local model's ka La term, RGB.

    Phong / Blinn-Phong (and any record with HAS_KA): ka. Otherwise the directional albedo E(mu_o)
    (:func:`brdf_albedo`), so that ambient La lights a surface as a uniform unoccluded surround of
    radiance La would.
    """
    if rec[R.HAS_KA] != 0.0:
        return rec[R.KA], rec[R.KA + 1], rec[R.KA + 2]
    return brdf_albedo(rec, blob, mu_o)


@nb.njit(inline="always", **JIT)
def brdf_albedo(rec, blob, mu_o):
    """Directional albedo E(mu_o) = int f_r cos(theta_i) dwi, RGB, for a view at cosine mu_o: the record's
    ALBEDO_TABLE (see :mod:`shadelab.brdf.tables`), interpolated linearly."""
    x = min(max(mu_o, 0.0), 1.0) * R.N_ALBEDO - 0.5
    i = min(max(int(math.floor(x)), 0), R.N_ALBEDO - 2)
    t = min(max(x - i, 0.0), 1.0)
    a = R.ALBEDO_TABLE + 3 * i
    return (
        (1.0 - t) * rec[a] + t * rec[a + 3],
        (1.0 - t) * rec[a + 1] + t * rec[a + 4],
        (1.0 - t) * rec[a + 2] + t * rec[a + 5],
    )


@nb.njit(inline="always", **JIT)
def transmits(model):
    """Whether model id ``model`` (a record's ``int(rec[MODEL])``) scatters light through the surface (its
    MODEL_FLAGS has TRANSMITS): then wo.z < 0 means the viewer is inside, and a renderer keeps the
    outward normal."""
    return (R.MODEL_FLAGS[model] & R.TRANSMITS) != 0


__all__ = ["brdf_eval", "brdf_pdf", "brdf_sample", "brdf_ambient", "brdf_albedo", "transmits"]
