"""Microfacet theory: normal distributions D, Smith's Lambda and the shadowing-masking terms G, and
the sampling of visible normals.

The microfacet BRDF is f(l, v) = F(l.h) G(l, v, h) D(h) / (4 (n.l)(n.v)). Directions are local-frame
3-tuples (normal +z, tangent +x). ``ax``, ``ay`` are the roughness along x and y (equal when
isotropic). Distribution ids and shadowing ids are those of :mod:`shadelab.brdf.record`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numba as nb
import numpy as np

from . import record as R
from .jit import JIT
from .sampling import unit_circle
from .specialize import branches_on_ids

INV_PI = 1.0 / math.pi
INV_SQRT_PI = 1.0 / math.sqrt(math.pi)
MIN_COS = 1e-150  # cosines are taken as at least this where they divide: 1 / MIN_COS^2 stays finite

# Grid of the Blinn-Phong masking correction (see shadelab.brdf.blinn_phong_table): alpha_i = i / 16,
# mu_j = (j + 1/2) / 32. Below BP_ALPHAS[1] the correction is 1 (Beckmann's Lambda is exact enough).
BP_ALPHAS = np.arange(17) / 16.0
BP_MUS = (np.arange(32) + 0.5) / 32.0
_BP_TABLE_FILE = Path(__file__).resolve().parent.parent / "data" / "blinn_phong_g1_ratio.npy"
BP_G1_RATIO = np.load(_BP_TABLE_FILE) if _BP_TABLE_FILE.exists() else np.ones((17, 32))


# ----------------------------------------------------------------------------- distributions D(m)


@nb.njit(**JIT)
def ggx_d(m, ax, ay):
    """GGX / Trowbridge-Reitz D(m), anisotropic; 1/sr. Zero for m below the horizon."""
    if m[2] <= 0.0:
        return 0.0
    sx = m[0] / ax
    sy = m[1] / ay
    t = sx * sx + sy * sy + m[2] * m[2]
    return INV_PI / (ax * ay * t * t)


@nb.njit(**JIT)
def beckmann_d(m, ax, ay):
    """Beckmann D(m), anisotropic; 1/sr."""
    if m[2] <= 0.0:
        return 0.0
    cos2 = m[2] * m[2]
    sx = m[0] / ax
    sy = m[1] / ay
    tan2_term = (sx * sx + sy * sy) / cos2
    if tan2_term > 700.0:
        return 0.0
    return math.exp(-tan2_term) * INV_PI / (ax * ay * cos2 * cos2)


@nb.njit(**JIT)
def blinn_phong_exponent(alpha):
    """The Blinn-Phong exponent with the same roughness as Beckmann alpha (Walter et al. 2007)."""
    return max(2.0 / (alpha * alpha) - 2.0, 0.0)


@nb.njit(**JIT)
def blinn_phong_d(m, alpha):
    """Normalised Blinn-Phong D(m) = (e + 2) / (2 pi) (n.m)^e, e = 2 / alpha^2 - 2 (isotropic)."""
    if m[2] <= 0.0:
        return 0.0
    e = blinn_phong_exponent(alpha)
    return (e + 2.0) * 0.5 * INV_PI * m[2] ** e


@branches_on_ids
@nb.njit(**JIT)
def distribution_d(dist, m, ax, ay):
    """D(m) of distribution ``dist``."""
    if dist == R.DIST_GGX:
        return ggx_d(m, ax, ay)
    if dist == R.DIST_BECKMANN:
        return beckmann_d(m, ax, ay)
    return blinn_phong_d(m, ax)


# ----------------------------------------------------------------------------- Smith Lambda, G1


@nb.njit(**JIT)
def _alpha_tan2(w, ax, ay):
    """alpha(phi)^2 tan^2(theta) of direction w, the only quantity Smith's Lambda depends on."""
    z2 = w[2] * w[2]
    return (w[0] * w[0] * ax * ax + w[1] * w[1] * ay * ay) / max(z2, 1e-300)


@nb.njit(**JIT)
def ggx_lambda(w, ax, ay):
    """Smith's Lambda for GGX: (-1 + sqrt(1 + alpha^2 tan^2 theta)) / 2."""
    return 0.5 * (math.sqrt(1.0 + _alpha_tan2(w, ax, ay)) - 1.0)


@nb.njit(**JIT)
def beckmann_lambda(w, ax, ay):
    """Smith's Lambda for Beckmann, exact: (erf(a) - 1) / 2 + exp(-a^2) / (2 a sqrt(pi)).

    a = 1 / (alpha tan theta).
    """
    at2 = _alpha_tan2(w, ax, ay)
    if at2 <= 1e-20:
        return 0.0
    a = 1.0 / math.sqrt(at2)
    if a > 30.0:
        return 0.0
    return 0.5 * (math.erf(a) - 1.0) + 0.5 * INV_SQRT_PI * math.exp(-a * a) / a


@nb.njit(**JIT)
def blinn_phong_lambda(w, alpha):
    """Smith's Lambda for the Blinn-Phong D: Beckmann's G1 times the tabulated exact / Beckmann ratio."""
    lam = beckmann_lambda(w, alpha, alpha)
    x = min(max(alpha * 16.0, 0.0), 16.0)
    cell_x = min(np.floor(x), 15.0)  # a float: x - int would be float64 in a float32 variant
    y = min(max(w[2] * 32.0 - 0.5, 0.0), 31.0)
    cell_y = min(np.floor(y), 30.0)
    i, j = int(cell_x), int(cell_y)
    s, t = x - cell_x, y - cell_y
    ratio = (1.0 - s) * ((1.0 - t) * BP_G1_RATIO[i, j] + t * BP_G1_RATIO[i, j + 1]) + s * (
        (1.0 - t) * BP_G1_RATIO[i + 1, j] + t * BP_G1_RATIO[i + 1, j + 1]
    )
    g1 = min(ratio / (1.0 + lam), 1.0)
    return 1.0 / max(g1, 1e-300) - 1.0


@branches_on_ids
@nb.njit(**JIT)
def smith_lambda(dist, w, ax, ay):
    """Lambda(w) of distribution ``dist``."""
    if dist == R.DIST_GGX:
        return ggx_lambda(w, ax, ay)
    if dist == R.DIST_BECKMANN:
        return beckmann_lambda(w, ax, ay)
    return blinn_phong_lambda(w, ax)


@nb.njit(**JIT)
def smith_g1(dist, w, m, ax, ay):
    """Smith's masking G1(w, m) = chi(w.m / w.n) / (1 + Lambda(w)), in [0, 1]."""
    if w[2] <= 0.0 or (w[0] * m[0] + w[1] * m[1] + w[2] * m[2]) <= 0.0:
        return 0.0
    return 1.0 / (1.0 + smith_lambda(dist, w, ax, ay))


@branches_on_ids
@nb.njit(**JIT)
def shadowing_g(shadow, dist, wi, wo, m, ax, ay):
    """The shadowing-masking term G(wi, wo, m) selected by ``shadow`` (symmetric in wi, wo).

    smith-correlated: 1 / (1 + Lambda(wi) + Lambda(wo)) (height-correlated);
    smith-separable: G1(wi) G1(wo); cook-torrance: the V-cavity min(1, 2(n.m)(n.v)/(v.m), 2(n.m)(n.l)/(v.m));
    schlick: Schlick's G1(w) = n.w / (n.w (1 - k) + k), k = alpha/2 (GGX) or alpha sqrt(2/pi), separable.
    """
    cos_im = wi[0] * m[0] + wi[1] * m[1] + wi[2] * m[2]
    cos_om = wo[0] * m[0] + wo[1] * m[1] + wo[2] * m[2]
    if wi[2] <= 0.0 or wo[2] <= 0.0 or cos_im <= 0.0 or cos_om <= 0.0:
        return 0.0
    if shadow == R.SHADOW_SMITH_CORRELATED:
        return 1.0 / (1.0 + smith_lambda(dist, wi, ax, ay) + smith_lambda(dist, wo, ax, ay))
    if shadow == R.SHADOW_SMITH_SEPARABLE:
        return 1.0 / ((1.0 + smith_lambda(dist, wi, ax, ay)) * (1.0 + smith_lambda(dist, wo, ax, ay)))
    if shadow == R.SHADOW_COOK_TORRANCE:
        g = min(2.0 * m[2] * wo[2] / cos_om, 2.0 * m[2] * wi[2] / cos_im)
        return min(1.0, g)
    alpha = math.sqrt(ax * ay)
    k = 0.5 * alpha if dist == R.DIST_GGX else alpha * math.sqrt(2.0 * INV_PI)
    gi = wi[2] / (wi[2] * (1.0 - k) + k)
    go = wo[2] / (wo[2] * (1.0 - k) + k)
    return gi * go


# ----------------------------------------------------------------------------- sampling


@nb.njit(**JIT)
def ggx_sample_visible(wo, ax, ay, u1, u2):
    """A microfacet normal m distributed as GGX's visible normals D_wo(m) = G1(wo) max(0, wo.m) D(m) / wo.z.

    Stretch the view direction to the unit-roughness configuration, sample the projected hemisphere,
    unstretch (Heitz 2018, "Sampling the GGX Distribution of Visible Normals").
    """
    vx, vy, vz = ax * wo[0], ay * wo[1], wo[2]
    inv = 1.0 / math.sqrt(vx * vx + vy * vy + vz * vz)
    vx, vy, vz = vx * inv, vy * inv, vz * inv
    lensq = vx * vx + vy * vy
    if lensq > 1e-14:
        il = 1.0 / math.sqrt(lensq)
        t1x, t1y, t1z = -vy * il, vx * il, 0.0
    else:
        t1x, t1y, t1z = 1.0, 0.0, 0.0
    t2x = vy * t1z - vz * t1y
    t2y = vz * t1x - vx * t1z
    t2z = vx * t1y - vy * t1x
    r = math.sqrt(u1)
    c, s_phi = unit_circle(u2)
    p1 = r * c
    p2 = r * s_phi
    s = 0.5 * (1.0 + vz)
    p2 = (1.0 - s) * math.sqrt(max(0.0, 1.0 - p1 * p1)) + s * p2
    p3 = math.sqrt(max(0.0, 1.0 - p1 * p1 - p2 * p2))
    nx = p1 * t1x + p2 * t2x + p3 * vx
    ny = p1 * t1y + p2 * t2y + p3 * vy
    nz = p1 * t1z + p2 * t2z + p3 * vz
    mx, my, mz = ax * nx, ay * ny, max(nz, 1e-12)
    inv = 1.0 / math.sqrt(mx * mx + my * my + mz * mz)
    return (mx * inv, my * inv, mz * inv)


@nb.njit(**JIT)
def erfinv(x):
    """Inverse error function on (-1, 1): Giles' approximation refined by two Newton steps."""
    x = min(max(x, -1.0 + 1e-15), 1.0 - 1e-15)
    w = -math.log((1.0 - x) * (1.0 + x))
    if w < 5.0:
        w = w - 2.5
        p = 2.81022636e-08
        p = 3.43273939e-07 + p * w
        p = -3.5233877e-06 + p * w
        p = -4.39150654e-06 + p * w
        p = 0.00021858087 + p * w
        p = -0.00125372503 + p * w
        p = -0.00417768164 + p * w
        p = 0.246640727 + p * w
        p = 1.50140941 + p * w
    else:
        w = math.sqrt(w) - 3.0
        p = -0.000200214257
        p = 0.000100950558 + p * w
        p = 0.00134934322 + p * w
        p = -0.00367342844 + p * w
        p = 0.00573950773 + p * w
        p = -0.0076224613 + p * w
        p = 0.00943887047 + p * w
        p = 1.00167406 + p * w
        p = 2.83297682 + p * w
    y = p * x
    for _ in range(2):
        err = math.erf(y) - x
        y -= err / (2.0 * INV_SQRT_PI * math.exp(-y * y))
    return y


@nb.njit(**JIT)
def _beckmann_visible_slopes(cos_theta, u1, u2):
    """Slopes (x, y) of a visible normal of the unit-roughness isotropic Beckmann distribution seen from a
    direction at cos_theta in the x-z plane (Heitz and d'Eon 2014: invert the slope-x CDF by a safeguarded
    Newton iteration, slope y is Gaussian). cos_theta is taken as at least MIN_COS: below it (subnormal
    cosines) tan_theta would overflow to inf and the iteration to NaN."""
    cos_theta = max(cos_theta, MIN_COS)
    if cos_theta > 0.99999:
        r = math.sqrt(-math.log(max(1.0 - u1, 1e-300)))
        c, s = unit_circle(u2)
        return r * c, r * s
    sin_theta = math.sqrt(max(0.0, 1.0 - cos_theta * cos_theta))
    tan_theta = sin_theta / cos_theta
    cot_theta = 1.0 / tan_theta
    lo = -1.0
    hi = math.erf(cot_theta)
    target = max(u1, 1e-6)
    theta = math.acos(cos_theta)
    fit = 1.0 + theta * (-0.876 + theta * (0.4265 - 0.0594 * theta))
    b = hi - (1.0 + hi) * (1.0 - target) ** fit
    norm = 1.0 / (1.0 + hi + INV_SQRT_PI * tan_theta * math.exp(-cot_theta * cot_theta))
    for _ in range(20):
        if not (lo <= b <= hi):
            b = 0.5 * (lo + hi)
        inv = erfinv(b)
        value = norm * (1.0 + b + INV_SQRT_PI * tan_theta * math.exp(-inv * inv)) - target
        if abs(value) < 1e-9:
            break
        if value > 0.0:
            hi = b
        else:
            lo = b
        b -= value / (norm * (1.0 - inv * tan_theta))
    return erfinv(b), erfinv(2.0 * max(u2, 1e-12) - 1.0)


@nb.njit(**JIT)
def beckmann_sample_visible(wo, ax, ay, u1, u2):
    """A microfacet normal distributed as Beckmann's visible normals D_wo(m) (anisotropic via stretching)."""
    vx, vy, vz = ax * wo[0], ay * wo[1], wo[2]
    inv = 1.0 / math.sqrt(vx * vx + vy * vy + vz * vz)
    vx, vy, vz = vx * inv, vy * inv, vz * inv
    sx, sy = _beckmann_visible_slopes(vz, u1, u2)
    sin_t = math.sqrt(vx * vx + vy * vy)
    if sin_t > 1e-12:
        c, s = vx / sin_t, vy / sin_t
    else:
        c, s = 1.0, 0.0
    rx = c * sx - s * sy
    ry = s * sx + c * sy
    mx, my = -rx * ax, -ry * ay
    inv = 1.0 / math.sqrt(mx * mx + my * my + 1.0)
    return (mx * inv, my * inv, inv)


@nb.njit(**JIT)
def blinn_phong_sample(alpha, u1, u2):
    """A microfacet normal with density D(m) (n.m) for the Blinn-Phong distribution."""
    e = blinn_phong_exponent(alpha)
    cos_t = u1 ** (1.0 / (e + 2.0))
    sin_t = math.sqrt(max(0.0, 1.0 - cos_t * cos_t))
    c, s = unit_circle(u2)
    return (sin_t * c, sin_t * s, cos_t)


@nb.njit(**JIT)
def sample_normal(dist, wo, ax, ay, u1, u2):
    """Sample a microfacet normal for view direction wo: visible normals (GGX, Beckmann) or D(m)(n.m)."""
    if dist == R.DIST_GGX:
        return ggx_sample_visible(wo, ax, ay, u1, u2)
    if dist == R.DIST_BECKMANN:
        return beckmann_sample_visible(wo, ax, ay, u1, u2)
    return blinn_phong_sample(ax, u1, u2)


@nb.njit(**JIT)
def reflected_pdf(dist, wo, wi, ax, ay):
    """Solid-angle pdf of wi = reflect(wo, m) when m comes from :func:`sample_normal`."""
    hx, hy, hz = wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]
    n2 = hx * hx + hy * hy + hz * hz
    if n2 <= 1e-30 or wo[2] <= 0.0 or wi[2] <= 0.0:
        return 0.0
    inv = 1.0 / math.sqrt(n2)
    m = (hx * inv, hy * inv, hz * inv)
    cos_om = wo[0] * m[0] + wo[1] * m[1] + wo[2] * m[2]
    if cos_om <= 0.0:
        return 0.0
    d = distribution_d(dist, m, ax, ay)
    if dist == R.DIST_BLINN_PHONG:
        return d * m[2] / (4.0 * cos_om)
    # visible normals: G1(wo) D(m) max(0, wo.m) / wo.z, times the reflection Jacobian 1 / (4 wo.m)
    return d / (1.0 + smith_lambda(dist, wo, ax, ay)) / (4.0 * max(wo[2], MIN_COS))


@nb.njit(**JIT)
def reflect(w, m):
    """Reflect w about the unit normal m: 2 (w.m) m - w."""
    c = 2.0 * (w[0] * m[0] + w[1] * m[1] + w[2] * m[2])
    return (c * m[0] - w[0], c * m[1] - w[1], c * m[2] - w[2])


@nb.njit(**JIT)
def half_vector(wi, wo):
    """Unit (wi + wo), or (0, 0, 1) where wi = -wo."""
    hx, hy, hz = wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]
    n2 = hx * hx + hy * hy + hz * hz
    if n2 <= 1e-30:
        return (0.0, 0.0, 1.0)
    inv = 1.0 / math.sqrt(n2)
    return (hx * inv, hy * inv, hz * inv)


@nb.njit(**JIT)
def ggx_correlated_visibility(wi, wo, ax, ay):
    """G / (4 (n.l)(n.v)) for GGX with the height-correlated Smith G, both directions above the horizon.

    With Lambda(w) = (sqrt(1 + (ax^2 x^2 + ay^2 y^2) / z^2) - 1) / 2, the quotient
    1 / ((1 + Lambda(wi) + Lambda(wo)) 4 zi zo) is 1 / (2 (zo sqrt(zi^2 + Ai) + zi sqrt(zo^2 + Ao))),
    Ai = ax^2 xi^2 + ay^2 yi^2: one division instead of four (the form Filament evaluates).
    """
    a_i = wi[0] * wi[0] * ax * ax + wi[1] * wi[1] * ay * ay
    a_o = wo[0] * wo[0] * ax * ax + wo[1] * wo[1] * ay * ay
    s = wo[2] * math.sqrt(wi[2] * wi[2] + a_i) + wi[2] * math.sqrt(wo[2] * wo[2] + a_o)
    return 0.5 / max(s, 1e-300)


@branches_on_ids
@nb.njit(**JIT)
def visibility(shadow, dist, wi, wo, m, ax, ay):
    """G(wi, wo, m) / (4 (n.l)(n.v)), the shadowing-masking term with the cosines of the microfacet BRDF,
    for wi, wo above the horizon and m their half vector. GGX with the height-correlated G takes the
    one-division form :func:`ggx_correlated_visibility`, the others :func:`shadowing_g`."""
    if dist == R.DIST_GGX and shadow == R.SHADOW_SMITH_CORRELATED:
        return ggx_correlated_visibility(wi, wo, ax, ay)
    g = shadowing_g(shadow, dist, wi, wo, m, ax, ay)
    return g / max(4.0 * wi[2] * wo[2], 1e-300)  # the product underflows below z ~ 1e-154


@branches_on_ids
@nb.njit(**JIT)
def single_scatter_scalar(dist, shadow, wi, wo, ax, ay):
    """D G / (4 (n.l)(n.v)) and the half vector: the microfacet BRDF without its Fresnel factor."""
    if wi[2] <= 0.0 or wo[2] <= 0.0:
        return 0.0, (0.0, 0.0, 1.0)
    m = half_vector(wi, wo)
    d = distribution_d(dist, m, ax, ay)
    if d <= 0.0:
        return 0.0, m
    return d * visibility(shadow, dist, wi, wo, m, ax, ay), m
