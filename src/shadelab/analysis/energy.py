"""Energy conservation: the directional albedo E(theta_o) = integral over the hemisphere of
f_r(wi, wo) cos(theta_i) dwi must not exceed 1 (the white furnace test: a surface lit by uniform
unit radiance must not reflect more than 1).

E is estimated twice with Monte Carlo, each with its standard error:

* with the BRDF's own importance sampling: the mean of ``weight = f cos / pdf`` from ``brdf.sample``;
* with uniform hemisphere sampling: the mean of f cos / (1 / 2 pi), from ``brdf.eval``.

Both must agree within their errors; that also checks that ``sample`` and ``eval`` describe the same
BRDF. A delta lobe has no finite f_r, so it is estimated by sampling only. Smooth glass is a BSDF:
its sampled albedo includes the transmitted light.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .directions import UNIFORM_HEMISPHERE_PDF, from_angles, uniform_hemisphere

DEFAULT_THETA_O = np.linspace(0.0, 88.0, 12)
# allowed excess over 1 beyond 3 standard errors, for tabulated terms (multiple-scattering compensation)
ENERGY_TOLERANCE = 0.01
AGREEMENT_SIGMAS = 4.0
# plus this fraction of E: a sharp lobe's uniform-sampling error estimate is itself unreliable
AGREEMENT_RELATIVE = 0.02


@dataclass(frozen=True)
class AlbedoEstimate:
    """Directional albedo of one BRDF at K outgoing angles (azimuth ``phi_o``), RGB.

    theta_o : (K,) degrees from the normal
    sampled, sampled_err : (K, 3) importance-sampling estimate of E and its standard error
    uniform, uniform_err : (K, 3) uniform-hemisphere estimate and its standard error; None for delta lobes
    n_samples : samples per angle and estimator
    """

    theta_o: np.ndarray
    sampled: np.ndarray
    sampled_err: np.ndarray
    uniform: np.ndarray | None
    uniform_err: np.ndarray | None
    n_samples: int
    phi_o: float = 0.0


def _mean_and_error(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, N, 3) -> mean (K, 3) and standard error (K, 3) over N."""
    n = values.shape[1]
    mean = values.mean(axis=1)
    err = values.std(axis=1, ddof=1) / np.sqrt(n) if n > 1 else np.zeros_like(mean)
    return mean, err


def directional_albedo(
    brdf, theta_o_deg=DEFAULT_THETA_O, n_samples: int = 20000, seed: int = 2, phi_o_deg: float = 0.0
) -> AlbedoEstimate:
    """E(theta_o) of ``brdf`` at the angles ``theta_o_deg`` (K,) degrees, azimuth ``phi_o_deg``, with
    ``n_samples`` samples per angle for each estimator (fixed seed)."""
    theta = np.atleast_1d(np.asarray(theta_o_deg, dtype=np.float64))
    rng = np.random.default_rng(seed)
    wo = np.broadcast_to(from_angles(theta, phi_o_deg)[:, None, :], (theta.size, n_samples, 3))
    _wi, weight, _pdf = brdf.sample(wo, rng.random((theta.size, n_samples, 2)))
    sampled, sampled_err = _mean_and_error(weight)
    uniform = uniform_err = None
    if not getattr(brdf, "is_delta", False):
        wi = uniform_hemisphere(rng.random((theta.size, n_samples, 2)))
        f_cos = brdf.eval(wi, wo) * wi[..., 2:3]
        uniform, uniform_err = _mean_and_error(f_cos / UNIFORM_HEMISPHERE_PDF)
    return AlbedoEstimate(theta, sampled, sampled_err, uniform, uniform_err, n_samples, float(phi_o_deg))


@dataclass(frozen=True)
class EnergyVerdict:
    """The white furnace test on an :class:`AlbedoEstimate`.

    furnace_max : max over angles and channels of the sampled E
    furnace_err : its standard error
    theta_at_max : the angle (degrees) where it occurs
    conserves : furnace test passed: E <= 1 + 3 sigma + ENERGY_TOLERANCE at every angle and channel
    estimators_agree : the sampled and uniform estimates agree within AGREEMENT_SIGMAS combined errors
        plus AGREEMENT_RELATIVE of E
        (None for delta lobes)
    """

    furnace_max: float
    furnace_err: float
    theta_at_max: float
    conserves: bool
    estimators_agree: bool | None


def energy_verdict(albedo: AlbedoEstimate) -> EnergyVerdict:
    """Apply the white furnace test to ``albedo`` (see :class:`EnergyVerdict`)."""
    e, err = albedo.sampled, albedo.sampled_err
    k, c = np.unravel_index(int(np.argmax(e)), e.shape)
    conserves = bool(np.all(e <= 1.0 + 3.0 * err + ENERGY_TOLERANCE))
    agree = None
    if albedo.uniform is not None:
        combined = np.sqrt(err**2 + albedo.uniform_err**2)
        allowed = AGREEMENT_SIGMAS * combined + AGREEMENT_RELATIVE * np.abs(e) + 1e-9
        agree = bool(np.all(np.abs(e - albedo.uniform) <= allowed))
    return EnergyVerdict(float(e[k, c]), float(err[k, c]), float(albedo.theta_o[k]), conserves, agree)
