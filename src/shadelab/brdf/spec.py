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
from dataclasses import dataclass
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


@dataclass(frozen=True)
class Param:
    """One key of a model's material table: the single definition that ``from_spec`` validates against
    and that front ends (``shadelab lab``) build their controls from.

    kind : "rgb" (a number or 3 numbers), "number", "flag", "choice", "fresnel" (a table or preset
        name), "file" (a path)
    default : the value used when the key is left out (None: no default, e.g. ``alpha_u``)
    lo, hi : the allowed closed range (None: unbounded); ``strict_lo`` makes the lower bound open
    choices : the allowed names of a "choice"
    soft_hi : the top of a slider for an unbounded number; larger values are still accepted
    """

    name: str
    kind: str
    default: object = None
    lo: float | None = None
    hi: float | None = None
    strict_lo: bool = False
    choices: tuple[str, ...] = ()
    soft_hi: float | None = None


def _rough_params(default_alpha: float) -> tuple[Param, ...]:
    return (
        Param("distribution", "choice", "ggx", choices=tuple(DISTRIBUTIONS)),
        Param("alpha", "number", default_alpha, lo=0.0, soft_hi=1.0),
        Param("alpha_u", "number", None, lo=0.0, soft_hi=1.0),
        Param("alpha_v", "number", None, lo=0.0, soft_hi=1.0),
        Param("shadowing", "choice", "smith-correlated", choices=tuple(SHADOWING)),
    )


def _phong_params() -> tuple[Param, ...]:
    return (
        Param("kd", "rgb", 0.5, lo=0.0, hi=1.0),
        Param("ks", "rgb", 0.5, lo=0.0, hi=1.0),
        Param("exponent", "number", 32.0, lo=0.0, soft_hi=512.0),
        Param("normalized", "flag", False),
    )


PARAMS: dict[str, tuple[Param, ...]] = {
    "lambert": (Param("albedo", "rgb", 0.8, lo=0.0, hi=1.0),),
    "phong": _phong_params(),
    "blinn-phong": _phong_params(),
    "mirror": (Param("fresnel", "fresnel", {"type": "none"}),),
    "microfacet": _rough_params(0.3)
    + (
        Param("fresnel", "fresnel", {"type": "schlick", "f0": [0.91, 0.92, 0.92]}),
        Param("multiscatter", "flag", False),
    ),
    "plastic": (
        Param("albedo", "rgb", 0.5, lo=0.0, hi=1.0),
        Param("eta", "number", 1.5, lo=0.0, strict_lo=True, soft_hi=3.0),
    )
    + _rough_params(0.1),
    "metallic-roughness": (
        Param("base_color", "rgb", 0.8, lo=0.0, hi=1.0),
        Param("metallic", "number", 0.0, lo=0.0, hi=1.0),
        Param("roughness", "number", 0.5, lo=0.0, hi=1.0),
        Param("reflectance", "number", 0.5, lo=0.0, hi=1.0),
    ),
    "measured": (Param("file", "file"),),
    "dielectric": (Param("eta", "number", 1.5, lo=0.0, strict_lo=True, soft_hi=3.0),),
}
"""Every model's keys, in the order error messages list them (``ka`` is common to all: COMMON_PARAMS)."""
COMMON_PARAMS = (Param("ka", "rgb", None, lo=0.0, hi=1.0),)
MODEL_KEYS = {model: tuple(p.name for p in params) for model, params in PARAMS.items()}
ALIASES = {"glass": "dielectric", "ggx": "microfacet", "beckmann": "microfacet", "blinn": "blinn-phong"}
COMMON_KEYS = ("brdf",) + tuple(p.name for p in COMMON_PARAMS)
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


def param(model: str, key: str) -> Param:
    """The :class:`Param` of ``key`` in ``model``'s table (or the common ``ka``)."""
    for p in PARAMS[model] + COMMON_PARAMS:
        if p.name == key:
            return p
    raise KeyError(f"{model}.{key}")


def _read(spec: dict, model: str, key: str, where: str, default=None):
    """Validate ``spec[key]`` against ``model``'s table entry; ``default`` replaces the table's."""
    p = param(model, key)
    d = p.default if default is None else default
    if p.kind == "rgb":
        return _rgb(spec, key, d, lo=p.lo, hi=p.hi, where=where)
    if p.kind == "number":
        return _number(spec, key, d, lo=p.lo, hi=p.hi, where=where, strict_lo=p.strict_lo)
    if p.kind == "flag":
        return _flag(spec, key, d, where)
    raise KeyError(f"{model}.{key} is a {p.kind}")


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


def _roughness_into(rec: np.ndarray, spec: dict, where: str, model: str) -> float:
    rec[R.DIST] = _choice(spec, "distribution", DISTRIBUTIONS, param(model, "distribution").default, where)
    rec[R.SHADOW] = _choice(spec, "shadowing", SHADOWING, param(model, "shadowing").default, where)
    default_alpha = param(model, "alpha").default
    if "alpha_u" in spec or "alpha_v" in spec:
        if "alpha" in spec:
            raise ShadelabError(f"{where}give either alpha or alpha_u + alpha_v, not both")
        au = _read(spec, model, "alpha_u", where, spec.get("alpha_v", default_alpha))
        av = _read(spec, model, "alpha_v", where, spec.get("alpha_u", default_alpha))
    else:
        au = av = _read(spec, model, "alpha", where)
    if rec[R.DIST] == R.DIST_BLINN_PHONG and au != av:
        raise ShadelabError(f"{where}distribution 'blinn-phong' is isotropic: alpha_u must equal alpha_v")
    rec[R.ALPHA_U] = max(au, R.ALPHA_MIN)
    rec[R.ALPHA_V] = max(av, R.ALPHA_MIN)
    return max(au, av)  # an ideal mirror only when both are below ALPHA_MIN (each is clamped to it)


def _build(spec: dict, base_dir: str | None) -> tuple[np.ndarray, np.ndarray]:
    name = ALIASES.get(spec["brdf"], spec["brdf"])
    where = f"brdf {spec['brdf']!r}: "
    _check_keys(spec, COMMON_KEYS + MODEL_KEYS[name], where)
    fresnel_default = next((p.default for p in PARAMS[name] if p.kind == "fresnel"), None)
    blob = np.zeros(0)
    if name == "lambert":
        rec = R.new_record(R.LAMBERT)
        rec[R.COLOR_A : R.COLOR_A + 3] = _read(spec, name, "albedo", where)
    elif name in ("phong", "blinn-phong"):
        rec = R.new_record(R.PHONG if name == "phong" else R.BLINN_PHONG)
        kd = _read(spec, name, "kd", where)
        ks = _read(spec, name, "ks", where)
        rec[R.COLOR_A : R.COLOR_A + 3] = kd
        rec[R.COLOR_B : R.COLOR_B + 3] = ks
        rec[R.EXPONENT] = _read(spec, name, "exponent", where)
        rec[R.NORMALIZED] = float(_read(spec, name, "normalized", where))
        lk, ls = luminance(*kd), luminance(*ks)
        rec[R.SPEC_WEIGHT] = ls / (lk + ls) if lk + ls > 0 else 0.5
        rec[R.KA : R.KA + 3] = kd
        rec[R.HAS_KA] = 1.0
    elif name == "mirror":
        rec = R.new_record(R.MIRROR)
        rec[R.IS_DELTA] = 1.0
        _fresnel_into(rec, spec.get("fresnel", fresnel_default), where)
    elif name == "microfacet":
        rec = R.new_record(R.MICROFACET)
        _fresnel_into(rec, spec.get("fresnel", fresnel_default), where)
        if _roughness_into(rec, spec, where, name) < R.ALPHA_MIN:
            rec[R.MODEL] = R.MIRROR
            rec[R.IS_DELTA] = 1.0
        rec[R.MULTISCATTER] = float(_read(spec, name, "multiscatter", where))
    elif name == "plastic":
        rec = R.new_record(R.PLASTIC)
        rec[R.COLOR_A : R.COLOR_A + 3] = _read(spec, name, "albedo", where)
        _roughness_into(rec, spec, where, name)
        rec[R.FRESNEL_TYPE] = R.FRESNEL_DIELECTRIC
        rec[R.ETA] = _read(spec, name, "eta", where)
    elif name == "metallic-roughness":
        rec = R.new_record(R.METALLIC_ROUGHNESS)
        base = _read(spec, name, "base_color", where)
        metallic = _read(spec, name, "metallic", where)
        roughness = _read(spec, name, "roughness", where)
        reflectance = _read(spec, name, "reflectance", where)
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
        eta = spec.get("eta", param(name, "eta").default)
        if isinstance(eta, str):  # an insulator preset: "water", "diamond", "glass-high", ...
            from .presets import eta_from_f0, get_preset

            eta = eta_from_f0(float(get_preset(eta).f0_linear[0]))
        rec[R.ETA] = _read({"eta": eta}, name, "eta", where)
    if "ka" in spec:
        rec[R.KA : R.KA + 3] = _read(spec, name, "ka", where, 0.0)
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
