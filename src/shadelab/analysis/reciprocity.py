"""Helmholtz reciprocity: a physical BRDF does not change when light and viewer swap,
f_r(wi, wo) = f_r(wo, wi).

The check evaluates the BRDF both ways on many random direction pairs and reports the largest
relative difference. A delta lobe (mirror, smooth glass) has no finite f_r to compare; for it the check
samples the lobe from wo, samples again from the returned wi and requires the path to come back to wo
with the same weight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .directions import uniform_hemisphere

RECIPROCAL_TOLERANCE = 1e-6
TINY = 1e-12


@dataclass(frozen=True)
class ReciprocityResult:
    """Outcome of :func:`reciprocity_error`.

    max_relative_error : max over pairs and channels of |f(wi,wo) - f(wo,wi)| / max(f(wi,wo), f(wo,wi), tiny)
    wi, wo : (3,) the worst pair, local frame
    f_forward, f_backward : (3,) f_r(wi, wo) and f_r(wo, wi) at the worst pair, 1/sr (delta lobes: the
        sample weights from wo and from wi)
    n_pairs : number of pairs tried
    method : "eval" or "delta-sample"
    """

    max_relative_error: float
    wi: np.ndarray
    wo: np.ndarray
    f_forward: np.ndarray
    f_backward: np.ndarray
    n_pairs: int
    method: str

    @property
    def reciprocal(self) -> bool:
        return bool(self.max_relative_error <= RECIPROCAL_TOLERANCE)


def _relative_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, 3), (N, 3) -> (N,) max over channels of |a - b| / max(|a|, |b|, tiny)."""
    scale = np.maximum(np.maximum(np.abs(a), np.abs(b)), TINY)
    rel = np.abs(a - b) / scale
    return np.where(np.isfinite(rel), rel, np.inf).max(axis=-1)


def reciprocity_error(brdf, n_pairs: int = 20000, seed: int = 1) -> ReciprocityResult:
    """Largest relative reciprocity error of ``brdf`` over ``n_pairs`` random direction pairs (fixed seed),
    both directions uniform over the upper hemisphere of the local frame."""
    rng = np.random.default_rng(seed)
    wi = uniform_hemisphere(rng.random((n_pairs, 2)))
    wo = uniform_hemisphere(rng.random((n_pairs, 2)))
    if getattr(brdf, "is_delta", False):
        return _delta_reciprocity(brdf, wo, rng)
    forward = brdf.eval(wi, wo)
    backward = brdf.eval(wo, wi)
    rel = _relative_difference(forward, backward)
    k = int(np.argmax(rel))
    return ReciprocityResult(float(rel[k]), wi[k], wo[k], forward[k], backward[k], n_pairs, "eval")


def _delta_reciprocity(brdf, wo: np.ndarray, rng: np.random.Generator) -> ReciprocityResult:
    """Sample wi from wo, then a direction back from wi; reflected paths must return to wo with the same
    weight (f cos / pdf of a delta lobe is the reflectance, symmetric in the two angles)."""
    u = rng.random((wo.shape[0], 2))
    wi, weight_forward, pdf_forward = brdf.sample(wo, u)
    wo_back, weight_backward, pdf_backward = brdf.sample(wi, u)
    reflected = (wi[:, 2] > 0.0) & (pdf_forward > 0.0) & (wo_back[:, 2] > 0.0) & (pdf_backward > 0.0)
    rel = _relative_difference(weight_forward, weight_backward)
    rel = np.maximum(rel, np.abs(wo_back - wo).max(axis=-1))
    rel = np.where(reflected, rel, 0.0)
    k = int(np.argmax(rel))
    return ReciprocityResult(
        float(rel[k]),
        wi[k],
        wo[k],
        weight_forward[k],
        weight_backward[k],
        int(reflected.sum()),
        "delta-sample",
    )
