"""Tables a record carries, computed once per parameter set with the record's own compiled kernels:

- E_TABLE / EAVG: directional albedo E(mu) of the single-scattering microfacet lobe (F = 1 for the
  Kulla-Conty compensation of ``microfacet``; the coat's own dielectric Fresnel for ``plastic``; the
  dielectric F0 = 0.16 reflectance^2 for ``metallic-roughness``);
- FAVG: the cosine-weighted average Fresnel 2 int F(mu) mu dmu (Kulla-Conty's colour term);
- ALBEDO_TABLE: the whole BRDF's directional albedo E(mu) in RGB, the ambient reflectance of the local
  model.

All integrals are stratified Monte Carlo over the model's own importance sampling (deterministic: a
fixed stratified grid), so E(mu) = mean(weight).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import record as R
from .fresnel import fresnel_rgb
from .jit import JIT
from .kernels import brdf_sample

STRATA = 64  # STRATA^2 samples per table entry


@nb.njit(**JIT)
def directional_albedo_rgb(rec, blob, mu, strata):
    """E(mu) = int f cos dwi for a view direction at cosine mu, RGB, averaged over the view azimuth.

    Every lobe here is mirror-symmetric about both tangent axes (an anisotropic distribution depends on
    m_x^2 and m_y^2), so the average over a quarter turn is the average over the whole: 4 azimuths at
    the midpoints of [0, pi/2]. (Four angles spread evenly over the whole turn from 45 degrees would be
    the four mirror images of 45 degrees: E at one azimuth only.)
    """
    sin_o = np.sqrt(max(0.0, 1.0 - mu * mu))
    total = np.zeros(3)
    n_phi = 4
    for k in range(n_phi):
        phi = (k + 0.5) * 0.5 * np.pi / n_phi
        wo = (sin_o * np.cos(phi), sin_o * np.sin(phi), mu)
        for i in range(strata):
            for j in range(strata):
                u1 = (i + 0.5) / strata
                u2 = (j + 0.5) / strata
                _wi, w, pdf, _d = brdf_sample(rec, blob, wo, u1, u2)
                if pdf > 0.0:
                    total[0] += w[0]
                    total[1] += w[1]
                    total[2] += w[2]
    return total / (n_phi * strata * strata)


@nb.njit(**JIT)
def _fill_energy(rec, spec_rec, blob, strata):
    n = R.N_MU
    acc = 0.0
    for j in range(n):
        x = j / (n - 1)
        e = directional_albedo_rgb(spec_rec, blob, max(x * x, 1e-4), strata)[0]
        rec[R.E_TABLE + j] = e
        acc += e * x * x * x * (0.5 if j == 0 or j == n - 1 else 1.0)
    rec[R.EAVG] = 4.0 * acc / (n - 1)  # 2 int E(mu) mu dmu with mu = x^2, trapezoid rule in x


@nb.njit(**JIT)
def _fill_favg(rec):
    n = 512
    acc0 = 0.0
    acc1 = 0.0
    acc2 = 0.0
    for j in range(n):
        mu = (j + 0.5) / n
        f = fresnel_rgb(rec, mu)
        acc0 += f[0] * mu
        acc1 += f[1] * mu
        acc2 += f[2] * mu
    rec[R.FAVG] = 2.0 * acc0 / n
    rec[R.FAVG + 1] = 2.0 * acc1 / n
    rec[R.FAVG + 2] = 2.0 * acc2 / n


@nb.njit(**JIT)
def _fill_albedo(rec, blob, strata):
    for j in range(R.N_ALBEDO):
        mu = (j + 0.5) / R.N_ALBEDO
        e = directional_albedo_rgb(rec, blob, mu, strata)
        a = R.ALBEDO_TABLE + 3 * j
        rec[a] = e[0]
        rec[a + 1] = e[1]
        rec[a + 2] = e[2]


def fill_tables(rec: np.ndarray, blob: np.ndarray | None = None) -> np.ndarray:
    """Complete a record's tables in place (microfacet, plastic: E, EAVG, FAVG; all: ALBEDO_TABLE)."""
    blob = np.zeros(1) if blob is None or blob.size == 0 else blob
    model = int(rec[R.MODEL])
    if model in (R.MICROFACET, R.PLASTIC, R.METALLIC_ROUGHNESS) and not rec[R.IS_DELTA]:
        spec = rec.copy()
        spec[R.MODEL] = R.MICROFACET
        spec[R.MULTISCATTER] = 0.0
        if model == R.MICROFACET:
            spec[R.FRESNEL_TYPE] = R.FRESNEL_NONE
        elif model == R.METALLIC_ROUGHNESS:  # the dielectric part's coat: GGX, Schlick with grey F0
            spec[R.DIST] = R.DIST_GGX
            spec[R.SHADOW] = R.SHADOW_SMITH_CORRELATED
            spec[R.FRESNEL_TYPE] = R.FRESNEL_SCHLICK
            spec[R.FRESNEL_A : R.FRESNEL_A + 3] = rec[R.F0_DIELECTRIC]
        _fill_energy(rec, spec, blob, STRATA)
        _fill_favg(rec)
    _fill_albedo(rec, blob, STRATA // 2)  # brdf_albedo; brdf_ambient too where there is no ka
    return rec
