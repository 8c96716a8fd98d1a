"""Rough-surface models built on the microfacet BRDF F G D / (4 (n.l)(n.v)):

- ``microfacet``: a conductor-like lobe with any Fresnel, optional Kulla-Conty compensation;
- ``plastic``: a Lambertian base under a dielectric microfacet coat, the base weighted by the energy the
  coat lets through, (1 - E_s(mu_i)) (1 - E_s(mu_o)) / (1 - E_s,avg), so that albedo <= 1 keeps the sum <= 1
  (and the model reciprocal);
- ``metallic-roughness``: the glTF / Filament parameterisation, Schlick F0 = mix(0.16 reflectance^2,
  base_color, metallic), diffuse (1 - metallic) base_color / pi weighted like plastic's base by the
  energy the dielectric coat (F0 = 0.16 reflectance^2) lets through.
"""

from __future__ import annotations

import math

import numba as nb

from . import record as R
from .fresnel import fresnel_term, schlick
from .jit import JIT
from .microfacet import single_scatter_scalar
from .multiscatter import compensation_eval, energy_lookup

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
    e_avg = rec[R.EAVG]
    w = (
        (1.0 - energy_lookup(rec, wi[2]))
        * (1.0 - energy_lookup(rec, wo[2]))
        / max(1.0 - e_avg, 1e-9)
        * INV_PI
    )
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
    w = (1.0 - energy_lookup(rec, wi[2])) * (1.0 - energy_lookup(rec, wo[2])) / max(1.0 - rec[R.EAVG], 1e-9)
    kd = (1.0 - rec[R.METALLIC]) * INV_PI * w
    a, f = R.COLOR_A, R.FRESNEL_A
    return (
        schlick(rec[f], c) * s + kd * rec[a],
        schlick(rec[f + 1], c) * s + kd * rec[a + 1],
        schlick(rec[f + 2], c) * s + kd * rec[a + 2],
    )
