"""Kulla-Conty multiple-scattering compensation: the energy a microfacet BRDF loses to light that
bounces more than once between microfacets (the lecture's "Multiple Surface Bounces" slide).

With E(mu) the directional albedo of the single-scattering lobe with F = 1 and E_avg its cosine-weighted
average, the missing energy is returned by the lobe
    f_ms(wi, wo) = (1 - E(mu_i)) (1 - E(mu_o)) / (pi (1 - E_avg)) * F_ms,
    F_ms = F_avg^2 E_avg / (1 - F_avg (1 - E_avg)),
which makes a white (F = 1) conductor's albedo exactly 1. The table E(mu) lives in the record
(E_TABLE), computed once per parameter set by :mod:`shadelab.brdf.tables`, on the grid
mu_j = x_j^2, x_j = j / (N_MU - 1): uniform in sqrt(mu), so that it is fine near grazing where E(mu)
changes fastest (the first entry is evaluated at mu = 1e-4).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from . import record as R
from .jit import JIT

INV_PI = 1.0 / math.pi
LAST_MU = float(R.N_MU - 1)  # the index of the table's last entry, as a float


@nb.njit(**JIT)
def energy_lookup(rec, mu):
    """E(mu) interpolated linearly in sqrt(mu) in the record's E_TABLE (clamped at the ends)."""
    x = math.sqrt(min(max(mu, 0.0), 1.0)) * LAST_MU
    cell = min(np.floor(x), LAST_MU - 1.0)  # a float: x - int would be float64 in a float32 variant
    i = int(cell)
    t = x - cell
    return (1.0 - t) * rec[R.E_TABLE + i] + t * rec[R.E_TABLE + i + 1]


@nb.njit(inline="always", **JIT)  # compiled as part of each caller, as if written there
def energy_weight(rec, mu_i, mu_o):
    """(1 - E(mu_i)) (1 - E(mu_o)) / (1 - E_avg): the share of light the single-scattering lobe leaves,
    reciprocal in mu_i and mu_o, whose cosine-weighted integral over both is 1 (1 - E_avg clamped to
    1e-9). It weights the compensation lobe here and the base under a microfacet coat
    (:mod:`shadelab.brdf.rough`)."""
    return (1.0 - energy_lookup(rec, mu_i)) * (1.0 - energy_lookup(rec, mu_o)) / max(1.0 - rec[R.EAVG], 1e-9)


@nb.njit(**JIT)
def compensation_eval(rec, wi, wo):
    """f_ms(wi, wo), RGB (0 below the horizon)."""
    if wi[2] <= 0.0 or wo[2] <= 0.0:
        return 0.0, 0.0, 0.0
    e_avg = rec[R.EAVG]
    if e_avg >= 1.0 - 1e-9:
        return 0.0, 0.0, 0.0
    base = energy_weight(rec, wi[2], wo[2]) * INV_PI
    out0 = _fms(rec[R.FAVG], e_avg) * base
    out1 = _fms(rec[R.FAVG + 1], e_avg) * base
    out2 = _fms(rec[R.FAVG + 2], e_avg) * base
    return max(out0, 0.0), max(out1, 0.0), max(out2, 0.0)


@nb.njit(**JIT)
def _fms(f_avg, e_avg):
    return f_avg * f_avg * e_avg / (1.0 - f_avg * (1.0 - e_avg))


@nb.njit(**JIT)
def compensation_probability(rec, mu_o):
    """How often the sampler picks the (cosine-sampled) compensation lobe for view cosine mu_o."""
    return min(max(1.0 - energy_lookup(rec, mu_o), 0.0), 0.9)
