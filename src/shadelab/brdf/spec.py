"""``from_spec``: build any BRDF from the keys a scene file's material table uses.

A spec is a dict such as ``{"brdf": "microfacet", "distribution": "ggx", "alpha": 0.3,
"fresnel": "gold"}``, or just a name (a model with its defaults, or a preset such as "gold" or "water").
Unknown names or keys and out-of-range values raise :class:`~shadelab.errors.ShadelabError` (a
ValueError) naming the key, the value and what is allowed.
"""

from __future__ import annotations

import difflib
import functools
import json
import math
from pathlib import Path

import numpy as np

from .. import validate
from ..errors import ShadelabError
from . import record as R
from .models import BRDF
from .sampling import luminance
from .tables import fill_tables

DISTRIBUTIONS = {"ggx": R.DIST_GGX, "beckmann": R.DIST_BECKMANN, "blinn-phong": R.DIST_BLINN_PHONG}
SHADOWING = {
    "smith-correlated": R.SHADOW_SMITH_CORRELATED,
    "smith-separable": R.SHADOW_SMITH_SEPARABLE,
    "cook-torrance": R.SHADOW_COOK_TORRANCE,
    "schlick": R.SHADOW_SCHLICK,
}
_ROUGH_KEYS = ("distribution", "alpha", "alpha_u", "alpha_v", "shadowing")
MODEL_KEYS = {
    "lambert": ("albedo",),
    "phong": ("kd", "ks", "exponent", "normalized"),
    "blinn-phong": ("kd", "ks", "exponent", "normalized"),
    "mirror": ("fresnel",),
    "microfacet": _ROUGH_KEYS + ("fresnel", "multiscatter"),
    "plastic": ("albedo", "eta") + _ROUGH_KEYS,
    "metallic-roughness": ("base_color", "metallic", "roughness", "reflectance"),
    "measured": ("file",),
    "dielectric": ("eta",),
}
ALIASES = {"glass": "dielectric", "ggx": "microfacet", "beckmann": "microfacet", "blinn": "blinn-phong"}
COMMON_KEYS = ("brdf", "ka")
FRESNEL_TYPES = {
    "none": ("type",),
    "schlick": ("type", "f0"),
    "dielectric": ("type", "eta"),
    "conductor": ("type", "eta", "k", "file"),
}


def _names_list() -> str:
    from .presets import PRESETS

    return ", ".join(list(MODEL_KEYS) + sorted(set(PRESETS)))


def _suggest(word: str, options) -> str:
    near = difflib.get_close_matches(str(word), list(options), n=1)
    return f" (did you mean {near[0]!r}?)" if near else ""


def _rgb(
    spec: dict, key: str, default, lo: float = 0.0, hi: float | None = 1.0, where: str = ""
) -> np.ndarray:
    value = spec.get(key, default)
    try:
        arr = np.asarray(value)
        arr = None if arr.dtype.kind not in "iuf" else arr.astype(np.float64)  # not "0.5", not true
        arr = (
            np.broadcast_to(arr, (3,)).copy()
            if arr is not None and arr.ndim <= 1 and arr.size in (1, 3)
            else None
        )
    except (TypeError, ValueError, OverflowError):
        arr = None
    if arr is None:
        raise ShadelabError(f"{where}{key} = {value!r}: expected a number or a list of 3 numbers")
    if not np.all(np.isfinite(arr)) or np.any(arr < lo) or (hi is not None and np.any(arr > hi)):
        rng = f"[{lo:g}, {hi:g}]" if hi is not None else f">= {lo:g}"
        raise ShadelabError(f"{where}{key} = {value!r}: each value must be in {rng}")
    return arr


def _number(
    spec: dict, key: str, default, lo=None, hi=None, where: str = "", strict_lo: bool = False
) -> float:
    value = spec.get(key, default)
    try:
        finite = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
    except OverflowError:  # an int beyond the float range, such as 10**400
        finite = False
    if not finite:
        raise ShadelabError(f"{where}{key} = {validate.shown(value)}: expected a finite number")
    v = float(value)
    if lo is not None and (v < lo or (strict_lo and v <= lo)):
        raise ShadelabError(f"{where}{key} = {value!r}: must be {'>' if strict_lo else '>='} {lo:g}")
    if hi is not None and v > hi:
        raise ShadelabError(f"{where}{key} = {value!r}: must be <= {hi:g}")
    return v


def _flag(spec: dict, key: str, default: bool, where: str) -> bool:
    value = spec.get(key, default)
    if not isinstance(value, bool):
        raise ShadelabError(f"{where}{key} = {value!r}: expected true or false")
    return value


def _choice(spec: dict, key: str, table: dict, default: str, where: str) -> int:
    value = validate.name(spec.get(key, default), f"{where}{key}")
    if value not in table:
        raise ShadelabError(
            f"{where}{key} = {value!r}: unknown{_suggest(value, table)}; known: {', '.join(table)}"
        )
    return table[value]


def _fresnel_into(rec: np.ndarray, fresnel, where: str) -> None:
    """Write a ``fresnel`` spec (dict or preset name) into a record."""
    if isinstance(fresnel, str):
        from .presets import fresnel_spec

        try:
            fresnel = fresnel_spec(fresnel)
        except ValueError as e:
            raise ShadelabError(f"{where}fresnel = {fresnel!r}: {e}") from None
    if not isinstance(fresnel, dict):
        raise ShadelabError(f"{where}fresnel = {fresnel!r}: expected a table with 'type' or a preset name")
    kind = fresnel.get("type")
    if not isinstance(kind, str | None):
        validate.name(kind, f"{where}fresnel.type")
    if kind not in FRESNEL_TYPES:
        raise ShadelabError(
            f"{where}fresnel.type = {kind!r}: unknown{_suggest(kind, FRESNEL_TYPES)}; "
            f"known: {', '.join(FRESNEL_TYPES)}"
        )
    _check_keys(fresnel, FRESNEL_TYPES[kind], f"{where}fresnel ({kind}): ")
    w = f"{where}fresnel."
    if kind == "none":
        rec[R.FRESNEL_TYPE] = R.FRESNEL_NONE
    elif kind == "schlick":
        rec[R.FRESNEL_TYPE] = R.FRESNEL_SCHLICK
        rec[R.FRESNEL_A : R.FRESNEL_A + 3] = _rgb(fresnel, "f0", 0.04, where=w)
    elif kind == "dielectric":
        rec[R.FRESNEL_TYPE] = R.FRESNEL_DIELECTRIC
        rec[R.ETA] = _number(fresnel, "eta", 1.5, lo=0.0, strict_lo=True, where=w)
    else:
        rec[R.FRESNEL_TYPE] = R.FRESNEL_CONDUCTOR
        if "file" in fresnel:
            from .ior import conductor_rgb, load_ior

            eta, k = conductor_rgb(load_ior(validate.name(fresnel["file"], f"{w}file")))
        else:
            eta = _rgb(fresnel, "eta", 1.0, lo=0.0, hi=None, where=w)
            k = _rgb(fresnel, "k", 0.0, lo=0.0, hi=None, where=w)
            if np.any(eta <= 0.0):
                raise ShadelabError(f"{w}eta = {fresnel.get('eta')!r}: must be > 0")
        rec[R.FRESNEL_A : R.FRESNEL_A + 3] = eta
        rec[R.FRESNEL_K : R.FRESNEL_K + 3] = k


def _check_keys(spec: dict, allowed, where: str) -> None:
    for key in spec:
        if key not in allowed:
            raise ShadelabError(
                f"{where}unknown key {key!r}{_suggest(key, allowed)}; known keys: {', '.join(allowed)}"
            )


def _roughness_into(rec: np.ndarray, spec: dict, where: str, default_alpha: float) -> float:
    rec[R.DIST] = _choice(spec, "distribution", DISTRIBUTIONS, "ggx", where)
    rec[R.SHADOW] = _choice(spec, "shadowing", SHADOWING, "smith-correlated", where)
    if "alpha_u" in spec or "alpha_v" in spec:
        if "alpha" in spec:
            raise ShadelabError(f"{where}give either alpha or alpha_u + alpha_v, not both")
        au = _number(spec, "alpha_u", spec.get("alpha_v", default_alpha), lo=0.0, where=where)
        av = _number(spec, "alpha_v", spec.get("alpha_u", default_alpha), lo=0.0, where=where)
    else:
        au = av = _number(spec, "alpha", default_alpha, lo=0.0, where=where)
    if rec[R.DIST] == R.DIST_BLINN_PHONG and au != av:
        raise ShadelabError(f"{where}distribution 'blinn-phong' is isotropic: alpha_u must equal alpha_v")
    rec[R.ALPHA_U] = max(au, R.ALPHA_MIN)
    rec[R.ALPHA_V] = max(av, R.ALPHA_MIN)
    return max(au, av)  # an ideal mirror only when both are below ALPHA_MIN (each is clamped to it)


def _build(spec: dict, base_dir: str | None) -> tuple[np.ndarray, np.ndarray]:
    name = ALIASES.get(spec["brdf"], spec["brdf"])
    where = f"brdf {spec['brdf']!r}: "
    _check_keys(spec, COMMON_KEYS + MODEL_KEYS[name], where)
    blob = np.zeros(0)
    if name == "lambert":
        rec = R.new_record(R.LAMBERT)
        rec[R.COLOR_A : R.COLOR_A + 3] = _rgb(spec, "albedo", 0.8, where=where)
    elif name in ("phong", "blinn-phong"):
        rec = R.new_record(R.PHONG if name == "phong" else R.BLINN_PHONG)
        kd = _rgb(spec, "kd", 0.5, where=where)
        ks = _rgb(spec, "ks", 0.5, where=where)
        rec[R.COLOR_A : R.COLOR_A + 3] = kd
        rec[R.COLOR_B : R.COLOR_B + 3] = ks
        rec[R.EXPONENT] = _number(spec, "exponent", 32.0, lo=0.0, where=where)
        rec[R.NORMALIZED] = float(_flag(spec, "normalized", False, where))
        lk, ls = luminance(*kd), luminance(*ks)
        rec[R.SPEC_WEIGHT] = ls / (lk + ls) if lk + ls > 0 else 0.5
        rec[R.KA : R.KA + 3] = kd
        rec[R.HAS_KA] = 1.0
    elif name == "mirror":
        rec = R.new_record(R.MIRROR)
        rec[R.IS_DELTA] = 1.0
        _fresnel_into(rec, spec.get("fresnel", {"type": "none"}), where)
    elif name == "microfacet":
        rec = R.new_record(R.MICROFACET)
        _fresnel_into(rec, spec.get("fresnel", {"type": "schlick", "f0": [0.91, 0.92, 0.92]}), where)
        if _roughness_into(rec, spec, where, 0.3) < R.ALPHA_MIN:
            rec[R.MODEL] = R.MIRROR
            rec[R.IS_DELTA] = 1.0
        rec[R.MULTISCATTER] = float(_flag(spec, "multiscatter", False, where))
    elif name == "plastic":
        rec = R.new_record(R.PLASTIC)
        rec[R.COLOR_A : R.COLOR_A + 3] = _rgb(spec, "albedo", 0.5, where=where)
        _roughness_into(rec, spec, where, 0.1)
        rec[R.FRESNEL_TYPE] = R.FRESNEL_DIELECTRIC
        rec[R.ETA] = _number(spec, "eta", 1.5, lo=0.0, strict_lo=True, where=where)
    elif name == "metallic-roughness":
        rec = R.new_record(R.METALLIC_ROUGHNESS)
        base = _rgb(spec, "base_color", 0.8, where=where)
        metallic = _number(spec, "metallic", 0.0, lo=0.0, hi=1.0, where=where)
        roughness = _number(spec, "roughness", 0.5, lo=0.0, hi=1.0, where=where)
        reflectance = _number(spec, "reflectance", 0.5, lo=0.0, hi=1.0, where=where)
        rec[R.COLOR_A : R.COLOR_A + 3] = base
        rec[R.METALLIC] = metallic
        rec[R.ALPHA_U] = rec[R.ALPHA_V] = max(roughness * roughness, R.ALPHA_MIN)
        rec[R.FRESNEL_TYPE] = R.FRESNEL_SCHLICK
        rec[R.F0_DIELECTRIC] = 0.16 * reflectance**2
        rec[R.FRESNEL_A : R.FRESNEL_A + 3] = (1.0 - metallic) * rec[R.F0_DIELECTRIC] + metallic * base
    elif name == "measured":
        from .merl import read_merl

        if "file" not in spec:
            raise ShadelabError(f"{where}missing key 'file' (a MERL .binary file)")
        path = Path(spec["file"])
        if base_dir is not None and not path.is_absolute():
            path = Path(base_dir) / path
        rec = R.new_record(R.MEASURED)
        blob = read_merl(path)
    else:  # dielectric
        rec = R.new_record(R.DIELECTRIC)
        rec[R.IS_DELTA] = 1.0
        eta = spec.get("eta", 1.5)
        if isinstance(eta, str):  # an insulator preset: "water", "diamond", "glass-high", ...
            from .presets import eta_from_f0, get_preset

            eta = eta_from_f0(float(get_preset(eta).f0_linear[0]))
        rec[R.ETA] = _number({"eta": eta}, "eta", 1.5, lo=0.0, strict_lo=True, where=where)
    if "ka" in spec:
        rec[R.KA : R.KA + 3] = _rgb(spec, "ka", 0.0, where=where)
        rec[R.HAS_KA] = 1.0
    fill_tables(rec, blob)
    return rec, blob


@functools.lru_cache(maxsize=256)
def _build_cached(key: str, base_dir: str | None) -> tuple[np.ndarray, np.ndarray]:
    return _build(json.loads(key), base_dir)


def _resolve(spec) -> dict:
    """Turn a name or a preset-based spec into a plain model spec."""
    if isinstance(spec, str):
        spec = {"brdf": spec}
    if not isinstance(spec, dict):
        raise ShadelabError(f"a material spec must be a table (dict) or a name, got {spec!r}")
    if "brdf" not in spec:
        raise ShadelabError(f"material spec {spec!r}: missing key 'brdf'; known names: {_names_list()}")
    name = validate.name(spec["brdf"], "brdf")
    if name in MODEL_KEYS or name in ALIASES:
        out = dict(spec)
        if name in ("ggx", "beckmann"):
            out.setdefault("distribution", name)
        return out
    from .presets import PRESETS, material_spec

    if isinstance(name, str) and name.lower().replace("_", "-").replace(" ", "-") in PRESETS:
        base = material_spec(name)
        extra = {k: v for k, v in spec.items() if k != "brdf"}
        return {**base, **extra}
    raise ShadelabError(
        f"brdf = {name!r}: unknown model{_suggest(name, list(MODEL_KEYS) + list(PRESETS))}; "
        f"known names: {_names_list()}"
    )


def from_spec(spec, base_dir: str | None = None) -> BRDF:
    """Build a BRDF from a spec dict (scene-file keys) or a model / preset name.

    base_dir : folder against which a measured BRDF's relative ``file`` is resolved.
    """
    plain = _resolve(spec)
    try:
        key = json.dumps(plain, sort_keys=True)
    except TypeError as e:
        raise ShadelabError(
            f"material spec {spec!r}: values must be numbers, strings, lists or tables ({e})"
        ) from None
    rec, blob = _build_cached(key, None if base_dir is None else str(base_dir))
    name = ALIASES.get(plain["brdf"], plain["brdf"])
    return BRDF(name, plain, rec.copy(), blob)
