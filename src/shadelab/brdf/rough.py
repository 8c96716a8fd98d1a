"""Rough-surface models built on the microfacet BRDF F G D / (4 (n.l)(n.v)):

- ``microfacet``: a conductor-like lobe with any Fresnel, optional Kulla-Conty compensation;
- ``plastic``: a Lambertian base under a dielectric microfacet coat, the base weighted by the energy the
  coat lets through, (1 - E_s(mu_i)) (1 - E_s(mu_o)) / (1 - E_s,avg), so that albedo <= 1 keeps the sum <= 1
  (and the model reciprocal);
- ``metallic-roughness``: the glTF / Filament parameterisation, Schlick F0 = mix(0.16 reflectance^2,
  base_color, metallic), diffuse (1 - metallic) base_color / pi weighted like plastic's base by the
  energy the dielectric coat (F0 = 0.16 reflectance^2) lets through.

Sampling (for :func:`shadelab.brdf.kernels.brdf_sample`): the single-scattering lobe's visible normals,
reflected, with the probability the ``*_lobe_probability`` function of the model gives for the view
cosine, else the cosine-weighted hemisphere (the compensation lobe, the diffuse base).
"""

from __future__ import annotations

import math

import numba as nb

from . import record as R
from .fresnel import fresnel_term, schlick
from .jit import JIT
from .microfacet import reflect, reflected_pdf, sample_normal, single_scatter_scalar
from .multiscatter import compensation_eval, compensation_probability, energy_lookup, energy_weight
from .sampling import luminance

INV_PI = 1.0 / math.pi


@nb.njit(inline="always", **JIT)
def specular_lobe(dist, shadow, fresnel, rec, wi, wo):
    """The single-scattering microfacet lobe, RGB, for distribution ``dist``, shadowing ``shadow`` and
    Fresnel term ``fresnel`` (record ids) with the record's roughness and Fresnel parameters."""
    s, m = single_scatter_scalar(dist, shadow, wi, wo, rec[R.ALPHA_U], rec[R.ALPHA_V])
    c = wi[0] * m[0] + wi[1] * m[1] + wi[2] * m[2]
    f0, f1, f2 = fresnel_term(fresnel, rec, c)
    return f0 * s, f1 * s, f2 * s


@nb.njit(inline="always", **JIT)  # inlined into the dispatch: halves the cost of an evaluation
def specular_eval(rec, wi, wo):
    """The single-scattering microfacet lobe with the record's distribution, shadowing and Fresnel, RGB."""
    return specular_lobe(int(rec[R.DIST]), int(rec[R.SHADOW]), int(rec[R.FRESNEL_TYPE]), rec, wi, wo)


@nb.njit(inline="always", **JIT)
def microfacet_lobes(dist, shadow, fresnel, multiscatter, rec, wi, wo):
    """The microfacet model for the given ids: specular lobe (+ Kulla-Conty compensation when
    ``multiscatter``)."""
    r, g, b = specular_lobe(dist, shadow, fresnel, rec, wi, wo)
    if multiscatter:
        mr, mg, mb = compensation_eval(rec, wi, wo)
        r, g, b = r + mr, g + mg, b + mb
    return r, g, b


@nb.njit(inline="always", **JIT)
def microfacet_eval(rec, wi, wo):
    """The microfacet model with the record's ids: specular lobe (+ compensation when rec[MULTISCATTER])."""
    return microfacet_lobes(
        int(rec[R.DIST]),
        int(rec[R.SHADOW]),
        int(rec[R.FRESNEL_TYPE]),
        rec[R.MULTISCATTER] != 0.0,
        rec,
        wi,
        wo,
    )


@nb.njit(**JIT)
def plastic_eval(rec, wi, wo):
    """Dielectric coat + energy-weighted Lambertian base."""
    if wi[2] <= 0.0 or wo[2] <= 0.0:
        return 0.0, 0.0, 0.0
    r, g, b = specular_eval(rec, wi, wo)
    w = energy_weight(rec, wi[2], wo[2]) * INV_PI
    a = R.COLOR_A
    return r + rec[a] * w, g + rec[a + 1] * w, b + rec[a + 2] * w


@nb.njit(**JIT)
def metallic_roughness_eval(rec, wi, wo):
    """glTF metallic-roughness as mix(dielectric, metal, metallic): one GGX lobe with Schlick
    F0 = mix(0.16 reflectance^2, base_color, metallic), plus (1 - metallic) base_color / pi weighted by the
    energy the dielectric coat lets through (as in ``plastic``)."""
    if wi[2] <= 0.0 or wo[2] <= 0.0:
        return 0.0, 0.0, 0.0
    s, m = single_scatter_scalar(
        R.DIST_GGX, R.SHADOW_SMITH_CORRELATED, wi, wo, rec[R.ALPHA_U], rec[R.ALPHA_V]
    )
    c = wi[0] * m[0] + wi[1] * m[1] + wi[2] * m[2]
    w = energy_weight(rec, wi[2], wo[2])
    kd = (1.0 - rec[R.METALLIC]) * INV_PI * w
    a, f = R.COLOR_A, R.FRESNEL_A
    return (
        schlick(rec[f], c) * s + kd * rec[a],
        schlick(rec[f + 1], c) * s + kd * rec[a + 1],
        schlick(rec[f + 2], c) * s + kd * rec[a + 2],
    )


@nb.njit(inline="always", **JIT)
def microfacet_lobe_probability(rec, mu_o):
    """Probability that a sample takes the single-scattering lobe (the compensation lobe otherwise)."""
    if rec[R.MULTISCATTER] != 0.0:
        return 1.0 - compensation_probability(rec, mu_o)
    return 1.0


@nb.njit(inline="always", **JIT)
def plastic_lobe_probability(rec, mu_o):
    """Probability that a sample takes the coat's lobe: its albedo E(mu_o) against the base's luminance
    share, kept within [0.05, 0.95] (1 for a black base)."""
    e = energy_lookup(rec, mu_o)
    a = R.COLOR_A
    d = luminance(rec[a], rec[a + 1], rec[a + 2]) * (1.0 - e)
    return min(max(e / max(e + d, 1e-12), 0.05), 0.95) if d > 0.0 else 1.0


@nb.njit(inline="always", **JIT)
def metallic_roughness_lobe_probability(rec, mu_o):
    """Probability that a sample takes the GGX lobe: its Schlick Fresnel's luminance at mu_o against the
    diffuse part's, kept within [0.05, 0.95] (1 for a metal)."""
    f = R.FRESNEL_A
    fl = luminance(schlick(rec[f], mu_o), schlick(rec[f + 1], mu_o), schlick(rec[f + 2], mu_o))
    a = R.COLOR_A
    d = (1.0 - rec[R.METALLIC]) * luminance(rec[a], rec[a + 1], rec[a + 2]) * (1.0 - fl)
    return min(max(fl / max(fl + d, 1e-12), 0.05), 0.95) if d > 0.0 else 1.0


@nb.njit(inline="always", **JIT)
def rough_lobe_pdf(rec, wo, wi):
    """Solid-angle density (1/sr) with which :func:`rough_lobe_sample` returns wi for wo (local frame):
    the record's distribution, GGX for metallic-roughness."""
    if int(rec[R.MODEL]) == R.METALLIC_ROUGHNESS:
        return reflected_pdf(R.DIST_GGX, wo, wi, rec[R.ALPHA_U], rec[R.ALPHA_V])
    return reflected_pdf(int(rec[R.DIST]), wo, wi, rec[R.ALPHA_U], rec[R.ALPHA_V])


@nb.njit(inline="always", **JIT)
def rough_lobe_sample(rec, wo, u1, u2):
    """wo reflected about a microfacet normal sampled from the distribution's visible normals."""
    dist = R.DIST_GGX if int(rec[R.MODEL]) == R.METALLIC_ROUGHNESS else int(rec[R.DIST])
    m = sample_normal(dist, wo, rec[R.ALPHA_U], rec[R.ALPHA_V], u1, u2)
    return reflect(wo, m)
