"""Named Fresnel presets: the normal-incidence reflectance F0 of common materials.

The values are the lecture's tables (Real-Time Rendering, 3rd ed.): per-channel *linear* F0 for metals
and one grey F0 for insulators (dielectrics). The tables also print an sRGB-encoded column; the linear
column is authoritative and :func:`srgb_check` compares the two.

An insulator's F0 fixes its relative index of refraction through F0 = ((eta - 1) / (eta + 1))^2, so its
preset is a dielectric Fresnel with that eta; a metal's preset is Schlick's approximation with its F0.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field

import numpy as np

from ..errors import ShadelabError

SRGB_TABLE_ROUNDING = 0.01  # the tables print two decimals


@dataclass(frozen=True, eq=False)
class Preset:
    """One row of the lecture's F0 table.

    Attributes
    ----------
    name : canonical name ("gold", "plastic-low", ...)
    kind : "metal" or "insulator"
    f0_linear : (3,) float64, linear RGB reflectance at normal incidence (authoritative)
    f0_srgb_table : (3,) float64, the table's printed sRGB-encoded column (kept to be checked)
    aliases : other accepted names
    """

    name: str
    kind: str
    f0_linear: np.ndarray
    f0_srgb_table: np.ndarray
    aliases: tuple[str, ...] = field(default=())


def _preset(name: str, kind: str, linear, srgb, aliases: tuple[str, ...] = ()) -> Preset:
    lin = np.broadcast_to(np.asarray(linear, dtype=np.float64), (3,)).copy()
    enc = np.broadcast_to(np.asarray(srgb, dtype=np.float64), (3,)).copy()
    lin.setflags(write=False)
    enc.setflags(write=False)
    return Preset(name, kind, lin, enc, aliases)


_TABLE = (
    _preset("gold", "metal", (1.00, 0.71, 0.29), (1.00, 0.86, 0.57)),
    _preset("silver", "metal", (0.95, 0.93, 0.88), (0.98, 0.97, 0.95)),
    _preset("copper", "metal", (0.95, 0.64, 0.54), (0.98, 0.82, 0.76)),
    _preset("iron", "metal", (0.56, 0.57, 0.58), (0.77, 0.78, 0.78)),
    _preset("aluminium", "metal", (0.91, 0.92, 0.92), (0.96, 0.96, 0.97), ("aluminum",)),
    _preset("water", "insulator", 0.02, 0.15),
    _preset("plastic-low", "insulator", 0.03, 0.21, ("glass-low",)),
    _preset("plastic-high", "insulator", 0.05, 0.24),
    _preset("glass-high", "insulator", 0.08, 0.31, ("ruby",)),
    _preset("diamond", "insulator", 0.17, 0.45),
)

#: the lecture's words that name more than one row of its F0 table -> the presets of those rows
RANGES = {"plastic": ("plastic-low", "plastic-high"), "glass": ("glass-low", "glass-high")}

#: name or alias -> Preset (an alias maps to the same object as its canonical name)
PRESETS: dict[str, Preset] = {}
for _p in _TABLE:
    PRESETS[_p.name] = _p
    for _alias in _p.aliases:
        PRESETS[_alias] = _p


def _normalise(name: str) -> str:
    return str(name).strip().lower().replace("_", "-").replace(" ", "-")


def get_preset(name: str) -> Preset:
    """The preset called ``name`` (case-insensitive; "_" or " " may stand for "-").

    Raises ShadelabError (a ValueError) listing the known names, with the closest match suggested.
    """
    key = _normalise(name)
    if key in PRESETS:
        return PRESETS[key]
    if key in RANGES:
        rows = " or ".join(f"{n!r} (F0 {PRESETS[n].f0_linear[0]:g})" for n in RANGES[key])
        raise ShadelabError(f"material preset {name!r} is a range of the lecture's F0 table: give {rows}")
    known = sorted(PRESETS)
    close = difflib.get_close_matches(key, known, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ShadelabError(f"unknown material preset {name!r}{hint}; expected one of: {', '.join(known)}")


def eta_from_f0(f0: float) -> float:
    """Relative index of refraction eta > 1 of a dielectric with normal-incidence reflectance f0 in [0, 1).

    Inverts F0 = ((eta - 1) / (eta + 1))^2: eta = (1 + sqrt(F0)) / (1 - sqrt(F0)).
    """
    if not 0.0 <= f0 < 1.0:
        raise ShadelabError(f"f0: expected a reflectance in [0, 1), got {f0}")
    s = float(np.sqrt(f0))
    return (1.0 + s) / (1.0 - s)


def fresnel_spec(name: str) -> dict:
    """The Fresnel term of preset ``name`` as a spec dict for :func:`shadelab.brdf.from_spec`.

    Metals: {"type": "schlick", "f0": [r, g, b]} (linear RGB). Insulators: {"type": "dielectric",
    "eta": eta} with eta from F0 = ((eta - 1) / (eta + 1))^2.
    """
    p = get_preset(name)
    if p.kind == "metal":
        return {"type": "schlick", "f0": [float(v) for v in p.f0_linear]}
    return {"type": "dielectric", "eta": eta_from_f0(float(p.f0_linear[0]))}


def material_spec(name: str) -> dict:
    """A complete material spec for :func:`shadelab.brdf.from_spec` built from preset ``name``.

    Metals: a GGX microfacet conductor (alpha 0.25) with the preset's Schlick Fresnel. Insulators: the
    plastic model (grey albedo 0.5 under a GGX coat of alpha 0.1) whose coat has the preset's eta.
    """
    p = get_preset(name)
    if p.kind == "metal":
        return {"brdf": "microfacet", "distribution": "ggx", "alpha": 0.25, "fresnel": fresnel_spec(p.name)}
    return {"brdf": "plastic", "albedo": [0.5, 0.5, 0.5], "alpha": 0.1, "eta": fresnel_spec(p.name)["eta"]}


def srgb_check() -> list[dict]:
    """Compare each preset's printed sRGB column with the exact sRGB encoding of its linear F0.

    Returns one dict per preset (aliases not repeated) with keys name, kind, f0_linear (3,),
    srgb_table (3,), srgb_encoded (3,), max_abs_diff (float) and agrees (bool: max_abs_diff <=
    SRGB_TABLE_ROUNDING, the table's two-decimal rounding). The encoding is
    :func:`shadelab.image.srgb.srgb_encode`.
    """
    from ..image.srgb import srgb_encode

    rows = []
    for p in _TABLE:
        encoded = srgb_encode(p.f0_linear)
        diff = float(np.max(np.abs(encoded - p.f0_srgb_table)))
        rows.append(
            {
                "name": p.name,
                "kind": p.kind,
                "f0_linear": np.array(p.f0_linear),
                "srgb_table": np.array(p.f0_srgb_table),
                "srgb_encoded": encoded,
                "max_abs_diff": diff,
                "agrees": diff <= SRGB_TABLE_ROUNDING,
            }
        )
    return rows
