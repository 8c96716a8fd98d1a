"""Lambert: the ideal diffuse reflector, f = albedo / pi, equally bright from every direction."""

from __future__ import annotations

import math

import numba as nb

from . import record as R
from .jit import JIT

INV_PI = 1.0 / math.pi


@nb.njit(**JIT)
def lambert_eval(rec, wi, wo):
    """albedo / pi where both directions are above the horizon."""
    if wi[2] <= 0.0 or wo[2] <= 0.0:
        return 0.0, 0.0, 0.0
    a = R.COLOR_A
    return rec[a] * INV_PI, rec[a + 1] * INV_PI, rec[a + 2] * INV_PI
