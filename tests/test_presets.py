"""Fresnel presets: the lecture's F0 table, its sRGB column, and the specs built from it."""

import numpy as np
import pytest

from shadelab.brdf import presets as P
from shadelab.errors import ShadelabError

TABLE_LINEAR = {
    "gold": (1.00, 0.71, 0.29),
    "silver": (0.95, 0.93, 0.88),
    "copper": (0.95, 0.64, 0.54),
    "iron": (0.56, 0.57, 0.58),
    "aluminium": (0.91, 0.92, 0.92),
    "water": (0.02,) * 3,
    "plastic-low": (0.03,) * 3,
    "plastic-high": (0.05,) * 3,
    "glass-high": (0.08,) * 3,
    "diamond": (0.17,) * 3,
}


def test_table_values_and_kinds():
    for name, f0 in TABLE_LINEAR.items():
        p = P.get_preset(name)
        assert p.name == name
        np.testing.assert_array_equal(p.f0_linear, f0)
        assert p.f0_linear.shape == (3,) and p.f0_srgb_table.shape == (3,)
        assert p.kind == (
            "metal" if name in ("gold", "silver", "copper", "iron", "aluminium") else "insulator"
        )
    np.testing.assert_array_equal(P.get_preset("gold").f0_srgb_table, (1.00, 0.86, 0.57))
    np.testing.assert_array_equal(P.get_preset("diamond").f0_srgb_table, (0.45,) * 3)


def test_aliases_resolve_to_the_same_preset():
    assert P.PRESETS["aluminum"] is P.PRESETS["aluminium"]
    assert P.PRESETS["glass-low"] is P.PRESETS["plastic-low"]
    assert P.PRESETS["ruby"] is P.PRESETS["glass-high"]
    assert P.get_preset("Aluminum") is P.PRESETS["aluminium"]
    assert P.get_preset("plastic_low") is P.get_preset("Plastic Low")
    assert set(P.PRESETS) == set(TABLE_LINEAR) | {"aluminum", "glass-low", "ruby"}


def test_presets_are_immutable():
    p = P.get_preset("gold")
    with pytest.raises(AttributeError):
        p.name = "lead"
    with pytest.raises(ValueError):
        p.f0_linear[0] = 0.0


def test_unknown_preset_lists_names_and_suggests():
    with pytest.raises(ShadelabError, match="did you mean 'gold'") as err:
        P.get_preset("gld")
    msg = str(err.value)
    assert "'gld'" in msg and "diamond" in msg and "aluminum" in msg and "\n" not in msg
    with pytest.raises(ValueError):
        P.get_preset("unobtainium")


def test_eta_from_f0_inverts_normal_incidence_fresnel():
    for f0 in (0.02, 0.03, 0.05, 0.08, 0.17):
        eta = P.eta_from_f0(f0)
        assert ((eta - 1.0) / (eta + 1.0)) ** 2 == pytest.approx(f0, rel=1e-12)
    assert P.eta_from_f0(0.02) == pytest.approx(1.3294, abs=1e-4)  # water, n = 1.33
    assert P.eta_from_f0(0.17) == pytest.approx(2.403, abs=1e-3)  # diamond, n = 2.42
    with pytest.raises(ShadelabError, match="f0"):
        P.eta_from_f0(1.0)


def test_fresnel_spec_shapes():
    assert P.fresnel_spec("copper") == {"type": "schlick", "f0": [0.95, 0.64, 0.54]}
    spec = P.fresnel_spec("water")
    assert spec["type"] == "dielectric" and set(spec) == {"type", "eta"}
    assert spec["eta"] == pytest.approx(P.eta_from_f0(0.02))


def test_material_spec_shapes():
    gold = P.material_spec("gold")
    assert gold == {
        "brdf": "microfacet",
        "distribution": "ggx",
        "alpha": 0.25,
        "fresnel": {"type": "schlick", "f0": [1.0, 0.71, 0.29]},
    }
    ruby = P.material_spec("ruby")
    assert ruby["brdf"] == "plastic" and ruby["albedo"] == [0.5, 0.5, 0.5] and ruby["alpha"] == 0.1
    assert ruby["eta"] == pytest.approx(P.eta_from_f0(0.08))


def test_dielectric_preset_reproduces_f0_with_the_compiled_fresnel():
    fresnel = pytest.importorskip("shadelab.brdf.fresnel")
    for name in ("water", "plastic-low", "plastic-high", "glass-high", "diamond"):
        eta = P.fresnel_spec(name)["eta"]
        assert fresnel.dielectric(1.0, eta) == pytest.approx(TABLE_LINEAR[name][0], rel=1e-9)


def test_material_specs_build_brdfs():
    from shadelab.brdf import from_spec
    from shadelab.brdf import record as R

    for name in ("gold", "aluminum", "water", "diamond"):
        b = from_spec(P.material_spec(name))
        if P.get_preset(name).kind == "metal":
            assert b.record[R.FRESNEL_TYPE] == R.FRESNEL_SCHLICK
            np.testing.assert_allclose(b.record[R.FRESNEL_A : R.FRESNEL_A + 3], P.get_preset(name).f0_linear)
        else:
            assert b.record[R.ETA] == pytest.approx(P.fresnel_spec(name)["eta"])


def test_srgb_check_finds_the_one_disagreeing_row():
    rows = P.srgb_check()
    assert [r["name"] for r in rows] == list(TABLE_LINEAR)
    bad = [r for r in rows if not r["agrees"]]
    assert [r["name"] for r in bad] == ["plastic-low"]
    assert bad[0]["srgb_encoded"][0] == pytest.approx(0.1897, abs=1e-4)  # the table prints 0.21
    assert bad[0]["max_abs_diff"] == pytest.approx(0.0203, abs=1e-4)
    for r in rows:
        assert r["max_abs_diff"] == pytest.approx(np.max(np.abs(r["srgb_encoded"] - r["srgb_table"])))
        if r["agrees"]:
            assert r["max_abs_diff"] <= 0.01


@pytest.mark.parametrize(
    "word, rows", [("glass", ("glass-low", "glass-high")), ("Plastic", ("plastic-low", "plastic-high"))]
)
def test_the_lecture_range_words_are_refused_with_the_rows_to_choose_from(word, rows):
    from shadelab.brdf import from_spec

    with pytest.raises(ShadelabError) as e:
        from_spec({"brdf": "microfacet", "fresnel": word})
    message = str(e.value)
    assert "range of the lecture's F0 table" in message and all(repr(r) in message for r in rows)
