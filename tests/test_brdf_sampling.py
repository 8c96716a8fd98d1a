"""Importance sampling of every BRDF that samples: chi-square goodness of fit of ``sample`` against
``pdf``, weights equal to f cos / pdf, and the pdf's mass over the sphere.

The chi-square test follows the recipe of Mitsuba 3 / pbrt-v4: draw N directions with ``sample``,
histogram them on a (cos theta, phi) grid over the whole sphere, integrate ``pdf`` over every cell by
Gauss-Legendre quadrature for the expected counts, pool the cells expecting fewer than 5 samples, and
add one cell for "no direction produced" (pdf 0: the lobe reflected below the horizon), whose expected
count is N (1 - integral of the pdf). The p-values carry a Sidak correction for the number of tests.
"""

from __future__ import annotations

import zlib

import numba as nb
import numpy as np
import pytest
from scipy import stats

from shadelab.brdf import batch, from_spec
from shadelab.brdf.sampling import unit_circle

N_SAMPLES = 1_000_000
N_CHECK = 100_000  # samples whose weight and pdf are checked against eval and pdf
N_COS = 40  # cells in cos(theta) over [-1, 1]
N_PHI = 40  # cells in phi over [0, 2 pi)
QUAD = 16  # Gauss-Legendre nodes per cell and axis
SIGNIFICANCE = 0.01

SPECS = {
    "lambert": {"brdf": "lambert", "albedo": [0.7, 0.5, 0.3]},
    "phong": {"brdf": "phong", "kd": 0.3, "ks": 0.6, "exponent": 20},
    "phong-normalized": {"brdf": "phong", "kd": 0.3, "ks": 0.6, "exponent": 20, "normalized": True},
    "blinn-phong": {"brdf": "blinn-phong", "kd": 0.2, "ks": 0.7, "exponent": 30},
    "blinn-phong-normalized": {
        "brdf": "blinn-phong",
        "kd": 0.2,
        "ks": 0.7,
        "exponent": 30,
        "normalized": True,
    },
    "ggx": {"brdf": "microfacet", "distribution": "ggx", "alpha": 0.3},
    "ggx-aniso": {"brdf": "microfacet", "distribution": "ggx", "alpha_u": 0.15, "alpha_v": 0.5},
    "beckmann": {"brdf": "microfacet", "distribution": "beckmann", "alpha": 0.3},
    "beckmann-aniso": {"brdf": "microfacet", "distribution": "beckmann", "alpha_u": 0.5, "alpha_v": 0.2},
    "microfacet-blinn-phong": {"brdf": "microfacet", "distribution": "blinn-phong", "alpha": 0.3},
    "ggx-multiscatter": {"brdf": "microfacet", "alpha": 0.6, "multiscatter": True, "fresnel": "gold"},
    "ggx-aniso-multiscatter": {"brdf": "microfacet", "alpha_u": 0.8, "alpha_v": 0.3, "multiscatter": True},
    "beckmann-multiscatter": {
        "brdf": "microfacet",
        "distribution": "beckmann",
        "alpha": 0.7,
        "multiscatter": True,
    },
    "beckmann-aniso-multiscatter": {
        "brdf": "microfacet",
        "distribution": "beckmann",
        "alpha_u": 0.3,
        "alpha_v": 0.9,
        "multiscatter": True,
    },
    "plastic": {"brdf": "plastic", "albedo": [0.6, 0.3, 0.2], "alpha": 0.2, "eta": 1.5},
    "plastic-beckmann": {"brdf": "plastic", "albedo": 0.4, "distribution": "beckmann", "alpha": 0.4},
    "metallic-roughness-dielectric": {
        "brdf": "metallic-roughness",
        "base_color": [0.8, 0.4, 0.2],
        "roughness": 0.6,
    },
    "metallic-roughness-metal": {
        "brdf": "metallic-roughness",
        "base_color": 0.9,
        "metallic": 1.0,
        "roughness": 0.5,
    },
    "metallic-roughness-mixed": {
        "brdf": "metallic-roughness",
        "base_color": 0.5,
        "metallic": 0.5,
        "roughness": 0.8,
        "reflectance": 0.8,
    },
}
VIEW_COSINES = (1.0, 0.5, 0.06)  # normal incidence .. near grazing (86.6 degrees)
VIEW_PHI = 0.7  # off the tangent axes, so that anisotropy shows

CASES = [(name, mu) for name in SPECS for mu in VIEW_COSINES] + [("measured", mu) for mu in (0.5, 0.06)]
SIDAK_LEVEL = 1.0 - (1.0 - SIGNIFICANCE) ** (1.0 / len(CASES))


def view_direction(mu: float) -> np.ndarray:
    """wo (3,) at cosine mu and azimuth VIEW_PHI, local frame."""
    s = np.sqrt(max(0.0, 1.0 - mu * mu))
    return np.array([s * np.cos(VIEW_PHI), s * np.sin(VIEW_PHI), mu])


@nb.njit(cache=True)
def _histogram(wi, pdf, n_cos, n_phi, counts, no_sample):
    """counts (n_cos, n_phi) += samples with pdf > 0 by cell; no_sample[0] += samples with pdf == 0."""
    two_pi = 2.0 * np.pi
    for k in range(wi.shape[0]):
        if not pdf[k] > 0.0:
            no_sample[0] += 1
            continue
        z = min(max(wi[k, 2], -1.0), 1.0)
        i = min(int((z + 1.0) * 0.5 * n_cos), n_cos - 1)
        phi = np.arctan2(wi[k, 1], wi[k, 0])
        if phi < 0.0:
            phi += two_pi
        j = min(int(phi / two_pi * n_phi), n_phi - 1)
        counts[i, j] += 1


def _cell_quadrature() -> tuple[np.ndarray, np.ndarray]:
    """Quadrature directions (N_COS, N_PHI, QUAD*QUAD, 3) and weights (N_COS, N_PHI, QUAD*QUAD) in sr."""
    x, w = np.polynomial.legendre.leggauss(QUAD)
    dz = 2.0 / N_COS
    dphi = 2.0 * np.pi / N_PHI
    z = -1.0 + (np.arange(N_COS)[:, None] + 0.5 * (x[None, :] + 1.0)) * dz  # (N_COS, QUAD)
    phi = (np.arange(N_PHI)[:, None] + 0.5 * (x[None, :] + 1.0)) * dphi  # (N_PHI, QUAD)
    zz = z[:, None, :, None]
    pp = phi[None, :, None, :]
    s = np.sqrt(np.maximum(0.0, 1.0 - zz * zz))
    dirs = np.stack(np.broadcast_arrays(s * np.cos(pp), s * np.sin(pp), zz), axis=-1)
    weights = (w[:, None] * w[None, :]) * (0.25 * dz * dphi)
    dirs = dirs.reshape(N_COS, N_PHI, QUAD * QUAD, 3)
    return dirs, np.broadcast_to(weights.reshape(-1), (N_COS, N_PHI, QUAD * QUAD))


QUAD_DIRS, QUAD_WEIGHTS = _cell_quadrature()


def expected_probabilities(brdf, wo: np.ndarray) -> np.ndarray:
    """Integral of brdf.pdf(wo, .) over every (cos theta, phi) cell: (N_COS, N_PHI)."""
    wi = np.ascontiguousarray(QUAD_DIRS.reshape(-1, 3))
    wo_all = np.ascontiguousarray(np.broadcast_to(wo, wi.shape))
    pdf = np.empty(wi.shape[0])
    batch.pdf_batch(brdf.record, brdf._blob(), wo_all, wi, pdf)
    return (pdf.reshape(QUAD_WEIGHTS.shape) * QUAD_WEIGHTS).sum(axis=-1)


def chi2_pvalue(observed: np.ndarray, expected: np.ndarray) -> float:
    """Pearson chi-square p-value, cells expecting < 5 pooled (the pool joins the smallest cell if < 5)."""
    observed = observed.ravel().astype(np.float64)
    expected = expected.ravel()
    small = expected < 5.0
    obs = list(observed[~small])
    exp = list(expected[~small])
    pool_obs, pool_exp = observed[small].sum(), expected[small].sum()
    if pool_exp >= 5.0:
        obs.append(pool_obs)
        exp.append(pool_exp)
    elif exp:
        i = int(np.argmin(exp))
        obs[i] += pool_obs
        exp[i] += pool_exp
    obs, exp = np.array(obs), np.array(exp)
    statistic = float(np.sum((obs - exp) ** 2 / exp))
    return float(stats.chi2.sf(statistic, len(obs) - 1))


@pytest.fixture(scope="module")
def brdfs(merl_grey_file):
    """Every sampled model by case name; "measured" is a synthetic MERL table of a Lambertian (0.5/pi)."""
    out = {name: from_spec(spec) for name, spec in SPECS.items()}
    out["measured"] = from_spec({"brdf": "measured", "file": str(merl_grey_file)})
    return out


def draw(brdf, wo: np.ndarray, n: int, seed: int):
    """n samples of ``brdf.sample`` for one wo: wi (n, 3), weight (n, 3), pdf (n,), wo (n, 3)."""
    rng = np.random.default_rng(seed)
    u = rng.random((n, 2))
    wo_all = np.ascontiguousarray(np.broadcast_to(wo, (n, 3)))
    wi, weight, pdf = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
    batch.sample_batch(brdf.record, brdf._blob(), wo_all, u, wi, weight, pdf)
    return wi, weight, pdf, wo_all


@pytest.mark.parametrize("name,mu", CASES)
def test_sample_matches_pdf(brdfs, name, mu):
    brdf = brdfs[name]
    wo = view_direction(mu)
    wi, weight, pdf, wo_all = draw(brdf, wo, N_SAMPLES, seed=zlib.crc32(f"{name}/{mu}".encode()))

    # 1. chi-square of the histogram against the integrated pdf, plus the "no sample" cell
    counts = np.zeros((N_COS, N_PHI), dtype=np.int64)
    no_sample = np.zeros(1, dtype=np.int64)
    _histogram(wi, pdf, N_COS, N_PHI, counts, no_sample)
    prob = expected_probabilities(brdf, wo)
    mass = prob.sum()
    assert mass <= 1.0 + 1e-3, f"{name}: the pdf integrates to {mass} > 1"
    assert prob[: N_COS // 2].sum() == 0.0, "pdf is nonzero below the horizon"
    assert counts[: N_COS // 2].sum() == 0, "sample returned pdf > 0 below the horizon"
    observed = np.append(counts.ravel(), no_sample[0])
    expected = N_SAMPLES * np.append(prob.ravel(), max(1.0 - mass, 0.0))
    p = chi2_pvalue(observed, expected)
    assert p > SIDAK_LEVEL, f"{name} at mu_o={mu}: chi-square p = {p:.3g} <= {SIDAK_LEVEL:.3g}"

    # 2. the pdf's mass is 1 minus the fraction of samples that fell below the horizon
    lost = no_sample[0] / N_SAMPLES
    assert abs(mass - (1.0 - lost)) < 5.0 * np.sqrt(max(lost, 1e-6) / N_SAMPLES) + 2e-4

    # 3. weight = f cos / pdf, and pdf() agrees with the pdf sample() returned
    #    (on the first N_CHECK samples)
    wi, weight, pdf, wo_all = wi[:N_CHECK], weight[:N_CHECK], pdf[:N_CHECK], wo_all[:N_CHECK]
    ok = pdf > 0.0
    f = np.empty_like(wi)
    batch.eval_batch(brdf.record, brdf._blob(), np.ascontiguousarray(wi), wo_all, f)
    np.testing.assert_allclose(
        weight[ok] * pdf[ok, None], f[ok] * wi[ok, 2:3], rtol=1e-6, atol=1e-12, err_msg=f"{name}: weight"
    )
    assert np.all(weight[~ok] == 0.0)
    pdf_again = np.empty(N_CHECK)
    batch.pdf_batch(brdf.record, brdf._blob(), wo_all, np.ascontiguousarray(wi), pdf_again)
    np.testing.assert_allclose(pdf_again[ok], pdf[ok], rtol=1e-9, err_msg=f"{name}: pdf")


def test_chi2_detects_a_wrong_pdf(brdfs):
    """The test has power: GGX samples judged against the pdf of a rougher GGX fail."""
    wo = view_direction(0.5)
    wi, _w, pdf, _ = draw(brdfs["ggx"], wo, N_SAMPLES, seed=7)
    counts = np.zeros((N_COS, N_PHI), dtype=np.int64)
    no_sample = np.zeros(1, dtype=np.int64)
    _histogram(wi, pdf, N_COS, N_PHI, counts, no_sample)
    wrong = expected_probabilities(from_spec({"brdf": "microfacet", "alpha": 0.33}), wo)
    observed = np.append(counts.ravel(), no_sample[0])
    expected = N_SAMPLES * np.append(wrong.ravel(), max(1.0 - wrong.sum(), 0.0))
    assert chi2_pvalue(observed, expected) < 1e-6


@pytest.mark.parametrize(
    "spec,f0",
    [
        ({"brdf": "mirror", "fresnel": "gold"}, [1.00, 0.71, 0.29]),
        (
            {"brdf": "microfacet", "alpha": 1e-4, "fresnel": {"type": "schlick", "f0": [0.9, 0.5, 0.1]}},
            [0.9, 0.5, 0.1],
        ),
    ],
)
def test_delta_lobes_sample_the_mirror_direction(spec, f0):
    """Mirror (and a microfacet below ALPHA_MIN): wi = reflection of wo, pdf 1, weight F, eval = pdf = 0."""
    brdf = from_spec(spec)
    assert brdf.is_delta
    wo = view_direction(0.5)
    wi, weight, pdf = brdf.sample(wo, [0.3, 0.6])
    np.testing.assert_allclose(wi, [-wo[0], -wo[1], wo[2]])
    assert pdf == 1.0
    f0 = np.array(f0)
    np.testing.assert_allclose(weight, f0 + (1 - f0) * 0.5**5, rtol=1e-12)
    assert np.all(brdf.eval(wi, wo) == 0.0) and brdf.pdf(wo, wi) == 0.0


@nb.njit(cache=True)
def _unit_circle_values(u):
    out = np.empty((u.size, 2))
    for i in range(u.size):
        out[i, 0], out[i, 1] = unit_circle(u[i])
    return out


def test_unit_circle_is_cos_and_sin_of_a_turn_to_3e16():
    """The warps' azimuth polynomial against cos / sin of 2 pi u in extended precision, over random
    turns and the quadrant and octant boundaries, where its folding changes branch."""
    rng = np.random.default_rng(21)
    edges = np.arange(9) / 8.0
    u = np.concatenate([rng.random(200_000), edges[:-1], np.nextafter(edges[1:], 0.0), edges[1:-1] + 1e-17])
    values = _unit_circle_values(u)
    two_pi = 2 * np.arccos(np.longdouble(-1))
    exact = np.stack([np.cos(two_pi * u.astype(np.longdouble)), np.sin(two_pi * u.astype(np.longdouble))], 1)
    assert float(np.abs(values - exact).max()) < 3e-16
    np.testing.assert_array_equal(
        values[200_000:200_008:2], [[1, 0], [0, 1], [-1, 0], [0, -1]]
    )  # exact quarter turns
