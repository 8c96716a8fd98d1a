"""Complex index of refraction n + ik from measured spectra, and the RGB Fresnel reflectance it implies.

Reads refractiveindex.info YAML files (wavelengths in micrometres there; nanometres here): tabulated
n, k or both, and the Sellmeier dispersion formulas 1 and 2, which are evaluated directly.

A metal's colour is its spectral Fresnel reflectance R(lambda) seen through the eye: R(lambda) times
illuminant D65 is integrated against the CIE 1931 2-degree colour-matching functions to XYZ, then
mapped to linear sRGB (whose white is D65) and normalised per channel so that R = 1 gives (1, 1, 1).

The conductor Fresnel formula here is the *spectral reference*: complex NumPy arithmetic, vectorised
over wavelengths, used only for this integration. The renderers use the compiled per-channel
``shadelab.brdf.fresnel.conductor``; :func:`conductor_rgb` finds the per-channel (eta, k) to give it.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import ShadelabError

VISIBLE_NM = (360.0, 780.0, 5.0)  # integration grid: first, last, step (D65 is tabulated to 780 nm)

CONDUCTOR_FILES = {
    "gold": "Au_Johnson.yml",
    "silver": "Ag_Johnson.yml",
    "copper": "Cu_Johnson.yml",
    "iron": "Fe_Johnson.yml",
    "aluminium": "Al_Rakic.yml",
    "aluminum": "Al_Rakic.yml",
}


@dataclass(frozen=True, eq=False)
class SpectralIOR:
    """A material's complex index of refraction n + ik as a function of wavelength (vacuum, relative to air).

    Attributes
    ----------
    wavelength_nm : (N,) float64, increasing sample wavelengths in nanometres
    n : (N,) float64, real part (refractive index) at those wavelengths
    k : (N,) float64, imaginary part (extinction coefficient), 0 where the file gives none
    source : the file it was read from
    formula : (formula number, coefficients (C,), (lo_nm, hi_nm)) when n comes from a dispersion
        formula (then :func:`n_k_at` evaluates it directly), else None
    """

    wavelength_nm: np.ndarray
    n: np.ndarray
    k: np.ndarray
    source: str = ""
    formula: tuple | None = field(default=None)

    @property
    def range_nm(self) -> tuple[float, float]:
        """(shortest, longest) wavelength in nm where n and k are known."""
        return float(self.wavelength_nm[0]), float(self.wavelength_nm[-1])


# ---------------------------------------------------------------- reading


def _parse_data_entries(text: str) -> list[dict]:
    """The DATA list of a refractiveindex.info file without a YAML library (the subset those files use)."""
    entries: list[dict] = []
    in_data = False
    block_key = None
    for line in text.splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        if not line[0].isspace():
            in_data = line.startswith("DATA:")
            block_key = None
            continue
        if not in_data:
            continue
        stripped = line.strip()
        if stripped.startswith("- "):
            entries.append({})
            stripped = stripped[2:].strip()
            block_key = None
        if block_key is not None and not re.match(r"^[A-Za-z_]+:", stripped):
            entries[-1][block_key] += stripped + "\n"
            continue
        key, _, value = stripped.partition(":")
        value = value.strip()
        if not entries:
            raise ShadelabError("DATA: expected a list of '- type: ...' entries")
        if value == "|":
            block_key = key
            entries[-1][key] = ""
        else:
            block_key = None
            entries[-1][key] = value
    return entries


def _data_entries(path: Path) -> list[dict]:
    text = path.read_text(encoding="utf-8")
    try:
        import yaml
    except ImportError:  # pragma: no cover - pyyaml is optional
        return _parse_data_entries(text)
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ShadelabError(f"{path}: not valid YAML ({str(e).splitlines()[0]})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("DATA"), list):
        raise ShadelabError(f"{path}: expected a top-level DATA list (refractiveindex.info format)")
    return doc["DATA"]


def _numbers(path: Path, entry: dict, key: str, columns: int | None) -> np.ndarray:
    try:
        values = np.array([float(v) for v in str(entry[key]).split()], dtype=np.float64)
    except KeyError:
        raise ShadelabError(f"{path}: DATA entry {entry.get('type')!r} has no {key!r}") from None
    except ValueError:
        raise ShadelabError(f"{path}: DATA {key!r} of {entry.get('type')!r}: expected numbers") from None
    if columns is None:
        return values
    if values.size == 0 or values.size % columns:
        raise ShadelabError(
            f"{path}: DATA {entry.get('type')!r}: expected rows of {columns} numbers, "
            f"got {values.size} values"
        )
    table = values.reshape(-1, columns)
    if np.any(np.diff(table[:, 0]) <= 0):
        raise ShadelabError(f"{path}: DATA {entry.get('type')!r}: wavelengths must increase")
    return table


def sellmeier_n(formula: int, coefficients, wavelength_nm) -> np.ndarray:
    """Refractive index from refractiveindex.info dispersion formula 1 or 2; (...) nm -> (...).

    With lambda in micrometres and coefficients C1, C2, C3, ...:
    formula 1: n^2 = 1 + C1 + sum_i C_{2i} lambda^2 / (lambda^2 - C_{2i+1}^2)
    formula 2: n^2 = 1 + C1 + sum_i C_{2i} lambda^2 / (lambda^2 - C_{2i+1})
    """
    c = np.asarray(coefficients, dtype=np.float64)
    lam2 = (np.asarray(wavelength_nm, dtype=np.float64) * 1e-3) ** 2
    n2 = 1.0 + c[0] + np.zeros_like(lam2)
    for b, pole in zip(c[1::2], c[2::2], strict=False):
        n2 = n2 + b * lam2 / (lam2 - (pole * pole if formula == 1 else pole))
    return np.sqrt(n2)


def load_ior(path) -> SpectralIOR:
    """Read a refractiveindex.info YAML file into a :class:`SpectralIOR`.

    Supports the DATA types "tabulated nk", "tabulated n", "tabulated k", "formula 1" and "formula 2"
    (wavelengths in micrometres in the file). A formula is sampled for the stored arrays on the
    tabulated-k wavelengths inside its range (or about every 5 nm of its range) and evaluated directly by
    :func:`n_k_at`. Raises ShadelabError naming the file on anything else.
    """
    path = Path(path)
    if not path.is_file():
        raise ShadelabError(f"{path}: IOR file not found")
    n_table = k_table = None
    formula = None
    for entry in _data_entries(path):
        if not isinstance(entry, dict) or "type" not in entry:
            raise ShadelabError(f"{path}: each DATA entry needs a 'type'")
        kind = str(entry["type"]).strip()
        if kind == "tabulated nk":
            t = _numbers(path, entry, "data", 3)
            n_table, k_table = t[:, [0, 1]], t[:, [0, 2]]
        elif kind == "tabulated n":
            n_table = _numbers(path, entry, "data", 2)
        elif kind == "tabulated k":
            k_table = _numbers(path, entry, "data", 2)
        elif kind in ("formula 1", "formula 2"):
            coefficients = _numbers(path, entry, "coefficients", None)
            lo_hi = _numbers(path, entry, "wavelength_range", None)
            if lo_hi.size != 2 or coefficients.size < 1:
                raise ShadelabError(f"{path}: {kind}: expected 'wavelength_range: lo hi' and coefficients")
            formula = (int(kind[-1]), coefficients, (lo_hi[0] * 1e3, lo_hi[1] * 1e3))
        else:
            raise ShadelabError(
                f"{path}: DATA type {kind!r} is not supported; expected tabulated nk / n / k, formula 1 or 2"
            )
    if formula is not None:
        lo, hi = formula[2]
        if k_table is not None:
            wl = k_table[:, 0] * 1e3
            wl = wl[(wl >= lo) & (wl <= hi)]
        else:
            wl = np.linspace(lo, hi, max(2, int(round((hi - lo) / 5.0)) + 1))
        n = sellmeier_n(formula[0], formula[1], wl)
        k = np.interp(wl, k_table[:, 0] * 1e3, k_table[:, 1]) if k_table is not None else np.zeros_like(wl)
    elif n_table is not None:
        wl = n_table[:, 0] * 1e3
        n = n_table[:, 1]
        if k_table is not None and not np.array_equal(k_table[:, 0], n_table[:, 0]):
            k = np.interp(n_table[:, 0], k_table[:, 0], k_table[:, 1])
        else:
            k = k_table[:, 1] if k_table is not None else np.zeros_like(wl)
    else:
        raise ShadelabError(f"{path}: no refractive index n (tabulated n / nk or a formula) in DATA")
    return SpectralIOR(np.asarray(wl, float), np.asarray(n, float), np.asarray(k, float), str(path), formula)


def n_k_at(ior: SpectralIOR, wavelength_nm) -> tuple[np.ndarray, np.ndarray]:
    """n and k at arbitrary wavelengths (nm): (...) -> ((...), (...)).

    Tabulated data is interpolated linearly in wavelength; a dispersion formula is evaluated directly.
    Raises ShadelabError for wavelengths outside the data's range (no extrapolation).
    """
    wl = np.asarray(wavelength_nm, dtype=np.float64)
    lo, hi = ior.range_nm
    if wl.size and (wl.min() < lo - 1e-6 or wl.max() > hi + 1e-6):
        raise ShadelabError(
            f"{ior.source}: wavelengths {wl.min():g}..{wl.max():g} nm lie outside the data "
            f"({lo:g}..{hi:g} nm)"
        )
    if ior.formula is not None:
        n = sellmeier_n(ior.formula[0], ior.formula[1], wl)
    else:
        n = np.interp(wl, ior.wavelength_nm, ior.n)
    k = np.interp(wl, ior.wavelength_nm, ior.k)
    return n, k


# ---------------------------------------------------------------- spectral reference Fresnel


def conductor_reflectance_spectral(cos_i, n, k) -> np.ndarray:
    """Spectral reference: unpolarised Fresnel reflectance of a surface with complex IOR n + ik, from air.

    cos_i, n, k broadcast together (e.g. cos_i (..., 1) against n, k (W,) gives (..., W)); cos_i in
    (0, 1] is the cosine between the incident direction and the normal. Exact (complex arithmetic);
    k = 0 gives the dielectric Fresnel reflectance.
    """
    cos_i = np.asarray(cos_i, dtype=np.float64)
    eta = np.asarray(n, dtype=np.float64) + 1j * np.asarray(k, dtype=np.float64)
    eta2 = eta * eta
    sin2 = 1.0 - cos_i * cos_i
    w = np.sqrt(eta2 - sin2)  # eta * cos(theta_t), the branch with Re, Im >= 0
    rs = (cos_i - w) / (cos_i + w)
    rp = (eta2 * cos_i - w) / (eta2 * cos_i + w)
    return 0.5 * (np.abs(rs) ** 2 + np.abs(rp) ** 2)


@functools.lru_cache(maxsize=1)
def _channel_weights() -> tuple[np.ndarray, np.ndarray]:
    """(wavelength_nm (W,), weights (3, W)): rgb_c = sum_lambda weights[c] * R(lambda), rows summing to 1.

    weights[c] is (M_XYZ->sRGB @ [x_bar, y_bar, z_bar])_c * D65, normalised so R = 1 gives rgb = 1;
    the red and blue rows have small negative lobes (the sRGB primaries lie inside the spectral locus).
    """
    import colour

    first, last, step = VISIBLE_NM
    wl = np.arange(first, last + 0.5 * step, step)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    d65 = colour.SDS_ILLUMINANTS["D65"]
    xyz_bar = np.asarray(cmfs[wl], dtype=np.float64)  # (W, 3)
    s = np.asarray(d65[wl], dtype=np.float64)  # (W,)
    m = np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_XYZ_to_RGB, dtype=np.float64)
    weights = (xyz_bar @ m.T).T * s  # (3, W)
    weights /= weights.sum(axis=1, keepdims=True)
    return wl, weights


def spectrum_to_rgb(reflectance) -> np.ndarray:
    """Linear sRGB of a reflectance spectrum sampled on the VISIBLE_NM grid: (..., W) -> (..., 3).

    D65 illumination, CIE 1931 2-degree observer, normalised so that R = 1 maps to (1, 1, 1).
    """
    _, weights = _channel_weights()
    return np.asarray(reflectance, dtype=np.float64) @ weights.T


def fresnel_rgb(ior: SpectralIOR, cos_theta) -> np.ndarray:
    """Linear-sRGB Fresnel reflectance of ``ior`` from air at incidence cosines cos_theta: (...) -> (..., 3).

    The spectral reflectance (:func:`conductor_reflectance_spectral`) is integrated to RGB with
    :func:`spectrum_to_rgb`.
    """
    wl, _ = _channel_weights()
    n, k = n_k_at(ior, wl)
    mu = np.clip(np.asarray(cos_theta, dtype=np.float64), 0.0, 1.0)[..., None]
    return spectrum_to_rgb(conductor_reflectance_spectral(mu, n, k))


def f0_rgb(ior: SpectralIOR) -> np.ndarray:
    """Linear-sRGB reflectance at normal incidence, (3,)."""
    return fresnel_rgb(ior, 1.0)


def eta_for_f0(f0: float, k: float) -> tuple[float, ...]:
    """The real indices eta >= 0 for which a conductor with extinction k has normal reflectance f0.

    Solves f0 = ((eta - 1)^2 + k^2) / ((eta + 1)^2 + k^2), i.e. eta^2 - 2 c eta + 1 + k^2 = 0 with
    c = (1 + f0) / (1 - f0); returns () when k is too large for f0.
    """
    c = (1.0 + f0) / (1.0 - f0)
    disc = c * c - 1.0 - k * k
    if disc < 0.0:
        return ()
    root = np.sqrt(disc)
    return tuple(float(e) for e in (c - root, c + root) if e >= 0.0)


N_FIT_ANGLES = 64
F_MAX = 0.999  # a conductor reflects less than everything: RGB targets above it are clipped for the fit


@dataclass(frozen=True, eq=False)
class ConductorFit:
    """Per-channel (eta, k) whose conductor Fresnel approximates a measured spectrum's RGB Fresnel.

    Attributes
    ----------
    eta, k : (3,) float64 per linear-sRGB channel
    cos_theta : (A,) the incidence cosines the fit used (uniform in (0, 1])
    target : (A, 3) spectral-reference RGB Fresnel at cos_theta, clipped to [0, F_MAX]
    clipped : (3,) bool, True where a channel's RGB Fresnel exceeded F_MAX somewhere (outside the
        sRGB gamut, e.g. gold's red, whose linear-sRGB F0 is about 1.04)
    fitted : (A, 3) conductor Fresnel of (eta, k) at cos_theta
    max_abs_error : (3,) max over angles of |fitted - target| per channel
    """

    eta: np.ndarray
    k: np.ndarray
    cos_theta: np.ndarray
    target: np.ndarray
    fitted: np.ndarray
    max_abs_error: np.ndarray
    clipped: np.ndarray


def fit_conductor(ior: SpectralIOR) -> ConductorFit:
    """Fit per-channel (eta, k) to the RGB Fresnel curve of ``ior``, reproducing f0_rgb exactly.

    The RGB curve is first clipped to [0, F_MAX] (a saturated metal such as gold lies outside the
    sRGB gamut: its red channel exceeds 1). For each channel, k is the one free parameter: eta
    follows from the channel's (clipped) F0 and k
    (:func:`eta_for_f0`, both roots tried), and k minimises the squared error against the spectral
    RGB Fresnel over N_FIT_ANGLES incidence cosines uniform in (0, 1].
    """
    from scipy.optimize import minimize_scalar

    mu = (np.arange(N_FIT_ANGLES) + 1.0) / N_FIT_ANGLES
    unclipped = fresnel_rgb(ior, mu)  # (A, 3)
    target = np.clip(unclipped, 0.0, F_MAX)
    f0 = target[-1]
    eta = np.zeros(3)
    k = np.zeros(3)
    for c in range(3):
        f = max(float(f0[c]), 1e-6)
        k_max = 2.0 * np.sqrt(f) / (1.0 - f)
        best = (np.inf, 1.0, 0.0)
        for branch in (0, 1):

            def cost(kk, branch=branch, c=c, f=f):
                roots = eta_for_f0(f, kk)
                if not roots:
                    return 1e9
                e = roots[min(branch, len(roots) - 1)]
                return float(np.sum((conductor_reflectance_spectral(mu, e, kk) - target[:, c]) ** 2))

            res = minimize_scalar(cost, bounds=(0.0, k_max), method="bounded", options={"xatol": 1e-7})
            roots = eta_for_f0(f, float(res.x))
            if roots and res.fun < best[0]:
                best = (float(res.fun), roots[min(branch, len(roots) - 1)], float(res.x))
        eta[c], k[c] = best[1], best[2]
    fitted = conductor_reflectance_spectral(mu[:, None], eta, k)
    error = np.max(np.abs(fitted - target), axis=0)
    return ConductorFit(eta, k, mu, target, fitted, error, np.any(unclipped > F_MAX, axis=0))


def conductor_rgb(ior: SpectralIOR) -> tuple[np.ndarray, np.ndarray]:
    """(eta_rgb (3,), k_rgb (3,)): effective per-channel complex IOR for the compiled conductor Fresnel.

    Its normal-incidence reflectance equals :func:`f0_rgb` clipped to F_MAX; see :func:`fit_conductor`
    for the fit over angles and its error.
    """
    fit = fit_conductor(ior)
    return fit.eta, fit.k


# ---------------------------------------------------------------- shipped metals


def data_path(filename: str):
    """A context manager giving the filesystem path of a file shipped in ``shadelab/data``."""
    return resources.as_file(resources.files("shadelab") / "data" / filename)


@functools.cache
def _conductor_fit_for(filename: str) -> ConductorFit:
    with data_path(filename) as p:
        return fit_conductor(load_ior(p))


def conductor_preset(name: str) -> dict:
    """Fresnel spec {"type": "conductor", "eta": [r, g, b], "k": [r, g, b]} for a shipped measured metal.

    name: "gold", "silver", "copper", "iron" or "aluminium" ("aluminum"), from Johnson & Christy
    (Au, Ag, Cu, Fe) and Rakic (Al) via refractiveindex.info; see :func:`conductor_rgb`.
    """
    key = str(name).strip().lower()
    if key not in CONDUCTOR_FILES:
        raise ShadelabError(
            f"unknown measured conductor {name!r}; expected one of: {', '.join(sorted(CONDUCTOR_FILES))}"
        )
    fit = _conductor_fit_for(CONDUCTOR_FILES[key])
    return {"type": "conductor", "eta": [float(v) for v in fit.eta], "k": [float(v) for v in fit.k]}
