"""``brdf.spec.PARAMS``: the one table of parameters agrees with what ``from_spec`` accepts and refuses."""

from __future__ import annotations

import numpy as np
import pytest

from shadelab.brdf import from_spec
from shadelab.brdf.spec import COMMON_PARAMS, MODEL_KEYS, PARAMS, param
from shadelab.errors import ShadelabError

CASES = [
    (model, p) for model, params in PARAMS.items() if model != "measured" for p in params + COMMON_PARAMS
]


def test_model_keys_are_the_table_order():
    assert MODEL_KEYS == {model: tuple(p.name for p in params) for model, params in PARAMS.items()}
    assert MODEL_KEYS["plastic"] == (
        "albedo",
        "eta",
        "distribution",
        "alpha",
        "alpha_u",
        "alpha_v",
        "shadowing",
    )


@pytest.mark.parametrize("model,p", CASES, ids=[f"{m}.{p.name}" for m, p in CASES])
def test_each_parameter_default_and_range(model, p):
    if p.default is not None and p.kind != "fresnel":
        value = np.asarray(p.default, float).tolist() if p.kind == "rgb" else p.default
        assert from_spec({"brdf": model, p.name: value}).record is not None
    if p.kind in ("rgb", "number"):
        if p.hi is not None:
            with pytest.raises(ShadelabError, match=f"{p.name} = "):
                from_spec({"brdf": model, p.name: p.hi + 0.01})
        if p.lo is not None:
            named = "alpha_[uv]" if p.name in ("alpha_u", "alpha_v") else p.name  # each defaults to the other
            with pytest.raises(ShadelabError, match=f"{named} = "):
                from_spec({"brdf": model, p.name: p.lo - 0.01})
            if p.strict_lo:
                with pytest.raises(ShadelabError, match="must be > 0"):
                    from_spec({"brdf": model, p.name: p.lo})
            elif p.name not in ("alpha_u", "alpha_v"):
                from_spec({"brdf": model, p.name: p.lo})
        if p.soft_hi is not None:
            assert p.hi is None
            from_spec({"brdf": model, p.name: p.soft_hi * 2})  # a slider's top is no limit
    if p.kind == "choice":
        for choice in p.choices:
            from_spec({"brdf": model, p.name: choice})
        with pytest.raises(ShadelabError, match="unknown"):
            from_spec({"brdf": model, p.name: "nonsense"})


def test_defaults_are_the_built_records():
    default = from_spec("metallic-roughness").record
    explicit = {p.name: p.default for p in PARAMS["metallic-roughness"]}
    np.testing.assert_array_equal(from_spec({"brdf": "metallic-roughness", **explicit}).record, default)
    assert param("plastic", "alpha").default == 0.1 and param("microfacet", "alpha").default == 0.3
    with pytest.raises(KeyError):
        param("lambert", "kd")
