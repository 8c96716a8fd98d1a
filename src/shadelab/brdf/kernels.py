"""PLACEHOLDER (Lambert only) - being replaced by the full dispatch. Signatures are final."""
import math
import numba as nb
from . import record as R

INV_PI = 1.0 / math.pi

@nb.njit(cache=True, fastmath=True)
def brdf_eval(rec, blob, wi, wo):
    if wi[2] <= 0.0 or wo[2] <= 0.0:
        return 0.0, 0.0, 0.0
    return rec[R.COLOR_A] * INV_PI, rec[R.COLOR_A + 1] * INV_PI, rec[R.COLOR_A + 2] * INV_PI

@nb.njit(cache=True, fastmath=True)
def brdf_sample(rec, blob, wo, u1, u2):
    r = math.sqrt(u1)
    phi = 2.0 * math.pi * u2
    z = math.sqrt(max(0.0, 1.0 - u1))
    wi = (r * math.cos(phi), r * math.sin(phi), z)
    pdf = z * INV_PI
    if wo[2] <= 0.0 or pdf <= 0.0:
        return wi, (0.0, 0.0, 0.0), 0.0, False
    return wi, (rec[R.COLOR_A], rec[R.COLOR_A + 1], rec[R.COLOR_A + 2]), pdf, False

@nb.njit(cache=True, fastmath=True)
def brdf_pdf(rec, blob, wo, wi):
    if wi[2] <= 0.0 or wo[2] <= 0.0:
        return 0.0
    return wi[2] * INV_PI

@nb.njit(cache=True, fastmath=True)
def brdf_ambient(rec, blob, mu_o):
    return rec[R.COLOR_A], rec[R.COLOR_A + 1], rec[R.COLOR_A + 2]
