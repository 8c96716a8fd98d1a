"""``from_spec``: every name and key of the material table, the Fresnel forms, the error messages, and
closed-form values of the evaluated models."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shadelab.brdf import BRDF, from_spec
from shadelab.brdf import record as R
from shadelab.errors import ShadelabError

NORMAL = np.array([0.0, 0.0, 1.0])


def direction(theta_deg: float, phi: float = 0.0) -> np.ndarray:
    t = math.radians(theta_deg)
    return np.array([math.sin(t) * math.cos(phi), math.sin(t) * math.sin(phi), math.cos(t)])


# ------------------------------------------------------------------------------------------ every key


def test_lambert_keys_and_closed_form():
    brdf = from_spec({"brdf": "lambert", "albedo": [0.2, 0.4, 0.6]})
    assert isinstance(brdf, BRDF) and brdf.name == "lambert" and not brdf.is_delta
    np.testing.assert_array_equal(brdf.record[R.COLOR_A : R.COLOR_A + 3], [0.2, 0.4, 0.6])
    wi, wo = np.array([direction(10, 1.0), direction(80, 4.0)]), np.array([direction(45, 2.0), NORMAL])
    np.testing.assert_allclose(brdf.eval(wi, wo), np.broadcast_to(np.array([0.2, 0.4, 0.6]) / np.pi, (2, 3)))
    np.testing.assert_allclose(from_spec("lambert").eval(NORMAL, NORMAL), [0.8 / np.pi] * 3)  # default 0.8
    np.testing.assert_allclose(
        from_spec({"brdf": "lambert", "albedo": 0.3}).eval(NORMAL, NORMAL), [0.3 / np.pi] * 3
    )


@pytest.mark.parametrize("name,model", [("phong", R.PHONG), ("blinn-phong", R.BLINN_PHONG)])
def test_phong_keys(name, model):
    brdf = from_spec({"brdf": name, "kd": [0.1, 0.2, 0.3], "ks": 0.4, "exponent": 12, "normalized": True})
    rec = brdf.record
    assert rec[R.MODEL] == model and rec[R.EXPONENT] == 12 and rec[R.NORMALIZED] == 1.0
    np.testing.assert_array_equal(rec[R.COLOR_A : R.COLOR_A + 3], [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(rec[R.COLOR_B : R.COLOR_B + 3], [0.4] * 3)
    default = from_spec(name).record
    assert default[R.NORMALIZED] == 0.0 and default[R.EXPONENT] == 32.0
    np.testing.assert_array_equal(default[R.KA : R.KA + 3], default[R.COLOR_A : R.COLOR_A + 3])  # ka = kd
    with_ka = from_spec({"brdf": name, "ka": 0.05}).record
    assert with_ka[R.HAS_KA] == 1.0 and with_ka[R.KA] == 0.05


def test_normalized_phong_at_the_mirror_direction():
    kd, ks, n = np.array([0.2, 0.3, 0.1]), np.array([0.5, 0.4, 0.6]), 40.0
    brdf = from_spec(
        {"brdf": "phong", "kd": kd.tolist(), "ks": ks.tolist(), "exponent": n, "normalized": True}
    )
    wo = direction(35.0, 0.8)
    mirror = np.array([-wo[0], -wo[1], wo[2]])
    np.testing.assert_allclose(brdf.eval(mirror, wo), kd / np.pi + ks * (n + 2) / (2 * np.pi), rtol=1e-12)
    # away from the mirror direction the lobe falls as cos^n of the angle to it
    wi = direction(50.0, 0.8 + np.pi)
    cos_a = float(np.dot(wi, mirror))
    np.testing.assert_allclose(
        brdf.eval(wi, wo), kd / np.pi + ks * (n + 2) / (2 * np.pi) * cos_a**n, rtol=1e-10
    )


def test_classic_phong_closed_form():
    """The lecture's L = Li (kd (s.n) + ks (r.v)^n): f = kd + ks (r.v)^n / (s.n)."""
    brdf = from_spec({"brdf": "phong", "kd": 0.3, "ks": 0.5, "exponent": 8})
    wi, wo = direction(40.0, 0.0), direction(30.0, np.pi)
    r = np.array([-wi[0], -wi[1], wi[2]])
    np.testing.assert_allclose(brdf.eval(wi, wo), [0.3 + 0.5 * np.dot(r, wo) ** 8 / wi[2]] * 3, rtol=1e-12)


def test_normalized_blinn_phong_closed_form():
    brdf = from_spec({"brdf": "blinn-phong", "kd": 0.1, "ks": 0.6, "exponent": 20, "normalized": True})
    wi, wo = direction(20.0, 0.3), direction(50.0, 2.0)
    h = (wi + wo) / np.linalg.norm(wi + wo)
    # exact normalisation (e + 2)(e + 4) / (8 pi (2^(-e/2) + e)), not the approximate (e + 8) / (8 pi)
    norm = 22 * 24 / (8 * np.pi * (2.0**-10 + 20))
    np.testing.assert_allclose(brdf.eval(wi, wo), [0.1 / np.pi + 0.6 * norm * h[2] ** 20] * 3, rtol=1e-12)


def test_mirror_keys():
    brdf = from_spec({"brdf": "mirror", "fresnel": {"type": "schlick", "f0": [0.9, 0.6, 0.3]}})
    assert brdf.is_delta and brdf.record[R.MODEL] == R.MIRROR
    assert brdf.record[R.FRESNEL_TYPE] == R.FRESNEL_SCHLICK
    assert from_spec("mirror").record[R.FRESNEL_TYPE] == R.FRESNEL_NONE


def test_microfacet_keys():
    brdf = from_spec(
        {
            "brdf": "microfacet",
            "distribution": "beckmann",
            "alpha_u": 0.2,
            "alpha_v": 0.6,
            "shadowing": "cook-torrance",
            "fresnel": {"type": "conductor", "eta": [0.2, 0.9, 1.1], "k": [3.9, 2.4, 2.2]},
            "multiscatter": True,
        }
    )
    rec = brdf.record
    assert rec[R.MODEL] == R.MICROFACET and rec[R.DIST] == R.DIST_BECKMANN
    assert (rec[R.ALPHA_U], rec[R.ALPHA_V]) == (0.2, 0.6)
    assert rec[R.SHADOW] == R.SHADOW_COOK_TORRANCE and rec[R.MULTISCATTER] == 1.0
    np.testing.assert_array_equal(rec[R.FRESNEL_A : R.FRESNEL_A + 3], [0.2, 0.9, 1.1])
    np.testing.assert_array_equal(rec[R.FRESNEL_K : R.FRESNEL_K + 3], [3.9, 2.4, 2.2])
    iso = from_spec({"brdf": "microfacet", "alpha": 0.4}).record
    assert iso[R.ALPHA_U] == iso[R.ALPHA_V] == 0.4 and iso[R.DIST] == R.DIST_GGX
    assert iso[R.SHADOW] == R.SHADOW_SMITH_CORRELATED and iso[R.MULTISCATTER] == 0.0
    for shadow, sid in [("smith-separable", R.SHADOW_SMITH_SEPARABLE), ("schlick", R.SHADOW_SCHLICK)]:
        assert from_spec({"brdf": "microfacet", "shadowing": shadow}).record[R.SHADOW] == sid
    assert (
        from_spec({"brdf": "microfacet", "distribution": "blinn-phong"}).record[R.DIST] == R.DIST_BLINN_PHONG
    )
    only_u = from_spec({"brdf": "microfacet", "alpha_u": 0.25}).record  # the other axis follows
    assert only_u[R.ALPHA_V] == 0.25


@pytest.mark.parametrize(
    "fresnel,kind,slots",
    [
        ({"type": "schlick", "f0": 0.5}, R.FRESNEL_SCHLICK, {R.FRESNEL_A: 0.5}),
        ({"type": "dielectric", "eta": 1.7}, R.FRESNEL_DIELECTRIC, {R.ETA: 1.7}),
        (
            {"type": "conductor", "eta": [1.0, 1.1, 1.2], "k": 2.0},
            R.FRESNEL_CONDUCTOR,
            {R.FRESNEL_K + 2: 2.0},
        ),
        ({"type": "none"}, R.FRESNEL_NONE, {}),
        ("gold", R.FRESNEL_SCHLICK, {R.FRESNEL_A + 2: 0.29}),
        ("water", R.FRESNEL_DIELECTRIC, {}),
    ],
)
def test_fresnel_forms(fresnel, kind, slots):
    rec = from_spec({"brdf": "microfacet", "fresnel": fresnel}).record
    assert rec[R.FRESNEL_TYPE] == kind
    for slot, value in slots.items():
        assert rec[slot] == pytest.approx(value)
    if fresnel == "water":  # F0 = 0.02 -> eta from ((eta - 1) / (eta + 1))^2
        assert ((rec[R.ETA] - 1) / (rec[R.ETA] + 1)) ** 2 == pytest.approx(0.02)


def test_plastic_keys():
    brdf = from_spec(
        {"brdf": "plastic", "albedo": [0.5, 0.1, 0.1], "distribution": "beckmann", "alpha": 0.3, "eta": 1.4}
    )
    rec = brdf.record
    assert rec[R.MODEL] == R.PLASTIC and rec[R.DIST] == R.DIST_BECKMANN and rec[R.ALPHA_U] == 0.3
    assert rec[R.ETA] == 1.4 and rec[R.FRESNEL_TYPE] == R.FRESNEL_DIELECTRIC
    np.testing.assert_array_equal(rec[R.COLOR_A : R.COLOR_A + 3], [0.5, 0.1, 0.1])
    aniso = from_spec(
        {"brdf": "plastic", "alpha_u": 0.1, "alpha_v": 0.3, "shadowing": "smith-separable"}
    ).record
    assert (aniso[R.ALPHA_U], aniso[R.ALPHA_V], aniso[R.SHADOW]) == (0.1, 0.3, R.SHADOW_SMITH_SEPARABLE)


@pytest.mark.parametrize("metallic", [0.0, 1.0, 0.4])
def test_metallic_roughness_record_and_normal_incidence(metallic):
    base, roughness, reflectance = np.array([0.9, 0.5, 0.2]), 0.6, 0.7
    brdf = from_spec(
        {
            "brdf": "metallic-roughness",
            "base_color": base.tolist(),
            "metallic": metallic,
            "roughness": roughness,
            "reflectance": reflectance,
        }
    )
    rec = brdf.record
    alpha = roughness**2
    assert rec[R.ALPHA_U] == rec[R.ALPHA_V] == pytest.approx(alpha)
    f0 = (1 - metallic) * 0.16 * reflectance**2 + metallic * base
    np.testing.assert_allclose(rec[R.FRESNEL_A : R.FRESNEL_A + 3], f0, rtol=1e-12)
    if metallic == 0.0:
        np.testing.assert_allclose(rec[R.FRESNEL_A : R.FRESNEL_A + 3], 0.16 * 0.49)
    if metallic == 1.0:
        np.testing.assert_allclose(rec[R.FRESNEL_A : R.FRESNEL_A + 3], base)
    # wi = wo = n: h = n, D = 1/(pi alpha^2), G = 1, F = F0; the base is weighted by the energy the
    # dielectric coat lets through: (1 - E(1))^2 / (1 - E_avg), from the record's own table
    e1, e_avg = rec[R.E_TABLE + R.N_MU - 1], rec[R.EAVG]
    weight = (1 - e1) ** 2 / (1 - e_avg)
    expected = f0 / (4 * np.pi * alpha**2) + weight * (1 - metallic) * base / np.pi
    np.testing.assert_allclose(brdf.eval(NORMAL, NORMAL), expected, rtol=1e-10)
    # that table is the albedo of GGX with Schlick F0 = 0.16 reflectance^2 at normal incidence
    coat = from_spec(
        {"brdf": "microfacet", "alpha": alpha, "fresnel": {"type": "schlick", "f0": 0.16 * reflectance**2}}
    )
    assert e1 == pytest.approx(coat.record[R.ALBEDO_TABLE + 3 * (R.N_ALBEDO - 1)], abs=5e-3)


def test_metallic_roughness_defaults():
    rec = from_spec("metallic-roughness").record
    assert rec[R.METALLIC] == 0.0 and rec[R.ALPHA_U] == pytest.approx(0.25)
    np.testing.assert_allclose(rec[R.FRESNEL_A : R.FRESNEL_A + 3], 0.04)  # 0.16 * 0.5^2


def test_measured_file(merl_grey_file):
    brdf = from_spec({"brdf": "measured", "file": str(merl_grey_file)})
    assert brdf.record[R.MODEL] == R.MEASURED and brdf.blob.size == 3 * 90 * 90 * 180
    np.testing.assert_allclose(brdf.eval(direction(30, 1), direction(60, 3)), [0.5 / np.pi] * 3, rtol=1e-12)
    rel = from_spec({"brdf": "measured", "file": merl_grey_file.name}, base_dir=merl_grey_file.parent)
    np.testing.assert_array_equal(rel.blob, brdf.blob)


def test_dielectric_glass():
    brdf = from_spec({"brdf": "dielectric", "eta": 1.33})
    assert brdf.is_delta and brdf.record[R.ETA] == 1.33
    assert from_spec("glass").record[R.MODEL] == R.DIELECTRIC


def test_alpha_below_minimum_is_a_mirror():
    for spec in (
        {"brdf": "microfacet", "alpha": 1e-4},
        {"brdf": "microfacet", "alpha_u": 0.0, "alpha_v": 0.0},
    ):
        brdf = from_spec(spec)
        assert brdf.is_delta and brdf.record[R.MODEL] == R.MIRROR
        assert np.all(brdf.eval(NORMAL, NORMAL) == 0.0)
    at_min = from_spec({"brdf": "microfacet", "alpha": R.ALPHA_MIN})
    assert not at_min.is_delta and at_min.record[R.MODEL] == R.MICROFACET


def test_presets_and_aliases():
    gold = from_spec("gold")
    assert gold.name == "microfacet" and gold.record[R.FRESNEL_A] == pytest.approx(1.0)
    tweaked = from_spec({"brdf": "gold", "alpha": 0.5})
    assert tweaked.record[R.ALPHA_U] == 0.5
    assert from_spec("water").name == "plastic"
    assert from_spec({"brdf": "beckmann"}).record[R.DIST] == R.DIST_BECKMANN
    assert from_spec({"brdf": "ggx"}).record[R.DIST] == R.DIST_GGX


# ------------------------------------------------------------------------------------- closed forms


@pytest.mark.parametrize("alpha", [0.05, 0.3, 1.0])
@pytest.mark.parametrize("shadowing", ["smith-correlated", "smith-separable", "cook-torrance", "schlick"])
def test_ggx_at_normal_incidence(alpha, shadowing):
    """wi = wo = n: f = F(1) D(n) G / (4 (n.l)(n.v)) with D(n) = 1 / (pi alpha^2) and G(n, n) = 1."""
    f0 = np.array([0.95, 0.64, 0.54])
    brdf = from_spec(
        {
            "brdf": "microfacet",
            "alpha": alpha,
            "shadowing": shadowing,
            "fresnel": {"type": "schlick", "f0": f0.tolist()},
        }
    )
    np.testing.assert_allclose(brdf.eval(NORMAL, NORMAL), f0 / (4 * np.pi * alpha**2), rtol=1e-10)


def test_beckmann_at_normal_incidence_with_conductor_fresnel():
    eta, k, alpha = 0.2, 3.9, 0.4
    brdf = from_spec(
        {
            "brdf": "microfacet",
            "distribution": "beckmann",
            "alpha": alpha,
            "fresnel": {"type": "conductor", "eta": eta, "k": k},
        }
    )
    f_normal = ((eta - 1) ** 2 + k**2) / ((eta + 1) ** 2 + k**2)
    np.testing.assert_allclose(brdf.eval(NORMAL, NORMAL), [f_normal / (4 * np.pi * alpha**2)] * 3, rtol=1e-10)


def test_eval_is_zero_below_the_horizon():
    below = np.array([0.3, 0.0, -0.9539392014169457])
    for spec in ("lambert", "phong", "blinn-phong", "microfacet", "plastic", "metallic-roughness"):
        brdf = from_spec(spec)
        assert np.all(brdf.eval(below, NORMAL) == 0.0) and np.all(brdf.eval(NORMAL, below) == 0.0), spec
        assert brdf.pdf(NORMAL, below) == 0.0 and brdf.pdf(below, NORMAL) == 0.0, spec


def test_vectorised_shapes():
    brdf = from_spec("microfacet")
    wi = np.broadcast_to(direction(20.0), (4, 5, 3))
    assert brdf.eval(wi, NORMAL).shape == (4, 5, 3)
    assert brdf.pdf(NORMAL, wi).shape == (4, 5)
    out_wi, weight, pdf = brdf.sample(wi, np.full((4, 5, 2), 0.3))
    assert out_wi.shape == (4, 5, 3) and weight.shape == (4, 5, 3) and pdf.shape == (4, 5)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        brdf.eval(np.zeros((4, 2)), NORMAL)


# ------------------------------------------------------------------------------------------- errors

KNOWN_MODELS = (
    "lambert",
    "phong",
    "blinn-phong",
    "mirror",
    "microfacet",
    "plastic",
    "metallic-roughness",
    "measured",
)


def raises(spec, *fragments):
    """from_spec(spec) raises ShadelabError (a ValueError) whose one-line message holds every fragment."""
    with pytest.raises(ShadelabError) as info:
        from_spec(spec)
    message = str(info.value)
    assert isinstance(info.value, ValueError) and "\n" not in message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"
    return message


def test_unknown_model_lists_the_known_names():
    message = raises({"brdf": "lamber"}, "'lamber'", "did you mean 'lambert'", *KNOWN_MODELS)
    assert "gold" in message  # presets are names too
    raises("velvet", "'velvet'", "known names", "microfacet")
    raises({"albedo": 0.5}, "missing key 'brdf'", "lambert")
    raises(42, "42")


@pytest.mark.parametrize(
    "spec,fragments",
    [
        ({"brdf": "lambert", "albdo": 0.5}, ("'albdo'", "did you mean 'albedo'", "known keys", "albedo")),
        ({"brdf": "phong", "shininess": 3}, ("'shininess'", "kd, ks, exponent, normalized")),
        ({"brdf": "mirror", "alpha": 0.1}, ("'alpha'", "fresnel")),
        (
            {"brdf": "microfacet", "roughness": 0.1},
            ("'roughness'", "distribution", "alpha_u", "multiscatter"),
        ),
        ({"brdf": "plastic", "fresnel": "gold"}, ("'fresnel'", "albedo", "eta")),
        ({"brdf": "metallic-roughness", "alpha": 0.1}, ("'alpha'", "base_color", "reflectance")),
        ({"brdf": "measured", "path": "x"}, ("'path'", "file")),
        ({"brdf": "microfacet", "fresnel": {"type": "schlick", "eta": 1.5}}, ("'eta'", "f0")),
    ],
)
def test_unknown_keys(spec, fragments):
    raises(spec, *fragments)


@pytest.mark.parametrize(
    "spec,fragments",
    [
        ({"brdf": "microfacet", "alpha": -0.1}, ("alpha", "-0.1", ">= 0")),
        ({"brdf": "microfacet", "alpha_u": 0.2, "alpha_v": -1}, ("alpha_v", "-1", ">= 0")),
        ({"brdf": "plastic", "alpha": -0.5}, ("alpha", "-0.5")),
        ({"brdf": "lambert", "albedo": 1.5}, ("albedo", "1.5", "[0, 1]")),
        ({"brdf": "lambert", "albedo": [0.5, -0.1, 0.2]}, ("albedo", "-0.1", "[0, 1]")),
        ({"brdf": "lambert", "albedo": [0.5, 0.2]}, ("albedo", "3 numbers")),
        ({"brdf": "lambert", "albedo": "red"}, ("albedo", "'red'")),
        ({"brdf": "plastic", "albedo": 2.0}, ("albedo", "2.0", "[0, 1]")),
        ({"brdf": "plastic", "eta": 0.0}, ("eta", "0.0", "> 0")),
        ({"brdf": "plastic", "eta": -1.5}, ("eta", "-1.5", "> 0")),
        ({"brdf": "dielectric", "eta": 0}, ("eta", "0", "> 0")),
        (
            {"brdf": "microfacet", "fresnel": {"type": "dielectric", "eta": 0.0}},
            ("fresnel.eta", "0.0", "> 0"),
        ),
        ({"brdf": "microfacet", "fresnel": {"type": "conductor", "eta": [1, 0, 1], "k": 1}}, ("eta", "> 0")),
        ({"brdf": "microfacet", "fresnel": {"type": "conductor", "eta": 1, "k": -2}}, ("k", "-2")),
        ({"brdf": "microfacet", "fresnel": {"type": "schlick", "f0": 1.2}}, ("f0", "1.2", "[0, 1]")),
        (
            {"brdf": "microfacet", "fresnel": {"type": "fresnel"}},
            ("fresnel.type", "'fresnel'", "schlick", "conductor"),
        ),
        ({"brdf": "microfacet", "fresnel": "unobtainium"}, ("fresnel", "'unobtainium'", "gold")),
        ({"brdf": "microfacet", "fresnel": 0.5}, ("fresnel", "0.5")),
        (
            {"brdf": "microfacet", "distribution": "cauchy"},
            ("distribution", "'cauchy'", "ggx, beckmann, blinn-phong"),
        ),
        (
            {"brdf": "microfacet", "shadowing": "smith"},
            ("shadowing", "'smith'", "smith-correlated", "schlick"),
        ),
        ({"brdf": "microfacet", "multiscatter": "yes"}, ("multiscatter", "'yes'", "true or false")),
        ({"brdf": "microfacet", "alpha": 0.1, "alpha_u": 0.2}, ("alpha", "alpha_u")),
        (
            {"brdf": "microfacet", "distribution": "blinn-phong", "alpha_u": 0.1, "alpha_v": 0.3},
            ("isotropic",),
        ),
        ({"brdf": "phong", "exponent": -1}, ("exponent", "-1", ">= 0")),
        ({"brdf": "phong", "normalized": 1}, ("normalized", "true or false")),
        ({"brdf": "phong", "ks": 1.1}, ("ks", "1.1")),
        ({"brdf": "metallic-roughness", "metallic": 1.5}, ("metallic", "1.5", "<= 1")),
        ({"brdf": "metallic-roughness", "roughness": -0.1}, ("roughness", "-0.1", ">= 0")),
        ({"brdf": "metallic-roughness", "reflectance": 2}, ("reflectance", "2")),
        ({"brdf": "metallic-roughness", "base_color": [1, 1, 3]}, ("base_color", "[0, 1]")),
        ({"brdf": "microfacet", "alpha": float("nan")}, ("alpha", "nan")),
        ({"brdf": "microfacet", "alpha": True}, ("alpha", "True")),
        ({"brdf": "measured"}, ("file",)),
    ],
)
def test_out_of_range_values(spec, fragments):
    raises(spec, *fragments)


def test_missing_measured_file_names_it(tmp_path):
    raises({"brdf": "measured", "file": str(tmp_path / "nope.binary")}, "nope.binary", "not found")
    bad = tmp_path / "short.binary"
    bad.write_bytes(b"\x00" * 20)
    raises({"brdf": "measured", "file": str(bad)}, "short.binary")
