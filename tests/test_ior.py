"""Complex IOR from refractiveindex.info files and the RGB Fresnel reflectance of measured spectra."""

import sys
from pathlib import Path

import numpy as np
import pytest

from shadelab.brdf import ior as I
from shadelab.brdf import presets as P
from shadelab.errors import ShadelabError

DATA = Path(__file__).parent / "data" / "ior"
GOLD = DATA / "Au_Johnson.yml"
BK7 = DATA / "glass_N-BK7_SCHOTT.yml"
SILICA = DATA / "SiO2_fused_silica_Malitson.yml"
METALS = ("gold", "silver", "copper", "iron", "aluminium")


def test_load_tabulated_nk_gold():
    au = I.load_ior(GOLD)
    assert au.wavelength_nm.shape == au.n.shape == au.k.shape == (49,)
    assert au.range_nm == pytest.approx((187.9, 1937.0))
    assert (au.wavelength_nm[0], au.n[0], au.k[0]) == pytest.approx((187.9, 1.28, 1.188))
    n, k = I.n_k_at(au, [187.9, 1937.0])
    np.testing.assert_allclose(n, [1.28, 0.92])
    np.testing.assert_allclose(k, [1.188, 13.78])


def test_single_wavelength_f0_matches_sources_md():
    # SOURCES.md: F0 at the tabulated samples nearest 450 / 550 / 650 nm
    expected = {
        "Au_Johnson.yml": (0.408, 0.787, 0.963),
        "Ag_Johnson.yml": (0.980, 0.983, 0.991),
        "Cu_Johnson.yml": (0.539, 0.619, 0.943),
        "Fe_Johnson.yml": (0.496, 0.512, 0.532),
    }
    for filename, f0 in expected.items():
        with I.data_path(filename) as path:
            m = I.load_ior(path)
        nearest = [int(np.argmin(np.abs(m.wavelength_nm - wl))) for wl in (450.0, 550.0, 650.0)]
        r = I.conductor_reflectance_spectral(1.0, m.n[nearest], m.k[nearest])
        np.testing.assert_allclose(r, f0, atol=6e-4, err_msg=filename)


def test_sellmeier_formulas_give_catalogue_indices():
    bk7 = I.load_ior(BK7)
    silica = I.load_ior(SILICA)
    assert bk7.formula[0] == 2 and silica.formula[0] == 1
    n_d, _ = I.n_k_at(bk7, 587.56)  # helium d line; the file's PROPERTIES say nd = 1.5168
    assert float(n_d) == pytest.approx(1.5168, abs=1e-4)
    n_f, _ = I.n_k_at(bk7, 486.13)
    n_c, _ = I.n_k_at(bk7, 656.27)
    assert float((n_d - 1.0) / (n_f - n_c)) == pytest.approx(64.17, abs=0.05)  # Abbe number Vd
    assert float(I.n_k_at(silica, 587.56)[0]) == pytest.approx(1.4585, abs=1e-4)
    # formulas are evaluated directly, not interpolated from the stored samples
    wl = np.array([301.7, 433.3, 1234.5])
    np.testing.assert_allclose(I.n_k_at(silica, wl)[0], I.sellmeier_n(1, silica.formula[1], wl), rtol=0)
    assert bk7.k.max() < 1e-5 and np.all(silica.k == 0.0)


def test_out_of_range_wavelengths_are_refused():
    with pytest.raises(ShadelabError, match="outside the data"):
        I.n_k_at(I.load_ior(BK7), [250.0, 500.0])


def test_bad_files(tmp_path):
    with pytest.raises(ShadelabError, match="not found"):
        I.load_ior(tmp_path / "missing.yml")
    bad_type = tmp_path / "bad_type.yml"
    bad_type.write_text("DATA:\n  - type: formula 5\n    coefficients: 1 2 3\n")
    with pytest.raises(ShadelabError, match=r"bad_type\.yml.*formula 5.*not supported"):
        I.load_ior(bad_type)
    ragged = tmp_path / "ragged.yml"
    ragged.write_text("DATA:\n  - type: tabulated nk\n    data: |\n        0.4 1.0 2.0\n        0.5 1.1\n")
    with pytest.raises(ShadelabError, match="rows of 3 numbers"):
        I.load_ior(ragged)
    no_n = tmp_path / "no_n.yml"
    no_n.write_text("DATA:\n  - type: tabulated k\n    data: |\n        0.4 2.0\n        0.5 2.1\n")
    with pytest.raises(ShadelabError, match="no refractive index"):
        I.load_ior(no_n)


def test_fallback_parser_agrees_with_yaml():
    yaml = pytest.importorskip("yaml")
    for path in sorted(DATA.glob("*.yml")):
        text = path.read_text(encoding="utf-8")
        ours = I._parse_data_entries(text)
        theirs = yaml.safe_load(text)["DATA"]
        assert len(ours) == len(theirs)
        for a, b in zip(ours, theirs, strict=True):
            assert a["type"] == b["type"]
            for key in ("data", "coefficients", "wavelength_range"):
                if key in b:
                    np.testing.assert_array_equal(
                        [float(v) for v in a[key].split()], [float(v) for v in str(b[key]).split()]
                    )


def test_load_without_pyyaml(monkeypatch):
    with_yaml = [I.load_ior(path) for path in (GOLD, BK7, SILICA)]
    monkeypatch.setitem(sys.modules, "yaml", None)  # makes `import yaml` fail
    for ref, path in zip(with_yaml, (GOLD, BK7, SILICA), strict=True):
        m = I.load_ior(path)
        np.testing.assert_array_equal(m.wavelength_nm, ref.wavelength_nm)
        np.testing.assert_array_equal(m.n, ref.n)
        np.testing.assert_array_equal(m.k, ref.k)


def test_spectral_fresnel_closed_forms():
    n, k = 0.2, 3.4
    assert I.conductor_reflectance_spectral(1.0, n, k) == pytest.approx(
        ((n - 1) ** 2 + k**2) / ((n + 1) ** 2 + k**2), rel=1e-12
    )
    assert I.conductor_reflectance_spectral(1e-9, n, k) == pytest.approx(1.0, abs=1e-6)  # grazing
    eta = 1.5  # dielectric: at Brewster's angle only s-polarised light reflects
    cos_b = 1.0 / np.sqrt(1.0 + eta * eta)
    r_s = (eta * eta - 1.0) / (eta * eta + 1.0)
    assert I.conductor_reflectance_spectral(cos_b, eta, 0.0) == pytest.approx(0.5 * r_s * r_s, rel=1e-12)
    mu = np.linspace(0.05, 1.0, 7)
    assert I.conductor_reflectance_spectral(mu[:, None], np.ones(4), np.zeros(4)) == pytest.approx(0.0)


def test_spectral_reference_matches_compiled_fresnel():
    fresnel = pytest.importorskip("shadelab.brdf.fresnel")
    rng = np.random.default_rng(7)
    for _ in range(200):
        mu, n, k = rng.uniform(0.0, 1.0), rng.uniform(0.05, 4.0), rng.uniform(0.0, 10.0)
        ref = float(I.conductor_reflectance_spectral(mu, n, k))
        assert fresnel.conductor(mu, n, k) == pytest.approx(ref, abs=1e-9)
        assert fresnel.dielectric(mu, n + 1.0) == pytest.approx(
            float(I.conductor_reflectance_spectral(mu, n + 1.0, 0.0)), abs=1e-9
        )


def test_rgb_integration_is_normalised_and_linear():
    wl, weights = I._channel_weights()
    assert wl[0] == 360.0 and wl[-1] == 780.0 and weights.shape == (3, wl.size)
    np.testing.assert_allclose(I.spectrum_to_rgb(np.ones(wl.size)), 1.0, rtol=1e-12)
    np.testing.assert_allclose(I.spectrum_to_rgb(np.full((2, wl.size), 0.3)), 0.3, rtol=1e-12)
    # a spectrum that reflects only long wavelengths is red
    red = I.spectrum_to_rgb((wl > 600).astype(float))
    assert red[0] > 0.5 > red[1] and red[2] < 0.05


def test_f0_rgb_of_the_metals():
    f0 = {}
    for name in METALS:
        with I.data_path(I.CONDUCTOR_FILES[name]) as path:
            f0[name] = I.f0_rgb(I.load_ior(path))
    assert f0["gold"][0] > 1.0  # gold's colour lies outside the sRGB gamut
    assert f0["gold"][0] > f0["gold"][1] > f0["gold"][2]
    assert f0["copper"][0] > f0["copper"][1] > f0["copper"][2]
    assert np.all(f0["silver"] > 0.97)
    # the lecture's table and the measured spectra agree to within 0.11 on every channel
    for name in METALS:
        np.testing.assert_allclose(f0[name], P.get_preset(name).f0_linear, atol=0.11, err_msg=name)
    np.testing.assert_allclose(f0["aluminium"], P.get_preset("aluminium").f0_linear, atol=0.01)


def test_fresnel_rgb_rises_to_one_at_grazing():
    with I.data_path("Cu_Johnson.yml") as path:
        cu = I.load_ior(path)
    rgb = I.fresnel_rgb(cu, np.array([[1.0, 0.5], [0.1, 1e-6]]))
    assert rgb.shape == (2, 2, 3)
    np.testing.assert_allclose(rgb[0, 0], I.f0_rgb(cu))
    np.testing.assert_allclose(rgb[1, 1], 1.0, atol=1e-4)


def test_conductor_fit_reproduces_f0_and_the_angular_curve():
    for name in METALS:
        with I.data_path(I.CONDUCTOR_FILES[name]) as path:
            m = I.load_ior(path)
        fit = I.fit_conductor(m)
        f0_target = np.minimum(I.f0_rgb(m), I.F_MAX)
        np.testing.assert_allclose(
            I.conductor_reflectance_spectral(1.0, fit.eta, fit.k), f0_target, atol=1e-9
        )
        assert np.all(fit.max_abs_error < 0.01), (name, fit.max_abs_error)
        assert np.all(fit.eta > 0.0) and np.all(fit.k > 0.0)
        assert list(fit.clipped) == ([True, False, False] if name == "gold" else [False] * 3)


def test_conductor_preset():
    spec = I.conductor_preset("copper")
    assert spec["type"] == "conductor" and len(spec["eta"]) == 3 and len(spec["k"]) == 3
    assert I.conductor_preset("Aluminum") == I.conductor_preset("aluminium")
    with I.data_path("Cu_Johnson.yml") as path:
        eta, k = I.conductor_rgb(I.load_ior(path))
    np.testing.assert_allclose(spec["eta"], eta)
    np.testing.assert_allclose(spec["k"], k)
    with pytest.raises(ShadelabError, match="expected one of"):
        I.conductor_preset("lead")


def test_shipped_data_matches_test_copy():
    with I.data_path("Au_Johnson.yml") as path:
        assert Path(path).read_bytes() == GOLD.read_bytes()
        assert (Path(path).parent / "LICENSE_CC0.txt").is_file()
