"""Physical properties over random parameters and directions (hypothesis): reciprocity, energy bounds,
Kulla-Conty energy compensation, and finite values at every degenerate input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shadelab.brdf import batch, from_spec, kernels
from shadelab.brdf import record as R

# derandomized: CI draws the same examples every run, so a failure there can be reproduced here
PROPERTY = settings(max_examples=20, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)

unit = st.floats(0.0, 1.0)
rgb = st.lists(unit, min_size=3, max_size=3)
alpha = st.floats(R.ALPHA_MIN, 1.0)
seeds = st.integers(0, 2**32 - 1)
fresnels = st.one_of(
    st.builds(lambda f0: {"type": "schlick", "f0": f0}, rgb),
    st.builds(lambda eta: {"type": "dielectric", "eta": eta}, st.floats(1.01, 3.0)),
    st.builds(
        lambda eta, k: {"type": "conductor", "eta": eta, "k": k},
        st.lists(st.floats(0.05, 3.0), min_size=3, max_size=3),
        st.lists(st.floats(0.0, 5.0), min_size=3, max_size=3),
    ),
    st.sampled_from(["gold", "copper", "water", "diamond"]),
)


@st.composite
def roughness(draw, anisotropic_ok=True):
    """distribution + alpha or alpha_u/alpha_v + shadowing keys."""
    dist = draw(st.sampled_from(["ggx", "beckmann", "blinn-phong"]))
    out = {"distribution": dist, "shadowing": draw(st.sampled_from(list_shadowing()))}
    if dist != "blinn-phong" and anisotropic_ok and draw(st.booleans()):
        out["alpha_u"], out["alpha_v"] = draw(alpha), draw(alpha)
    else:
        out["alpha"] = draw(alpha)
    return out


def list_shadowing():
    return ["smith-correlated", "smith-separable", "cook-torrance", "schlick"]


@st.composite
def reciprocal_specs(draw):
    """A spec of a model that claims reciprocity."""
    kind = draw(
        st.sampled_from(["lambert", "phong", "blinn-phong", "microfacet", "plastic", "metallic-roughness"])
    )
    if kind == "lambert":
        return {"brdf": "lambert", "albedo": draw(rgb)}
    if kind in ("phong", "blinn-phong"):
        return {
            "brdf": kind,
            "kd": draw(rgb),
            "ks": draw(rgb),
            "exponent": draw(st.floats(0.0, 500.0)),
            "normalized": True,
        }
    if kind == "microfacet":
        return {
            "brdf": "microfacet",
            **draw(roughness()),
            "fresnel": draw(fresnels),
            "multiscatter": draw(st.booleans()),
        }
    if kind == "plastic":
        return {
            "brdf": "plastic",
            "albedo": draw(rgb),
            "eta": draw(st.floats(1.01, 2.5)),
            **draw(roughness()),
        }
    return {
        "brdf": "metallic-roughness",
        "base_color": draw(rgb),
        "metallic": draw(unit),
        "roughness": draw(unit),
        "reflectance": draw(unit),
    }


def random_directions(rng, n: int) -> np.ndarray:
    """(n, 3) unit vectors on the upper hemisphere, denser near the horizon and the normal."""
    z = rng.random(n)
    z[: n // 8] = 1.0 - z[: n // 8] * 1e-3
    z[n // 8 : n // 4] *= 1e-2
    z = np.clip(z, 1e-6, 1.0)
    phi = rng.random(n) * 2 * np.pi
    s = np.sqrt(1 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=-1)


def eval_pairs(brdf, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    out = np.empty(wi.shape)
    batch.eval_batch(brdf.record, brdf._blob(), np.ascontiguousarray(wi), np.ascontiguousarray(wo), out)
    return out


# ------------------------------------------------------------------------------------------- reciprocity


@PROPERTY
@given(spec=reciprocal_specs(), seed=seeds)
def test_reciprocity(spec, seed):
    brdf = from_spec(spec)
    rng = np.random.default_rng(seed)
    wi, wo = random_directions(rng, 300), random_directions(rng, 300)
    a, b = eval_pairs(brdf, wi, wo), eval_pairs(brdf, wo, wi)
    np.testing.assert_allclose(a, b, rtol=1e-7, atol=1e-12, err_msg=str(spec))


def test_classic_phong_is_not_reciprocal():
    """The lecture's classic Phong divides the highlight by (s.n): swapping wi and wo changes f."""
    for name in ("phong", "blinn-phong"):
        brdf = from_spec({"brdf": name, "kd": 0.1, "ks": 0.8, "exponent": 10})
        rng = np.random.default_rng(3)
        wi, wo = random_directions(rng, 2000), random_directions(rng, 2000)
        a, b = eval_pairs(brdf, wi, wo)[:, 0], eval_pairs(brdf, wo, wi)[:, 0]
        relative = np.abs(a - b) / np.maximum(np.maximum(a, b), 1e-300)
        assert relative.max() > 0.1
        # a concrete pair: highlight geometry with different elevations
        wi1, wo1 = np.array([0.0, 0.6, 0.8]), np.array([0.0, -0.8, 0.6])
        f1, f2 = brdf.eval(wi1, wo1)[0], brdf.eval(wo1, wi1)[0]
        assert abs(f1 - f2) / max(f1, f2) > 0.1


# ---------------------------------------------------------------------------------------- energy bounds


def albedo_by_sampling(
    brdf, mu: float, n: int, seed: int, phi: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Directional albedo E(mu) = int f cos dwi by the model's own sampling: (mean (3,), std error (3,)).
    phi : the view azimuth (radians), random when None."""
    rng = np.random.default_rng(seed)
    if phi is None:
        phi = rng.random() * 2 * np.pi
    s = np.sqrt(max(0.0, 1 - mu * mu))
    wo = np.ascontiguousarray(np.broadcast_to([s * np.cos(phi), s * np.sin(phi), mu], (n, 3)))
    u = rng.random((n, 2))
    wi, weight, pdf = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
    batch.sample_batch(brdf.record, brdf._blob(), wo, u, wi, weight, pdf)
    return weight.mean(axis=0), weight.std(axis=0) / np.sqrt(n)


def albedo_uniform(brdf, mu: float, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """E(mu) by uniform hemisphere sampling, 2 pi mean(f cos): (mean (3,), std error (3,))."""
    rng = np.random.default_rng(seed)
    z = rng.random(n)
    phi = rng.random(n) * 2 * np.pi
    s = np.sqrt(1 - z * z)
    wi = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=-1)
    wo = np.broadcast_to([np.sqrt(max(0.0, 1 - mu * mu)), 0.0, mu], (n, 3))
    g = eval_pairs(brdf, wi, wo) * z[:, None] * (2 * np.pi)
    return g.mean(axis=0), g.std(axis=0) / np.sqrt(n)


def assert_albedo_at_most_one(brdf, mus, n=20000, seed=0, slack=0.0):
    for k, mu in enumerate(mus):
        e, se = albedo_by_sampling(brdf, mu, n, seed + k)
        assert np.all(e <= 1.0 + slack + 5 * se + 2e-3), f"{brdf!r}: E({mu}) = {e} (+- {se})"


@st.composite
def energy_conserving_specs(draw):
    kind = draw(st.sampled_from(["lambert", "phong", "microfacet", "plastic", "metallic-roughness"]))
    if kind == "lambert":
        return {"brdf": "lambert", "albedo": draw(rgb)}
    if kind == "phong":
        kd = np.array(draw(rgb))
        ks = np.array(draw(rgb)) * (1.0 - kd)  # kd + ks <= 1
        return {
            "brdf": "phong",
            "kd": kd.tolist(),
            "ks": ks.tolist(),
            "exponent": draw(st.floats(0, 300)),
            "normalized": True,
        }
    if kind == "microfacet":
        rough = draw(roughness())
        if rough["distribution"] == "blinn-phong":  # see test_blinn_phong_distribution_energy
            rough["alpha"] = min(rough["alpha"], 0.2)
        if rough["shadowing"] == "schlick":
            rough["shadowing"] = "smith-separable"
        # anisotropic lobes: the compensation conserves energy over the azimuth, not per direction (see
        # test_anisotropic_multiscatter_conserves_energy_over_the_azimuth)
        multiscatter = "alpha" in rough and draw(st.booleans())
        return {"brdf": "microfacet", **rough, "fresnel": draw(fresnels), "multiscatter": multiscatter}
    if kind == "plastic":
        return {
            "brdf": "plastic",
            "albedo": draw(rgb),
            "eta": draw(st.floats(1.01, 2.5)),
            **draw(roughness()),
        }
    # metallic-roughness conserves energy as a metal; see test_metallic_roughness_dielectric_energy
    return {"brdf": "metallic-roughness", "base_color": draw(rgb), "metallic": 1.0, "roughness": draw(unit)}


@PROPERTY
@given(spec=energy_conserving_specs(), mus=st.lists(st.floats(0.02, 1.0), min_size=2, max_size=2), seed=seeds)
def test_energy_conserving_models_reflect_at_most_the_incident_light(spec, mus, seed):
    # plastic: E(mu) of a near-smooth coat is tabulated coarsely at grazing: +2.3% (alpha 0.01, 88 deg)
    slack = 0.03 if spec["brdf"] == "plastic" else 0.0
    assert_albedo_at_most_one(from_spec(spec), mus, seed=seed % 1000, slack=slack)


def test_anisotropic_multiscatter_conserves_energy_over_the_azimuth():
    """Kulla-Conty's table E(mu) is one-dimensional: for an anisotropic lobe it holds the azimuth average,
    so a white conductor reflects all the light averaged over the view azimuth (and, isotropic, in every
    direction), but along the rough axis more and along the smooth one less (measured: up to +5.8% and
    -7.8% at mu = 0.5 for alpha = (1, 0.25)). A table in (mu, phi) would need 32 more record slots."""
    white = {"type": "schlick", "f0": [1.0, 1.0, 1.0]}
    spec = {"brdf": "microfacet", "distribution": "ggx", "shadowing": "smith-correlated", "fresnel": white}
    phis = (np.arange(8) + 0.5) * (np.pi / 2) / 8
    isotropic = from_spec({**spec, "alpha": 0.5, "multiscatter": True})
    aniso = from_spec({**spec, "alpha_u": 1.0, "alpha_v": 0.25, "multiscatter": True})
    single = from_spec({**spec, "alpha_u": 1.0, "alpha_v": 0.25, "multiscatter": False})

    def red_albedo(brdf, mu):  # over the azimuths phis, 100k samples each
        return np.array([albedo_by_sampling(brdf, mu, 100_000, 0, phi)[0][0] for phi in phis])

    for mu in (0.9, 0.5):
        np.testing.assert_allclose(red_albedo(isotropic, mu), 1.0, atol=0.01)
        e = red_albedo(aniso, mu)
        assert abs(e.mean() - 1.0) < 0.01
        assert e[0] > e[-1] and e.max() < 1.07 and e.min() > 0.9  # brighter looking along the rough axis
        assert red_albedo(single, mu).mean() < e.mean() - 0.03


def test_classic_phong_reflects_more_than_it_receives():
    brdf = from_spec({"brdf": "phong", "kd": 0.8, "ks": 0.0})
    for mu in (1.0, 0.5, 0.1):
        e, _ = albedo_by_sampling(brdf, mu, 20000, 0)
        assert np.all(e > 1.0)
        np.testing.assert_allclose(e, 0.8 * np.pi, rtol=1e-9)  # f = kd, not kd / pi


def test_normalized_blinn_phong_is_within_eight_percent():
    """(e + 8) / (8 pi) is an approximate normalisation: up to 7.5% too bright near e = 10."""
    for exponent in (1.0, 10.0, 100.0):
        brdf = from_spec(
            {"brdf": "blinn-phong", "kd": 0.0, "ks": 1.0, "exponent": exponent, "normalized": True}
        )
        assert_albedo_at_most_one(brdf, (1.0, 0.5, 0.1), n=100000, slack=0.08)


def test_normalized_blinn_phong_conserves_energy():
    """The exact normalisation: ks (n.h)^e reflects exactly ks at normal incidence, at most ks elsewhere."""
    for exponent in (2.0, 10.0, 100.0):
        brdf = from_spec(
            {"brdf": "blinn-phong", "kd": 0.0, "ks": 1.0, "exponent": exponent, "normalized": True}
        )
        assert_albedo_at_most_one(brdf, (1.0, 0.5, 0.1), n=100000)
        e1, se1 = albedo_by_sampling(brdf, 1.0, 200000, 5)
        assert e1[0] == pytest.approx(1.0, abs=5 * se1[0] + 2e-3)


def test_blinn_phong_distribution_energy():
    """Beckmann's Lambda alone gave albedo 1.57 here; the tabulated exact masking keeps it <= 1."""
    brdf = from_spec(
        {"brdf": "microfacet", "distribution": "blinn-phong", "alpha": 1.0, "fresnel": {"type": "none"}}
    )
    assert_albedo_at_most_one(brdf, (0.1,), n=100000)


def test_metallic_roughness_dielectric_energy():
    """The diffuse base is weighted by the energy the dielectric coat lets through (1.29 with 1 - F(v.h))."""
    for roughness in (0.0, 0.3, 0.6):
        spec = {"brdf": "metallic-roughness", "base_color": 1.0, "metallic": 0.0, "roughness": roughness}
        assert_albedo_at_most_one(from_spec(spec), (0.03, 0.1, 0.5, 1.0), n=100000)


# ----------------------------------------------------------------------------------------- Kulla-Conty

WHITE_GGX = {"brdf": "microfacet", "distribution": "ggx", "alpha": 1.0, "fresnel": {"type": "none"}}
FURNACE_MUS = np.linspace(0.05, 1.0, 8)


def test_white_ggx_average_albedo_without_multiscatter():
    brdf = from_spec(WHITE_GGX)
    assert brdf.record[R.EAVG] == pytest.approx(0.41, abs=0.01)
    # 2 int E(mu) mu dmu, recomputed by Monte Carlo at 16 midpoints
    mus = (np.arange(16) + 0.5) / 16
    e = np.array([albedo_by_sampling(brdf, mu, 50000, 10 + i)[0][0] for i, mu in enumerate(mus)])
    assert 2 * np.mean(e * mus) == pytest.approx(brdf.record[R.EAVG], abs=0.01)
    # at normal view, D = 1/pi and G = 2 mu_i / (1 + mu_i), so E(1) = int_0^1 mu / (1 + mu) dmu = 1 - ln 2
    e1, se1 = albedo_by_sampling(brdf, 1.0, 200000, 3)
    assert e1[0] == pytest.approx(1.0 - np.log(2.0), abs=5 * se1[0])
    assert np.all(e < 0.95)


@pytest.mark.parametrize(
    "spec", [WHITE_GGX, {**WHITE_GGX, "alpha": 0.5}, {**WHITE_GGX, "distribution": "beckmann"}]
)
def test_white_furnace_with_multiscatter(spec):
    brdf = from_spec({**spec, "multiscatter": True})
    for i, mu in enumerate(FURNACE_MUS):
        for estimator in (albedo_by_sampling, albedo_uniform):
            e, se = estimator(brdf, mu, 200000, 100 + i)
            assert se[0] < 0.005
            assert 0.98 <= e[0] <= 1.02, f"{estimator.__name__}: E({mu:.3f}) = {e[0]:.4f}"


# -------------------------------------------------------------------------------------- finite values


def every_model(merl_file) -> list[dict]:
    specs = [
        {"brdf": "lambert"},
        {"brdf": "phong", "exponent": 0.0},
        {"brdf": "phong", "exponent": 1000.0, "normalized": True},
        {"brdf": "blinn-phong", "exponent": 1000.0},
        {"brdf": "blinn-phong", "exponent": 0.0, "normalized": True},
        {"brdf": "mirror", "fresnel": "gold"},
        {"brdf": "dielectric", "eta": 1.5},
        {"brdf": "measured", "file": str(merl_file)},
    ]
    for a in (R.ALPHA_MIN, 1.0):
        for dist in ("ggx", "beckmann", "blinn-phong"):
            for shadow in list_shadowing():
                specs.append({"brdf": "microfacet", "distribution": dist, "alpha": a, "shadowing": shadow})
            specs.append(
                {
                    "brdf": "microfacet",
                    "distribution": dist,
                    "alpha": a,
                    "multiscatter": True,
                    "fresnel": "gold",
                }
            )
            specs.append({"brdf": "plastic", "distribution": dist, "alpha": a})
        specs.append(
            {
                "brdf": "microfacet",
                "alpha_u": R.ALPHA_MIN,
                "alpha_v": a,
                "fresnel": {"type": "conductor", "eta": 0.2, "k": 3},
            }
        )
        specs.append(
            {
                "brdf": "microfacet",
                "distribution": "beckmann",
                "alpha_u": 1.0,
                "alpha_v": a,
                "multiscatter": True,
            }
        )
    for r in (0.0, 1.0):
        for m in (0.0, 1.0):
            specs.append({"brdf": "metallic-roughness", "roughness": r, "metallic": m})
    return specs


def degenerate_directions() -> np.ndarray:
    raw = [
        (0, 0, 1),
        (0, 0, -1),
        (1, 0, 0),
        (0.6, 0.8, 0),
        (1, 0, 1e-12),
        (1, 0, 1e-300),
        (1e-9, 0, 1),
        (0, 1e-7, 1),
        (1, 0, -1e-12),
        (0.3, 0.4, -0.866),
        (0.5, 0.5, 0.7),
        (-0.5, -0.5, 0.7),
        (0.999, 0.0, 0.0447),
    ]
    d = np.array(raw, dtype=float)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


EDGE_U = np.array([[0.0, 0.0], [0.0, 1 - 1e-16], [1 - 1e-16, 0.0], [1 - 1e-16, 1 - 1e-16], [0.5, 0.5]])


def test_no_nan_or_inf_anywhere(merl_grey_file):
    dirs = degenerate_directions()
    n = len(dirs)
    wi = np.concatenate([np.repeat(dirs, n, axis=0), dirs, -dirs])  # all pairs, then wi = wo, wi = -wo
    wo = np.concatenate([np.tile(dirs, (n, 1)), dirs, dirs])
    so = np.repeat(dirs, len(EDGE_U), axis=0)
    su = np.tile(EDGE_U, (n, 1))
    for spec in every_model(merl_grey_file):
        brdf = from_spec(spec)
        f = brdf.eval(wi, wo)
        p = brdf.pdf(wo, wi)
        s_wi, s_w, s_p = brdf.sample(so, su)
        for what, arr in (
            ("eval", f),
            ("pdf", p),
            ("sample wi", s_wi),
            ("sample weight", s_w),
            ("sample pdf", s_p),
        ):
            assert np.all(np.isfinite(arr)), f"{spec}: {what} not finite"
        assert np.all(f >= 0.0) and np.all(p >= 0.0) and np.all(s_w >= 0.0) and np.all(s_p >= 0.0), spec
        produced = s_p > 0
        np.testing.assert_allclose(np.linalg.norm(s_wi[produced], axis=1), 1.0, atol=1e-6, err_msg=str(spec))
        assert np.all(np.isfinite(brdf.record)), spec


# ------------------------------------------------------------------------ ambient table and batch paths


@pytest.mark.parametrize(
    "spec",
    [
        {"brdf": "microfacet", "alpha": 0.4, "fresnel": "copper"},
        {"brdf": "microfacet", "alpha": 0.7, "multiscatter": True, "fresnel": "gold"},
        {"brdf": "plastic", "albedo": [0.7, 0.2, 0.1], "alpha": 0.2},
        {"brdf": "metallic-roughness", "base_color": [0.9, 0.5, 0.2], "roughness": 0.5},
    ],
)
def test_ambient_is_the_directional_albedo(spec):
    """brdf_ambient reads the tabulated E(mu) of the whole BRDF: it matches a Monte Carlo estimate."""
    brdf = from_spec(spec)
    for mu in (0.9, 0.5, 0.2):
        e, se = albedo_by_sampling(brdf, mu, 100000, 42)
        ambient = np.array(kernels.brdf_ambient(brdf.record, brdf._blob(), mu))
        np.testing.assert_allclose(ambient, e, rtol=0.03, atol=5 * se.max() + 2e-3, err_msg=str(spec))
    lam = from_spec({"brdf": "lambert", "albedo": [0.3, 0.6, 0.9]})
    np.testing.assert_allclose(kernels.brdf_ambient(lam.record, lam._blob(), 0.4), [0.3, 0.6, 0.9], rtol=1e-9)
    phong = from_spec({"brdf": "phong", "kd": 0.4, "ka": 0.1})
    assert kernels.brdf_ambient(phong.record, phong._blob(), 0.4) == (0.1, 0.1, 0.1)


def test_albedo_is_the_directional_albedo_also_where_ambient_is_ka():
    """brdf_albedo is E(mu) for every model, Phong with its own ka included (where brdf_ambient is ka)."""
    phong = from_spec({"brdf": "blinn-phong", "kd": 0.5, "ks": 0.3, "exponent": 20.0, "ka": 0.05})
    for mu in (0.9, 0.4):
        e, se = albedo_by_sampling(phong, mu, 100000, 7)
        albedo = np.array(kernels.brdf_albedo(phong.record, phong._blob(), mu))
        np.testing.assert_allclose(albedo, e, rtol=0.03, atol=5 * se.max() + 2e-3)
        assert kernels.brdf_ambient(phong.record, phong._blob(), mu) == (0.05, 0.05, 0.05)
    plastic = from_spec({"brdf": "plastic", "albedo": [0.7, 0.2, 0.1]})
    assert kernels.brdf_albedo(plastic.record, plastic._blob(), 0.3) == kernels.brdf_ambient(
        plastic.record, plastic._blob(), 0.3
    )


@pytest.mark.parametrize(
    "name", ["lambert", "phong", "microfacet", "plastic", "metallic-roughness", "mirror", "dielectric"]
)
def test_only_models_flagged_transmits_sample_through_the_surface(name):
    """A model's TRANSMITS flag says what its sampling does: directions below the surface for wo above it."""
    brdf = from_spec({"brdf": name})
    rng = np.random.default_rng(3)
    wo = random_directions(rng, 4000)
    wo[:, 2] = np.abs(wo[:, 2]) + 0.05
    wi, weight, pdf = brdf.sample(wo / np.linalg.norm(wo, axis=1, keepdims=True), rng.random((4000, 2)))
    through = (wi[:, 2] < 0.0) & (weight.max(axis=1) > 0.0)
    model = int(brdf.record[R.MODEL])
    assert through.any() == kernels.transmits(model) == bool(R.MODEL_FLAGS[model] & R.TRANSMITS)
    assert len(R.MODEL_FLAGS) == len(R.MODEL_NAMES)


def test_parallel_batch_equals_the_scalar_kernels(merl_grey_file):
    """eval_batch / pdf_batch / sample_batch (prange) give what the scalar kernels give pair by pair."""
    rng = np.random.default_rng(9)
    wi, wo = random_directions(rng, 40), random_directions(rng, 40)
    u = rng.random((40, 2))
    for spec in every_model(merl_grey_file)[::3]:
        brdf = from_spec(spec)
        rec, blob = brdf.record, brdf._blob()
        f, p = brdf.eval(wi, wo), brdf.pdf(wo, wi)
        s_wi, s_w, s_p = brdf.sample(wo, u)
        for k in range(40):
            a, b = tuple(wi[k]), tuple(wo[k])
            np.testing.assert_allclose(
                f[k], kernels.brdf_eval(rec, blob, a, b), rtol=1e-12, err_msg=str(spec)
            )
            assert p[k] == pytest.approx(kernels.brdf_pdf(rec, blob, b, a), rel=1e-12)
            r_wi, r_w, r_p, _delta = kernels.brdf_sample(rec, blob, b, u[k, 0], u[k, 1])
            np.testing.assert_allclose(s_wi[k], r_wi, rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(s_w[k], r_w, rtol=1e-12, atol=1e-15)
            assert s_p[k] == pytest.approx(r_p, rel=1e-12)


def test_the_lambert_vector_loop_equals_the_reference_path():
    """The batch kernel compiled for Lambert (model fixed, vectorised) gives what the dispatching kernel
    gives, over several chunks, with directions above and below the horizon."""
    rng = np.random.default_rng(10)
    n = 3 * batch.CHUNK + 17
    wi, wo = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    brdf = from_spec({"brdf": "lambert", "albedo": [0.2, 0.5, 0.9]})
    fast, ref = np.empty((n, 3)), np.empty((n, 3))
    batch.rows_kernel(batch.eval_batch, brdf.record)(brdf.record, brdf._blob(), wi, wo, fast)
    batch.rows(brdf.record, brdf._blob(), wi.reshape(-1), wo.reshape(-1), ref.reshape(-1))
    np.testing.assert_array_equal(fast, ref)
    lit = (wi[:, 2] > 0) & (wo[:, 2] > 0)
    assert 0.2 < lit.mean() < 0.3
    np.testing.assert_allclose(fast[lit], np.tile([0.2, 0.5, 0.9], (lit.sum(), 1)) / np.pi, rtol=1e-15)
    assert not fast[~lit].any()


def test_cosine_power_by_squaring_matches_pow():
    from shadelab.brdf.phong import MAX_SQUARING_EXPONENT, cosine_power

    rng = np.random.default_rng(11)
    cosines = np.concatenate([rng.random(200), [1.0, 1e-3, 0.5]])
    for e in (0.0, 1.0, 2.0, 7.0, 48.0, 100.0, 1000.0, float(MAX_SQUARING_EXPONENT), 3.5, 48.25, 5000.0):
        got = np.array([cosine_power(c, e) for c in cosines])
        want = cosines**e
        np.testing.assert_allclose(got, want, rtol=max(e, 1.0) * 2.0**-52, atol=1e-300, err_msg=f"e = {e}")


def test_cosine_power_squares_in_the_order_of_the_plain_loop():
    """The fixed-step, branch-free squaring gives bit for bit what the usual loop gives (which stops at
    the exponent's highest bit), for every whole exponent up to the limit."""
    from shadelab.brdf.phong import MAX_SQUARING_EXPONENT, cosine_power

    def plain(c, n):
        result = 1.0
        while n > 0:
            if n & 1:
                result *= c
            c *= c
            n >>= 1
        return result

    rng = np.random.default_rng(12)
    for n in range(MAX_SQUARING_EXPONENT + 1):
        for c in (float(rng.random()), 1.0, 0.999):
            assert cosine_power(c, float(n)) == plain(c, n), (c, n)
