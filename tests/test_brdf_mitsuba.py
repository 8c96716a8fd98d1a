"""Cross-check against an independent implementation: Mitsuba 3's BSDFs (skipped where mitsuba is not
installed). Mitsuba works in float32 and returns f cos(theta_i); its si.wi is our wo."""

from __future__ import annotations

import numpy as np
import pytest

from shadelab.brdf import from_spec

mi = pytest.importorskip("mitsuba")
dr = pytest.importorskip("drjit")

ETA = [0.143, 0.374, 1.442]
K = [3.983, 2.385, 1.603]


@pytest.fixture(scope="module")
def scalar_variant():
    mi.set_variant("scalar_rgb")


def pairs(n: int = 200, seed: int = 5):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(2):
        z = 0.05 + 0.95 * rng.random(n)
        phi = rng.random(n) * 2 * np.pi
        s = np.sqrt(1 - z * z)
        out.append(np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=-1))
    return out


def mitsuba_eval(bsdf_dict: dict, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    bsdf = mi.load_dict(bsdf_dict)
    ctx = mi.BSDFContext()
    si = mi.SurfaceInteraction3f()
    out = np.empty(wi.shape)
    for k in range(wi.shape[0]):
        si.wi = mi.Vector3f(*wo[k])
        out[k] = np.array(bsdf.eval(ctx, si, mi.Vector3f(*wi[k])))
    return out


@pytest.mark.parametrize(
    "distribution,alpha",
    [("ggx", {"alpha": 0.3}), ("beckmann", {"alpha": 0.5}), ("ggx", {"alpha_u": 0.1, "alpha_v": 0.6})],
)
def test_rough_conductor_matches_mitsuba(scalar_variant, distribution, alpha):
    wi, wo = pairs()
    ours = from_spec(
        {
            "brdf": "microfacet",
            "distribution": distribution,
            "shadowing": "smith-separable",  # Mitsuba's roughconductor uses the separable Smith G
            "fresnel": {"type": "conductor", "eta": ETA, "k": K},
            **alpha,
        }
    ).eval(wi, wo)
    theirs = mitsuba_eval(
        {
            "type": "roughconductor",
            "distribution": distribution,
            "eta": {"type": "rgb", "value": ETA},
            "k": {"type": "rgb", "value": K},
            **alpha,
        },
        wi,
        wo,
    )
    # Mitsuba's Beckmann G1 is Walter's rational approximation (<= 1% off); ours is the exact erf form
    rtol = 1e-2 if distribution == "beckmann" else 2e-4
    np.testing.assert_allclose(ours * wi[:, 2:3], theirs, rtol=rtol, atol=1e-6)


def test_diffuse_matches_mitsuba(scalar_variant):
    wi, wo = pairs()
    ours = from_spec({"brdf": "lambert", "albedo": [0.8, 0.6, 0.4]}).eval(wi, wo)
    theirs = mitsuba_eval(
        {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.8, 0.6, 0.4]}}, wi, wo
    )
    np.testing.assert_allclose(ours * wi[:, 2:3], theirs, rtol=1e-5, atol=1e-7)
