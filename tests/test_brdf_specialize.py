"""The kernels compiled for one model (and in float32) by shadelab.brdf.specialize give what the
reference path gives, and the float32 loops are single precision and vectorised."""

from __future__ import annotations

import re

import numpy as np
import pytest

from shadelab.brdf import batch, from_spec, specialize

GOLD = {"type": "conductor", "eta": [0.143, 0.374, 1.442], "k": [3.983, 2.385, 1.603]}
FIXED = [
    {"brdf": "lambert", "albedo": [0.2, 0.5, 0.9]},
    {"brdf": "microfacet", "distribution": "ggx", "alpha": 0.3, "fresnel": GOLD},
    {
        "brdf": "microfacet",
        "distribution": "ggx",
        "alpha_u": 0.15,
        "alpha_v": 0.6,
        "shadowing": "smith-separable",
        "fresnel": {"type": "schlick", "f0": [0.9, 0.6, 0.3]},
    },
    {
        "brdf": "microfacet",
        "distribution": "beckmann",
        "alpha": 0.4,
        "fresnel": {"type": "dielectric", "eta": 1.6},
    },
    {"brdf": "microfacet", "distribution": "blinn-phong", "alpha": 0.5, "shadowing": "cook-torrance"},
    {"brdf": "microfacet", "distribution": "ggx", "alpha": 0.8, "shadowing": "schlick", "multiscatter": True},
    {"brdf": "phong", "kd": 0.4, "ks": 0.3, "exponent": 20.0},
    {"brdf": "blinn-phong", "kd": [0.6, 0.4, 0.3], "ks": 0.3, "exponent": 48.0, "normalized": True},
    {"brdf": "blinn-phong", "kd": 0.5, "ks": 0.2, "exponent": 12.5},  # pow: no whole exponent
]
GENERIC = [
    {"brdf": "plastic", "albedo": [0.6, 0.2, 0.1], "alpha": 0.2},
    {"brdf": "metallic-roughness", "base_color": [0.9, 0.5, 0.2], "metallic": 0.5, "roughness": 0.4},
]


def directions(rng, n: int) -> np.ndarray:
    """(n, 3) unit vectors over the whole sphere: a quarter of the pairs have both above the horizon."""
    w = rng.normal(size=(n, 3))
    return w / np.linalg.norm(w, axis=1, keepdims=True)


def reference(brdf, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
    """f_r through batch.rows as compiled generically, the dispatching reference loop, float64."""
    out = np.empty(wi.shape)
    batch.rows(brdf.record, brdf._blob(), wi.ravel(), wo.ravel(), out.ravel())
    return out


@pytest.fixture(scope="module")
def pairs():
    rng = np.random.default_rng(21)
    n = 2 * batch.CHUNK + 37
    return directions(rng, n), directions(rng, n)


@pytest.mark.parametrize("spec", FIXED + GENERIC, ids=lambda s: f"{s['brdf']}-{s.get('distribution', '')}")
def test_the_model_kernels_equal_the_reference_path(spec, pairs, monkeypatch):
    """float64 through BRDF.eval (the kernel compiled for the model where there is one) against
    the reference loop, and float32 within single-precision rounding of it. Lambert, the GGX conductor and the
    multiple-scattering lobe (tables indexed at run time) also through BRDF.eval_soa and the float32
    kernels compiled for them; the other models' float32 through the generic float32 kernel (each compiled
    kernel costs seconds)."""
    wi, wo = pairs
    brdf = from_spec(spec)
    ref = reference(brdf, wi, wo)
    lit = (wi[:, 2] > 0) & (wo[:, 2] > 0)
    assert 0.2 < lit.mean() < 0.3 and ref[lit].max() > 0.0
    monkeypatch.setattr(batch, "FIXED_MIN_PAIRS", 1)
    assert bool(batch.fixed_ids(brdf.record)) == (spec in FIXED)
    np.testing.assert_allclose(brdf.eval(wi, wo), ref, rtol=1e-12, atol=1e-14, err_msg=str(spec))
    if spec not in (FIXED[0], FIXED[1], FIXED[-1]):
        monkeypatch.setattr(batch, "FIXED_MIN_PAIRS", len(wi) + 1)
    else:
        soa = brdf.eval_soa(wi.T, wo.T).T
        np.testing.assert_allclose(soa, ref, rtol=1e-12, atol=1e-14, err_msg=str(spec))
    single = brdf.eval(wi.astype(np.float32), wo.astype(np.float32))
    single_soa = brdf.eval_soa(np.ascontiguousarray(wi.T, np.float32), np.ascontiguousarray(wo.T, np.float32))
    assert single.dtype == single_soa.dtype == np.float32
    scale = np.abs(ref).max(axis=1, keepdims=True)
    for got in (single, single_soa.T):
        error = np.abs(got - ref) - (1e-4 * np.abs(ref) + 1e-5 * scale + 1e-30)
        assert error.max() <= 0.0, f"{spec}: float32 off by {error.max():.3g} beyond its tolerance"
        assert not got[~lit].any()


def test_phong_kernels_drop_pow_only_for_whole_exponents():
    ids = [batch.fixed_ids(from_spec(spec).record) for spec in FIXED[-3:]]
    assert [i["FIXED_WHOLE_EXPONENT"] for i in ids] == [1, 1, 0]
    high = from_spec({"brdf": "phong", "exponent": 2000.0}).record
    assert batch.fixed_ids(high)["FIXED_WHOLE_EXPONENT"] == 0


def test_eval_soa_checks_its_arrays():
    brdf = from_spec({"brdf": "lambert"})
    with pytest.raises(ValueError, match=r"shape \(3, N\)"):
        brdf.eval_soa(np.zeros((5, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="out must be a C-contiguous float64 array of shape"):
        brdf.eval_soa(np.zeros((3, 5)), np.zeros((3, 5)), out=np.zeros((3, 4)))


FLOAT32_IR = """
import json, sys
import numpy as np
from shadelab.brdf import batch, from_spec, specialize
brdf = from_spec(json.loads(sys.argv[1]))
kernel = specialize.variant(batch.rows_soa, np.float32, batch.fixed_ids(brdf.record))
rows = [np.full(64, v, np.float32) for v in (0.0, 0.6, 0.8, 0.6, 0.0, 0.8, 0.0, 0.0, 0.0)]
kernel(brdf.record.astype(np.float32), np.zeros(1, np.float32), *rows)
print(float(rows[6][0]))
print("\\n".join(kernel.inspect_llvm().values()))
"""


@pytest.mark.parametrize("spec", FIXED[:2], ids=["lambert", "ggx-conductor"])
def test_the_float32_loops_are_single_precision_and_vectorised(spec, tmp_path):
    """The float32 kernel of a fixed model does no float64 arithmetic, and LLVM vectorised its loop.
    Compiled in a process of its own with an empty Numba cache: code loaded from the cache has no IR
    to inspect."""
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "SHADELAB_CACHE_DIR": str(tmp_path)}  # outranks NUMBA_CACHE_DIR, if either is set
    result = subprocess.run(
        [sys.executable, "-c", FLOAT32_IR, json.dumps(spec)], env=env, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr[-2000:]
    first, ir = result.stdout.split("\n", 1)
    assert float(first) > 0.0
    assert not re.search(r"\b(fadd|fsub|fmul|fdiv)\b[a-z ]* (<\d+ x )?double\b", ir)
    assert "llvm.sqrt.f64" not in ir and "fpext" not in ir
    assert re.search(r"<\d+ x float>", ir), "the loop was not vectorised"
    if "microfacet" in spec["brdf"]:
        assert re.search(r"llvm\.sqrt\.v\d+f32", ir)


def test_float64_variants_compile_again_only_what_the_ids_change():
    """A float64 variant compiles again the kernels that read a constant or branch on ids (inlined,
    where the ids fold) and calls the others as they are; its values are the reference path's."""
    from shadelab.brdf import microfacet, phong

    brdf = from_spec(FIXED[1])  # GGX conductor
    ids = tuple(sorted(batch.fixed_ids(brdf.record).items()))
    kernel = specialize.variant(batch.rows_soa, np.float64, dict(ids))
    compiled = {key[0]: key[3] for key in specialize._variants if key[1] is np.float64 and key[2] == ids}
    assert compiled[microfacet.single_scatter_scalar] is True  # inlined with its ids fixed
    assert compiled[batch.fixed_eval] is False
    assert microfacet.half_vector not in compiled and phong.cosine_power not in compiled
    rows = [np.full(64, v) for v in (0.0, 0.6, 0.8, 0.6, 0.0, 0.8, 0.0, 0.0, 0.0)]
    kernel(brdf.record, np.zeros(1), *rows)
    reference = [np.zeros(64) for _ in range(3)]
    batch.rows_soa(brdf.record, np.zeros(1), *rows[:6], *reference)
    assert rows[6][0] > 0.0
    np.testing.assert_allclose(rows[6:], reference, rtol=1e-12)


def test_variants_are_cached_on_disk_under_their_own_names():
    """A variant of a cached kernel is cached too (Numba keeps caching on the dispatcher, not in its
    target options), under a name that tells the precision and the ids."""
    from numba.core.caching import NullCache

    ids = batch.fixed_ids(from_spec({"brdf": "lambert"}).record)
    kernel = specialize.variant(batch.eval_batch_soa, np.float32, ids)
    assert not isinstance(kernel._cache, NullCache)
    assert kernel.py_func.__qualname__ == "eval_batch_soa__f32_MO0"
    ggx = batch.fixed_ids(from_spec({"brdf": "microfacet", "distribution": "ggx", "alpha": 0.3}).record)
    assert specialize.variant_tag(np.float64, ggx) == "f64_" + "".join(
        f"{short}{ggx[name]}" for short, name in zip(("D", "F", "MO", "MU", "S"), sorted(ggx), strict=True)
    )
    assert specialize.variant(batch.eval_batch_soa, np.float32, ids) is kernel


def test_constants_are_cast_into_the_single_precision_range():
    f32 = np.float32
    assert specialize.cast_constant(0.5, f32) == f32(0.5) and type(specialize.cast_constant(0.5, f32)) is f32
    assert specialize.cast_constant(1e-300, f32) == np.finfo(f32).tiny
    assert specialize.cast_constant(-1e-300, f32) == -np.finfo(f32).tiny
    assert specialize.cast_constant(1e300, f32) == np.finfo(f32).max
    assert specialize.cast_constant((0.0, (1.0, 2)), f32) == (f32(0.0), (f32(1.0), 2))
    assert specialize.cast_constant(3, f32) == 3 and type(specialize.cast_constant(3, f32)) is int
    assert type(specialize.cast_constant(0.5, np.float64)) is float


def test_variant_refuses_constants_it_could_not_fix():
    """A constant not declared, one no kernel reads, or one read as a module attribute (which a variant
    cannot replace) is an error, not a silently generic kernel."""
    import numba as nb

    from shadelab.brdf import lambert

    with pytest.raises(ValueError, match="FIXED_NOTHING: not declared"):
        specialize.variant(batch.rows, np.float64, {"FIXED_NOTHING": 1})
    with pytest.raises(ValueError, match="reads FIXED_MODEL by name"):
        specialize.variant(lambert.lambert_eval, np.float64, {"FIXED_MODEL": 0})

    @nb.njit
    def reads_an_attribute(x):
        return x + batch.FIXED_MODEL

    with pytest.raises(ValueError, match="reads FIXED_MODEL other than as the module global"):
        specialize.variant(reads_an_attribute, np.float64, {"FIXED_MODEL": 0})
