"""Fresnel reflectance against angle: Schlick's approximation next to the exact formula.

The curves call the compiled scalar kernels of :mod:`shadelab.brdf.fresnel` in a loop over angles.
For a preset (:mod:`shadelab.brdf.presets`) Schlick uses the preset's tabulated F0; the exact curve is
the dielectric formula with the eta that F0 implies (insulators) or the conductor formula with the
per-channel eta + i k fitted to measured spectra (metals, :func:`shadelab.brdf.ior.conductor_preset`).
For a BRDF object the constants come from its record, so it is plotted with the renderers' numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ..brdf import fresnel
from ..brdf import record as R
from ..brdf.jit import FASTMATH


@nb.njit(cache=True, fastmath=FASTMATH)
def schlick_curve(f0, cos_i):
    """Schlick F for each cosine: f0 scalar, cos_i (K,) -> (K,)."""
    out = np.empty(cos_i.shape[0])
    for j in range(cos_i.shape[0]):
        out[j] = fresnel.schlick(f0, cos_i[j])
    return out


@nb.njit(cache=True, fastmath=FASTMATH)
def dielectric_curve(cos_i, eta):
    """Exact dielectric F for each cosine (K,) -> (K,); eta = n_inside / n_outside."""
    out = np.empty(cos_i.shape[0])
    for j in range(cos_i.shape[0]):
        out[j] = fresnel.dielectric(cos_i[j], eta)
    return out


@nb.njit(cache=True, fastmath=FASTMATH)
def conductor_curve(cos_i, eta, k):
    """Exact conductor F for each cosine (K,) -> (K,), complex index eta + i k."""
    out = np.empty(cos_i.shape[0])
    for j in range(cos_i.shape[0]):
        out[j] = fresnel.conductor(cos_i[j], eta, k)
    return out


@dataclass(frozen=True)
class FresnelCurves:
    """theta : (K,) incident angle in degrees; exact, schlick : (K, 3) RGB reflectance; kind: "conductor"
    or "dielectric"; schlick uses f0 = exact F at normal incidence."""

    theta: np.ndarray
    exact: np.ndarray
    schlick: np.ndarray
    kind: str


def _theta(theta_deg) -> np.ndarray:
    return np.linspace(0.0, 90.0, 91) if theta_deg is None else np.asarray(theta_deg, dtype=np.float64)


def _schlick_rgb(f0, cos_i: np.ndarray) -> np.ndarray:
    return np.stack([schlick_curve(float(f0[c]), cos_i) for c in range(3)], axis=-1)


def _conductor_rgb(eta, k, cos_i: np.ndarray) -> np.ndarray:
    return np.stack([conductor_curve(cos_i, float(eta[c]), float(k[c])) for c in range(3)], axis=-1)


def preset_fresnel_curves(name: str, theta_deg=None) -> FresnelCurves:
    """Schlick (tabulated F0) and exact Fresnel curves of the preset ``name``; theta (K,) degrees."""
    from ..brdf import ior, presets

    theta = _theta(theta_deg)
    cos_i = np.cos(np.radians(theta))
    preset = presets.get_preset(name)
    schlick = _schlick_rgb(preset.f0_linear, cos_i)
    if preset.kind == "metal":
        constants = ior.conductor_preset(preset.name)
        return FresnelCurves(
            theta, _conductor_rgb(constants["eta"], constants["k"], cos_i), schlick, "conductor"
        )
    eta = presets.eta_from_f0(float(preset.f0_linear[0]))
    exact = np.repeat(dielectric_curve(cos_i, eta)[:, None], 3, axis=1)
    return FresnelCurves(theta, exact, schlick, "dielectric")


def fresnel_curves(brdf, theta_deg=None) -> FresnelCurves | None:
    """Exact and Schlick Fresnel curves of the interface described by ``brdf``'s record, or None when it
    has no physical interface (no Fresnel, or only Schlick's approximation)."""
    theta = _theta(theta_deg)
    cos_i = np.cos(np.radians(theta))
    rec = brdf.record
    kind = int(rec[R.FRESNEL_TYPE])
    model = int(rec[R.MODEL])
    if kind == R.FRESNEL_CONDUCTOR:
        eta, k = rec[R.FRESNEL_A : R.FRESNEL_A + 3], rec[R.FRESNEL_K : R.FRESNEL_K + 3]
        exact = _conductor_rgb(eta, k, cos_i)
        f0 = [fresnel.conductor(1.0, eta[c], k[c]) for c in range(3)]
        label = "conductor"
    elif kind == R.FRESNEL_DIELECTRIC or (model in (R.DIELECTRIC, R.PLASTIC) and rec[R.ETA] > 0.0):
        exact = np.repeat(dielectric_curve(cos_i, rec[R.ETA])[:, None], 3, axis=1)
        f0 = [fresnel.dielectric(1.0, rec[R.ETA])] * 3
        label = "dielectric"
    else:
        return None
    return FresnelCurves(theta, exact, _schlick_rgb(f0, cos_i), label)
