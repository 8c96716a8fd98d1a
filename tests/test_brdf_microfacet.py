"""Microfacet theory: the normal distributions normalise, Smith's masking satisfies the projected-area
identity, and every shadowing-masking option stays in [0, 1] and is symmetric."""

from __future__ import annotations

import math

import numba as nb
import numpy as np
import pytest
from scipy import special

from shadelab.brdf import microfacet as M
from shadelab.brdf import record as R

N_THETA = 3000
N_PHI = 360


@nb.njit(cache=True)
def _hemisphere_integral(kind, dist, ax, ay, wo, n_theta, n_phi):
    """Midpoint rule over the upper hemisphere of microfacet normals m (theta uniform, phi uniform).

    kind 0: integral of D(m) (n.m) dm (= 1 for a normalised distribution);
    kind 1: integral of G1(wo, m) max(0, wo.m) D(m) dm (= wo.z, Smith's projected-area identity).
    """
    dtheta = 0.5 * math.pi / n_theta
    dphi = 2.0 * math.pi / n_phi
    total = 0.0
    for i in range(n_theta):
        theta = (i + 0.5) * dtheta
        st = math.sin(theta)
        ct = math.cos(theta)
        row = 0.0
        for j in range(n_phi):
            phi = (j + 0.5) * dphi
            m = (st * math.cos(phi), st * math.sin(phi), ct)
            if dist == R.DIST_GGX:
                d = M.ggx_d(m, ax, ay)
            elif dist == R.DIST_BECKMANN:
                d = M.beckmann_d(m, ax, ay)
            else:
                d = M.blinn_phong_d(m, ax)
            if kind == 0:
                row += d * ct
            else:
                c = wo[0] * m[0] + wo[1] * m[1] + wo[2] * m[2]
                if c > 0.0:
                    row += M.smith_g1(dist, wo, m, ax, ay) * c * d
        total += row * st
    return total * dtheta * dphi


DISTRIBUTIONS = [
    (R.DIST_GGX, 0.05, 0.05),
    (R.DIST_GGX, 0.3, 0.3),
    (R.DIST_GGX, 1.0, 1.0),
    (R.DIST_GGX, 0.1, 0.6),
    (R.DIST_BECKMANN, 0.05, 0.05),
    (R.DIST_BECKMANN, 0.3, 0.3),
    (R.DIST_BECKMANN, 1.0, 1.0),
    (R.DIST_BECKMANN, 0.7, 0.15),
    (R.DIST_BLINN_PHONG, 0.05, 0.05),
    (R.DIST_BLINN_PHONG, 0.4, 0.4),
    (R.DIST_BLINN_PHONG, 1.0, 1.0),
]


@pytest.mark.parametrize("dist,ax,ay", DISTRIBUTIONS)
def test_distribution_normalises(dist, ax, ay):
    total = _hemisphere_integral(0, dist, ax, ay, (0.0, 0.0, 1.0), N_THETA, N_PHI)
    # GGX's heavy tail at alpha 1 reaches the horizon; the midpoint rule still gets 1e-4
    assert total == pytest.approx(1.0, abs=2e-4)


def _direction(theta_deg: float, phi: float = 0.4) -> tuple[float, float, float]:
    t = math.radians(theta_deg)
    return (math.sin(t) * math.cos(phi), math.sin(t) * math.sin(phi), math.cos(t))


@pytest.mark.parametrize(
    "dist,ax,ay", [d for d in DISTRIBUTIONS if d[0] != R.DIST_BLINN_PHONG and d[1] > 0.05]
)
@pytest.mark.parametrize("theta_o", [0.0, 30.0, 60.0, 80.0, 88.0])
def test_smith_projected_area_identity(dist, ax, ay, theta_o):
    """int G1(wo, m) max(0, wo.m) D(m) dm = wo.z: Smith's G1 is exact for GGX and Beckmann."""
    wo = _direction(theta_o)
    got = _hemisphere_integral(1, dist, ax, ay, wo, N_THETA, N_PHI)
    assert got == pytest.approx(wo[2], rel=2e-3, abs=2e-4)


@pytest.mark.parametrize("alpha", [0.1, 0.2, 0.3])
@pytest.mark.parametrize("theta_o", [0.0, 45.0, 75.0, 85.0])
def test_smith_identity_blinn_phong_uses_beckmann_lambda(alpha, theta_o):
    """Blinn-Phong D with Beckmann's Lambda (same alpha) is only approximately consistent: within 3% for
    alpha <= 0.3 up to 85 degrees, but 4% off at alpha 0.5 and 75 degrees, 32% at alpha 0.9."""
    wo = _direction(theta_o)
    got = _hemisphere_integral(1, R.DIST_BLINN_PHONG, alpha, alpha, wo, N_THETA, N_PHI)
    assert got == pytest.approx(wo[2], rel=0.03)


def _random_pairs(n: int, seed: int):
    """n pairs of upper-hemisphere directions (wi, wo), each (n, 3), some near grazing."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(2):
        z = rng.random(n) ** 3  # more weight near the horizon
        z[:10] = [1.0, 1e-6, 1e-3, 0.01, 0.999999, 0.5, 1e-9, 0.2, 0.05, 0.9]
        phi = rng.random(n) * 2 * np.pi
        s = np.sqrt(1 - z * z)
        out.append(np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=-1))
    return out


SHADOWINGS = [R.SHADOW_SMITH_CORRELATED, R.SHADOW_SMITH_SEPARABLE, R.SHADOW_COOK_TORRANCE, R.SHADOW_SCHLICK]


@nb.njit(cache=True)
def _g_values(shadow, dist, wi, wo, ax, ay, out):
    """out[k] = (G(wi, wo, h), G(wo, wi, h), G1(wi, h), G1(wo, h)) for the half vector h of each pair."""
    for k in range(wi.shape[0]):
        a = (wi[k, 0], wi[k, 1], wi[k, 2])
        b = (wo[k, 0], wo[k, 1], wo[k, 2])
        h = M.half_vector(a, b)
        out[k, 0] = M.shadowing_g(shadow, dist, a, b, h, ax, ay)
        out[k, 1] = M.shadowing_g(shadow, dist, b, a, h, ax, ay)
        out[k, 2] = M.smith_g1(dist, a, h, ax, ay)
        out[k, 3] = M.smith_g1(dist, b, h, ax, ay)


@pytest.mark.parametrize("shadow", SHADOWINGS)
@pytest.mark.parametrize(
    "dist,ax,ay", [(R.DIST_GGX, 0.3, 0.3), (R.DIST_GGX, 1.0, 0.2), (R.DIST_BECKMANN, 0.8, 0.8)]
)
def test_shadowing_in_unit_interval_and_symmetric(shadow, dist, ax, ay):
    wi, wo = _random_pairs(20000, seed=shadow * 10 + dist)
    g = np.empty((wi.shape[0], 4))
    _g_values(shadow, dist, wi, wo, ax, ay, g)
    assert np.all(np.isfinite(g))
    assert np.all((g >= 0.0) & (g <= 1.0))
    np.testing.assert_allclose(g[:, 0], g[:, 1], rtol=1e-12)
    assert g[:, 0].max() > 0.9  # not trivially zero
    if shadow == R.SHADOW_SMITH_SEPARABLE:
        np.testing.assert_allclose(g[:, 0], g[:, 2] * g[:, 3], rtol=1e-12)
    if shadow == R.SHADOW_SMITH_CORRELATED:  # height correlation only shadows less than independence
        assert np.all(g[:, 0] >= g[:, 2] * g[:, 3] - 1e-12)
        assert np.all(g[:, 0] <= np.minimum(g[:, 2], g[:, 3]) + 1e-12)


def test_g1_is_one_at_normal_and_falls_toward_grazing():
    for dist in (R.DIST_GGX, R.DIST_BECKMANN):
        n = (0.0, 0.0, 1.0)
        assert M.smith_g1(dist, n, n, 0.5, 0.5) == 1.0
        values = [M.smith_g1(dist, _direction(t, 0.0), n, 0.5, 0.5) for t in (10, 40, 70, 85, 89.9)]
        assert all(0.0 <= v <= 1.0 for v in values)
        assert values == sorted(values, reverse=True) and values[-1] < 0.1
        assert M.smith_g1(dist, _direction(30.0), (0.0, 0.0, -1.0), 0.5, 0.5) == 0.0  # back-facing m


def test_ggx_lambda_closed_form():
    """GGX Lambda = (sqrt(1 + alpha^2 tan^2) - 1) / 2; anisotropic alpha^2 = cos^2 ax^2 + sin^2 ay^2."""
    theta, phi, ax, ay = math.radians(60.0), 0.3, 0.2, 0.7
    a2 = (math.cos(phi) * ax) ** 2 + (math.sin(phi) * ay) ** 2
    expected = 0.5 * (math.sqrt(1.0 + a2 * math.tan(theta) ** 2) - 1.0)
    assert M.ggx_lambda(_direction(60.0, phi), ax, ay) == pytest.approx(expected, rel=1e-12)


def test_ggx_correlated_visibility_is_g_over_4_cosines():
    """The one-division form of GGX's height-correlated G / (4 (n.l)(n.v)) equals the definition."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        wi, wo = (_direction(math.degrees(math.acos(z)), phi) for z, phi in rng.random((2, 2)) * [1.0, 6.28])
        ax, ay = 0.02 + rng.random(2)
        m = M.half_vector(wi, wo)
        g = M.shadowing_g(R.SHADOW_SMITH_CORRELATED, R.DIST_GGX, wi, wo, m, ax, ay)
        want = g / (4.0 * wi[2] * wo[2])
        assert M.ggx_correlated_visibility(wi, wo, ax, ay) == pytest.approx(want, rel=1e-12)


def test_erfinv_matches_scipy():
    xs = np.concatenate([np.linspace(-0.999999, 0.999999, 301), [0.0, 1e-8, -0.5, 0.9999999]])
    got = np.array([M.erfinv(x) for x in xs])
    np.testing.assert_allclose(got, special.erfinv(xs), rtol=1e-9, atol=1e-12)


def test_blinn_phong_exponent_matches_beckmann_alpha():
    assert M.blinn_phong_exponent(1.0) == 0.0
    assert M.blinn_phong_exponent(0.1) == pytest.approx(198.0)
    assert M.blinn_phong_d((0.0, 0.0, 1.0), 0.1) == pytest.approx(200.0 / (2 * math.pi))


def test_blinn_phong_masking_table_matches_its_definition():
    """The shipped correction table equals a fresh computation from Smith's identity (rough rows)."""
    from shadelab.brdf import blinn_phong_table as bpt
    from shadelab.brdf.microfacet import BP_ALPHAS, BP_G1_RATIO, BP_MUS, beckmann_lambda

    for i in (8, 12, 16):  # alpha 0.5, 0.75, 1
        alpha = BP_ALPHAS[i]
        for j in (0, 10, 20, 31):
            mu = BP_MUS[j]
            exact = mu / bpt.projected_area(alpha, mu, 256, 128)
            beckmann = 1.0 / (1.0 + beckmann_lambda((np.sqrt(1 - mu * mu), 0.0, mu), alpha, alpha))
            assert BP_G1_RATIO[i, j] == pytest.approx(exact / beckmann, rel=2e-3)
    assert np.all(BP_G1_RATIO[0] == 1.0) and np.all((BP_G1_RATIO > 0.3) & (BP_G1_RATIO <= 1.0 + 1e-6))
