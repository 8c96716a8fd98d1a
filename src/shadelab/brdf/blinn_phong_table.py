"""Smith masking for the Blinn-Phong microfacet distribution.

Blinn-Phong's D has no closed-form Smith Lambda; the usual shortcut (Walter et al. 2007) borrows
Beckmann's with the same alpha, which is close for smooth surfaces but breaks Smith's identity by 30-40 %
at alpha ~ 1. The exact G1 follows from the identity itself, G1(w) = w.z / int max(0, w.m) D(m) dm; this
module tabulates the ratio exact G1 / Beckmann G1 (smooth, close to 1) over (alpha, mu), and
:func:`shadelab.brdf.microfacet.blinn_phong_lambda` multiplies Beckmann's G1 by it.

The table ships as ``shadelab/data/blinn_phong_g1_ratio.npy``; ``python -m shadelab.brdf.blinn_phong_table``
rebuilds it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numba as nb
import numpy as np

from .jit import JIT
from .microfacet import BP_ALPHAS, BP_MUS, beckmann_lambda, blinn_phong_d

TABLE_PATH = Path(__file__).resolve().parent.parent / "data" / "blinn_phong_g1_ratio.npy"


@nb.njit(**JIT)
def projected_area(alpha, mu, n_theta, n_phi):
    """int max(0, w.m) D(m) dm for the Blinn-Phong D and w at cosine mu (midpoint quadrature)."""
    wx, wz = math.sqrt(max(0.0, 1.0 - mu * mu)), mu
    total = 0.0
    d_theta = 0.5 * math.pi / n_theta
    d_phi = 2.0 * math.pi / n_phi
    for i in range(n_theta):
        theta = (i + 0.5) * d_theta
        st, ct = math.sin(theta), math.cos(theta)
        for j in range(n_phi):
            phi = (j + 0.5) * d_phi
            m = (st * math.cos(phi), st * math.sin(phi), ct)
            c = wx * m[0] + wz * m[2]
            if c > 0.0:
                total += c * blinn_phong_d(m, alpha) * st
    return total * d_theta * d_phi


def build_table(n_theta: int = 512, n_phi: int = 256) -> np.ndarray:
    """(len(BP_ALPHAS), len(BP_MUS)) ratio exact G1 / Beckmann G1 for the Blinn-Phong distribution."""
    table = np.ones((BP_ALPHAS.size, BP_MUS.size))
    for i, alpha in enumerate(BP_ALPHAS):
        if alpha == 0.0:  # a flat surface: G1 = 1 for both
            continue
        for j, mu in enumerate(BP_MUS):
            exact = mu / projected_area(alpha, mu, n_theta, n_phi)
            w = (math.sqrt(max(0.0, 1.0 - mu * mu)), 0.0, mu)
            beckmann = 1.0 / (1.0 + beckmann_lambda(w, alpha, alpha))
            table[i, j] = exact / beckmann
    return table


if __name__ == "__main__":
    TABLE_PATH.parent.mkdir(parents=True, exist_ok=True)
    np.save(TABLE_PATH, build_table())
    print(f"wrote {TABLE_PATH}")
