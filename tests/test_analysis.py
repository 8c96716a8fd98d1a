"""BRDF analysis: spec parsing, reciprocity, white furnace, lit sphere and Fresnel curves."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from shadelab.analysis import directional_albedo, energy_verdict, lit_sphere, reciprocity_error
from shadelab.analysis.energy import AlbedoEstimate
from shadelab.analysis.fresnel_curves import (
    conductor_curve,
    dielectric_curve,
    fresnel_curves,
    preset_fresnel_curves,
    schlick_curve,
)
from shadelab.analysis.specs import SHORTHANDS, build_brdf, load_brdf, parse_spec
from shadelab.analysis.sphere import local_directions, local_directions_reference, sphere_normals
from shadelab.brdf import fresnel, from_spec
from shadelab.errors import ShadelabError

CLASSIC_PHONG = {"brdf": "phong", "kd": 0.8, "ks": 0.2, "exponent": 20.0}
NORMALIZED_PHONG = {**CLASSIC_PHONG, "normalized": True}


# ---------------------------------------------------------------- spec parsing


@pytest.mark.parametrize(
    "text, expected",
    [
        ("lambert", {"brdf": "lambert"}),
        ("gold", {"brdf": "gold"}),
        ("ggx", SHORTHANDS["ggx"]),
        ("ggx:alpha=0.5", {**SHORTHANDS["ggx"], "alpha": 0.5}),
        (
            "microfacet:distribution=beckmann,alpha=0.2",
            {"brdf": "microfacet", "distribution": "beckmann", "alpha": 0.2},
        ),
        (
            "phong:kd=0.5,ks=0.3,exponent=20,normalized=true",
            {"brdf": "phong", "kd": 0.5, "ks": 0.3, "exponent": 20.0, "normalized": True},
        ),
        ("phong:kd=0.5/0.4/0.3", {"brdf": "phong", "kd": [0.5, 0.4, 0.3]}),
        ("phong:kd=[0.5,0.4,0.3],ks=0.1", {"brdf": "phong", "kd": [0.5, 0.4, 0.3], "ks": 0.1}),
        (
            'mirror:fresnel={"type":"schlick","f0":0.5}',
            {"brdf": "mirror", "fresnel": {"type": "schlick", "f0": 0.5}},
        ),
        ("microfacet: alpha = 1e-1 , fresnel=gold", {"brdf": "microfacet", "alpha": 0.1, "fresnel": "gold"}),
    ],
)
def test_parse_spec_forms(text, expected):
    assert parse_spec(text).spec == expected


def test_parsed_specs_build_the_models_they_name():
    _, b = load_brdf("microfacet:distribution=beckmann,alpha=0.2")
    assert b.name == "microfacet" and b.params["alpha"] == 0.2 and b.params["distribution"] == "beckmann"
    _, p = load_brdf("phong:kd=0.5/0.4/0.3,normalized=true")
    assert p.params["kd"] == [0.5, 0.4, 0.3] and p.params["normalized"] is True


def test_spec_from_toml_material_table(tmp_path):
    path = tmp_path / "red.toml"
    path.write_text(
        '[materials.red]\nbrdf = "lambert"\nalbedo = [0.7, 0.1, 0.1]\nemission = [1.0, 0.0, 0.0]\n'
    )
    spec = parse_spec(str(path))
    assert spec.label == "red"
    assert spec.spec == {"brdf": "lambert", "albedo": [0.7, 0.1, 0.1]}  # emission is not part of a BRDF


def test_spec_from_json_table(tmp_path):
    path = tmp_path / "shiny.json"
    path.write_text(json.dumps({"brdf": "microfacet", "alpha": 0.2}))
    assert parse_spec(str(path)).spec == {"brdf": "microfacet", "alpha": 0.2}


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("", "empty BRDF spec"),
        ("phong:kd", "expected key=value, got 'kd'"),
        ("phong:", "expected key=value after ':'"),
        ("phong:kd=[0.5,0.4", "unclosed bracket"),
        ("phong:kd=0.5]", "unbalanced"),
        ("phong:kd=0.5/x/0.3", "parameter 'kd': expected numbers a/b/c"),
        ("phong:kd=1,kd=2", "parameter 'kd' given twice"),
        ("phong:kd=", "parameter 'kd' has no value"),
        ("phong:kd=[0.5,]", "parameter 'kd': bad JSON"),
        ("3phong", "is not a model or preset name"),
    ],
)
def test_spec_syntax_errors_are_one_line(text, fragment):
    with pytest.raises(ShadelabError) as e:
        parse_spec(text)
    assert fragment in str(e.value)
    assert "\n" not in str(e.value)


def test_spec_file_errors(tmp_path):
    with pytest.raises(ShadelabError, match="BRDF spec file not found"):
        parse_spec(str(tmp_path / "missing.toml"))
    bad = tmp_path / "bad.toml"
    bad.write_text("brdf = \n")
    with pytest.raises(ShadelabError, match="bad.toml: cannot parse"):
        parse_spec(str(bad))
    two = tmp_path / "two.toml"
    two.write_text('[materials.a]\nbrdf = "lambert"\n[materials.b]\nbrdf = "mirror"\n')
    with pytest.raises(ShadelabError, match="exactly one material table .* found a, b"):
        parse_spec(str(two))


def test_model_errors_name_the_spec():
    with pytest.raises(ShadelabError) as e:
        load_brdf("golld")
    msg = str(e.value)
    assert msg.startswith("BRDF spec 'golld': ") and "gold" in msg and "\n" not in msg
    with pytest.raises(ShadelabError, match=r"BRDF spec 'phong:kd=2'.*kd"):
        load_brdf("phong:kd=2")
    with pytest.raises(ShadelabError, match=r"BRDF spec 'lambert:shininess=3'.*shininess"):
        load_brdf("lambert:shininess=3")


# ---------------------------------------------------------------- reciprocity


@pytest.mark.parametrize(
    "spec",
    [
        {"brdf": "lambert", "albedo": [0.6, 0.5, 0.4]},
        NORMALIZED_PHONG,
        {"brdf": "microfacet", "distribution": "ggx", "alpha": 0.3},
        {"brdf": "microfacet", "distribution": "beckmann", "alpha": 0.2, "shadowing": "smith-separable"},
        {"brdf": "microfacet", "alpha_u": 0.1, "alpha_v": 0.5, "fresnel": "gold"},
        {"brdf": "microfacet", "alpha": 0.5, "multiscatter": True},
    ],
)
def test_physical_models_are_reciprocal(spec):
    r = reciprocity_error(from_spec(spec), n_pairs=5000)
    assert r.reciprocal
    assert r.max_relative_error < 1e-12
    assert r.method == "eval"


def test_classic_phong_is_not_reciprocal():
    b = from_spec(CLASSIC_PHONG)
    r = reciprocity_error(b, n_pairs=5000)
    assert not r.reciprocal
    assert r.max_relative_error > 0.5
    # the reported worst pair is real: evaluating it both ways reproduces the difference
    assert np.allclose(b.eval(r.wi, r.wo), r.f_forward) and np.allclose(b.eval(r.wo, r.wi), r.f_backward)
    # f = kd + ks (r.v)^n / cos(theta_i): (f - kd) cos(theta_i) is the symmetric part
    assert np.allclose((r.f_forward - 0.8) * r.wi[2], (r.f_backward - 0.8) * r.wo[2], rtol=1e-9)


def test_delta_lobe_reciprocity_by_sampling():
    r = reciprocity_error(from_spec({"brdf": "mirror", "fresnel": {"type": "dielectric", "eta": 1.5}}), 2000)
    assert r.method == "delta-sample" and r.n_pairs == 2000
    assert r.reciprocal


def test_reciprocity_is_deterministic():
    b = from_spec(CLASSIC_PHONG)
    assert (
        reciprocity_error(b, 1000, seed=7).max_relative_error
        == reciprocity_error(b, 1000, seed=7).max_relative_error
    )


# ---------------------------------------------------------------- directional albedo


def test_lambert_albedo_is_exact_by_both_estimators():
    albedo = np.array([0.6, 0.5, 0.4])
    est = directional_albedo(from_spec({"brdf": "lambert", "albedo": albedo.tolist()}), n_samples=20000)
    assert np.allclose(est.sampled, albedo, rtol=1e-12)  # cosine sampling: every weight equals the albedo
    assert np.all(np.abs(est.uniform - albedo) <= 3.0 * est.uniform_err)
    assert np.all(est.uniform_err > 0.0) and np.all(est.uniform_err < 0.01)
    v = energy_verdict(est)
    assert v.conserves and v.estimators_agree
    assert v.furnace_max == pytest.approx(0.6, rel=1e-12)


def test_classic_phong_diffuse_albedo_is_pi_kd():
    kd = 0.8
    est = directional_albedo(from_spec({"brdf": "phong", "kd": kd, "ks": 0.0}), n_samples=20000)
    assert np.all(np.abs(est.sampled - math.pi * kd) <= 3.0 * est.sampled_err + 1e-9)
    assert np.all(np.abs(est.uniform - math.pi * kd) <= 3.0 * est.uniform_err)
    assert not energy_verdict(est).conserves


def test_classic_phong_gains_energy_normalized_does_not():
    classic = energy_verdict(directional_albedo(from_spec(CLASSIC_PHONG), n_samples=20000))
    assert not classic.conserves and classic.furnace_max > 2.4  # ~ pi kd
    est = directional_albedo(from_spec(NORMALIZED_PHONG), n_samples=20000)
    normalized = energy_verdict(est)
    assert normalized.conserves and normalized.estimators_agree
    # at normal incidence the whole lobe is above the horizon: E = kd + ks = 1
    assert abs(est.sampled[0, 0] - 1.0) <= 3.0 * est.sampled_err[0, 0] + 1e-3


def test_mirror_albedo_is_its_fresnel_reflectance():
    f0 = 0.3
    theta = np.array([0.0, 30.0, 60.0, 80.0])
    est = directional_albedo(
        from_spec({"brdf": "mirror", "fresnel": {"type": "schlick", "f0": f0}}), theta, 500
    )
    schlick = f0 + (1.0 - f0) * (1.0 - np.cos(np.radians(theta))) ** 5
    assert est.uniform is None
    assert np.allclose(est.sampled, schlick[:, None], rtol=1e-9)
    white = directional_albedo(from_spec("mirror"), theta, 200)
    assert np.allclose(white.sampled, 1.0) and energy_verdict(white).conserves


def test_energy_verdict_rule():
    theta = np.array([0.0, 45.0])

    def estimate(e, err):
        e = np.full((2, 3), e)
        return AlbedoEstimate(theta, e, np.full((2, 3), err), None, None, 100)

    assert not energy_verdict(estimate(1.02, 0.001)).conserves
    assert energy_verdict(estimate(1.005, 0.0)).conserves  # within the 0.01 tolerance
    assert energy_verdict(estimate(1.03, 0.01)).conserves  # within 3 sigma
    assert energy_verdict(estimate(1.03, 0.01)).estimators_agree is None


def test_sampling_and_uniform_agree_for_microfacet():
    est = directional_albedo(
        from_spec({"brdf": "microfacet", "alpha": 0.5, "fresnel": "gold"}), n_samples=20000
    )
    v = energy_verdict(est)
    assert v.estimators_agree and v.conserves
    assert np.all(est.sampled < 1.0)


# ---------------------------------------------------------------- lit sphere


def test_local_directions_match_reference_and_keep_angles():
    rng = np.random.default_rng(3)
    n = rng.normal(size=(50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    light = np.array([0.3, -0.4, 0.866])
    light /= np.linalg.norm(light)
    view = np.array([0.0, 0.0, 1.0])
    wi, wo = np.empty_like(n), np.empty_like(n)
    local_directions(n, light, view, wi, wo)
    ref_wi, ref_wo = local_directions_reference(n, light, view)
    assert np.allclose(wi, ref_wi, atol=1e-12) and np.allclose(wo, ref_wo, atol=1e-12)
    assert np.allclose(wi[:, 2], n @ light) and np.allclose(wo[:, 2], n @ view)
    assert np.allclose(np.sum(wi * wo, axis=1), light @ view)


def test_lit_lambert_sphere_matches_closed_form():
    albedo = np.array([0.6, 0.5, 0.4])
    to_light = np.array([0.3, 0.4, 1.0])
    s = lit_sphere(from_spec({"brdf": "lambert", "albedo": albedo.tolist()}), 64, to_light, irradiance=2.0)
    normals, mask = sphere_normals(64)
    assert np.array_equal(mask, s.mask) and not s.radiance[~mask].any()
    light = to_light / np.linalg.norm(to_light)
    for i, j in [(32, 32), (10, 40), (50, 20), (31, 5)]:
        n = normals[i, j]
        assert mask[i, j] and np.isclose(np.linalg.norm(n), 1.0)
        expected = albedo / math.pi * 2.0 * max(float(n @ light), 0.0)
        assert np.allclose(s.radiance[i, j], expected, rtol=1e-12, atol=1e-15)
    # the pixel whose normal points at the light has the peak radiance albedo / pi * E
    assert np.allclose(s.radiance.max(axis=(0, 1)), albedo / math.pi * 2.0, rtol=2e-3)


# ---------------------------------------------------------------- Fresnel curves


def test_fresnel_wrappers_match_the_scalar_kernels():
    cos_i = np.linspace(0.0, 1.0, 7)
    fast = conductor_curve(cos_i, 0.2, 3.0)
    assert np.allclose(fast, [fresnel.conductor.py_func(c, 0.2, 3.0) for c in cos_i], rtol=1e-12)
    fast = dielectric_curve(cos_i, 1.5)
    assert np.allclose(fast, [fresnel.dielectric.py_func(c, 1.5) for c in cos_i], rtol=1e-12)
    assert np.allclose(schlick_curve(0.04, cos_i), 0.04 + 0.96 * (1.0 - cos_i) ** 5, rtol=1e-12)


def test_preset_fresnel_curves():
    water = preset_fresnel_curves("water")
    assert water.kind == "dielectric"
    assert np.allclose(water.exact[0], 0.02, rtol=1e-9) and np.allclose(water.schlick[0], 0.02)
    assert np.allclose(water.exact[-1], 1.0) and np.allclose(water.schlick[-1], 1.0)
    gold = preset_fresnel_curves("gold")
    assert gold.kind == "conductor" and np.all((gold.exact >= 0.0) & (gold.exact <= 1.0))
    assert gold.exact[0, 0] > gold.exact[0, 2]  # gold reflects red more than blue


def test_record_fresnel_curve_of_a_conductor():
    n, k = np.array([0.2, 0.4, 1.4]), np.array([3.0, 2.5, 1.8])
    b = build_brdf(
        parse_spec(
            "microfacet:"
            + "fresnel="
            + json.dumps({"type": "conductor", "eta": n.tolist(), "k": k.tolist()}).replace(" ", "")
        )
    )
    fc = fresnel_curves(b)
    assert fc.kind == "conductor"
    normal = ((n - 1) ** 2 + k**2) / ((n + 1) ** 2 + k**2)
    assert np.allclose(fc.exact[0], normal, rtol=1e-9) and np.allclose(fc.schlick[0], normal, rtol=1e-9)
    assert fresnel_curves(from_spec("lambert")) is None
