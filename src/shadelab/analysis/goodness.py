"""Chi-square goodness of fit of a BRDF's importance sampling, for a spec'd model or a user's object.

Two tests at one view direction wo (local frame, normal +z), both on a grid of ``n_cos`` x ``n_phi``
cells in (cos theta, phi) over the whole sphere of wi:

* **sample against pdf**: N directions from ``sample(wo, u)`` are counted per cell and compared with
  the counts the pdf predicts, N times the integral of ``pdf(wo, .)`` over the cell (Gauss-Legendre,
  ``quad`` x ``quad`` nodes), plus one cell for "no direction" (pdf 0), expecting N (1 - the pdf's
  integral). Cells expecting fewer than 5 are pooled. Pearson's statistic, chi-square distributed with
  (cells - 1) degrees of freedom when sample draws from pdf.
* **pdf against eval x cos**: per cell, the sum of the returned weights (f cos / pdf, the mean of the
  three channels) over N is a Monte Carlo estimate of the integral of eval x cos over the cell, which
  the same quadrature gives directly. The statistic sums the squared differences over the estimates'
  variances (cells with at least 5 samples), chi-square distributed with one degree of freedom per
  cell when the weights are eval cos / pdf. A pdf that does not match its own weights, or a sampler
  that misses part of the lobe, fails it.

A BRDF here is any object with ``sample(wo (N, 3), u (N, 2)) -> (wi (N, 3), weight (N, 3), pdf (N,))``,
``pdf(wo (N, 3), wi (N, 3)) -> (N,)`` and ``eval(wi (N, 3), wo (N, 3)) -> (N, 3)`` (1/sr, without the
cosine); ``is_delta`` (default False) marks a delta lobe, which has no density to test.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SIGNIFICANCE = 0.01  # a test passes when its p-value exceeds this


@dataclass(frozen=True)
class GoodnessOfFit:
    """The two chi-square tests of :func:`sampling_goodness_of_fit` at view direction ``wo`` (3,).

    sample_pdf_p, pdf_eval_p : p-values of sample against pdf and of pdf against eval x cos (nan for a
        delta lobe); sample_pdf_dof, pdf_eval_dof : their degrees of freedom
    pdf_integral : the pdf's integral over the sphere (1 when every sample gives a direction)
    max_weight_error : the largest relative difference between a sample's weight and eval cos / pdf
    n_samples : N; passes : both p-values above ``significance`` and the weights within 1e-6
    """

    wo: np.ndarray
    sample_pdf_p: float
    sample_pdf_dof: int
    pdf_eval_p: float
    pdf_eval_dof: int
    pdf_integral: float
    max_weight_error: float
    n_samples: int
    significance: float
    passes: bool


def _cell_quadrature(n_cos: int, n_phi: int, quad: int) -> tuple[np.ndarray, np.ndarray]:
    """Directions (n_cos, n_phi, quad^2, 3) and weights (n_cos, n_phi, quad^2) in sr of every cell."""
    x, w = np.polynomial.legendre.leggauss(quad)
    dz, dphi = 2.0 / n_cos, 2.0 * np.pi / n_phi
    z = -1.0 + (np.arange(n_cos)[:, None] + 0.5 * (x[None, :] + 1.0)) * dz
    phi = (np.arange(n_phi)[:, None] + 0.5 * (x[None, :] + 1.0)) * dphi
    zz, pp = z[:, None, :, None], phi[None, :, None, :]
    s = np.sqrt(np.maximum(0.0, 1.0 - zz * zz))
    dirs = np.stack(np.broadcast_arrays(s * np.cos(pp), s * np.sin(pp), zz), axis=-1)
    weights = np.broadcast_to(((w[:, None] * w[None, :]) * (0.25 * dz * dphi)).reshape(-1), (quad * quad,))
    return dirs.reshape(n_cos, n_phi, quad * quad, 3), np.broadcast_to(weights, (n_cos, n_phi, quad * quad))


def _cells(wi: np.ndarray, n_cos: int, n_phi: int) -> np.ndarray:
    """(N,) flat cell index of directions wi (N, 3)."""
    z = np.clip(wi[:, 2], -1.0, 1.0)
    i = np.minimum(((z + 1.0) * 0.5 * n_cos).astype(np.int64), n_cos - 1)
    phi = np.mod(np.arctan2(wi[:, 1], wi[:, 0]), 2.0 * np.pi)
    j = np.minimum((phi / (2.0 * np.pi) * n_phi).astype(np.int64), n_phi - 1)
    return i * n_phi + j


def _pearson(observed: np.ndarray, expected: np.ndarray) -> tuple[float, int]:
    """Pearson's statistic and degrees of freedom, cells expecting < 5 pooled (into the smallest cell
    when the pool itself expects < 5)."""
    small = expected < 5.0
    obs, exp = list(observed[~small]), list(expected[~small])
    pool_obs, pool_exp = float(observed[small].sum()), float(expected[small].sum())
    if pool_exp >= 5.0:
        obs.append(pool_obs)
        exp.append(pool_exp)
    elif exp:
        k = int(np.argmin(exp))
        obs[k] += pool_obs
        exp[k] += pool_exp
    obs_a, exp_a = np.array(obs), np.array(exp)
    return float(np.sum((obs_a - exp_a) ** 2 / exp_a)), max(len(obs_a) - 1, 1)


def sampling_goodness_of_fit(
    brdf,
    wo=(0.3, 0.2, 0.9327379053088815),
    n_samples: int = 200_000,
    n_cos: int = 16,
    n_phi: int = 32,
    quad: int = 6,
    seed: int = 0,
    significance: float = SIGNIFICANCE,
) -> GoodnessOfFit:
    """Both chi-square tests (see the module docstring) of ``brdf`` at the unit view direction ``wo``
    (3,), local frame, with ``n_samples`` samples (fixed ``seed``)."""
    from scipy import stats

    wo = np.asarray(wo, dtype=np.float64)
    wo = wo / np.linalg.norm(wo)
    if getattr(brdf, "is_delta", False):
        nan = float("nan")
        return GoodnessOfFit(wo, nan, 0, nan, 0, nan, 0.0, n_samples, significance, True)
    rng = np.random.default_rng(seed)
    wo_n = np.broadcast_to(wo, (n_samples, 3))
    wi, weight, pdf = (np.asarray(a, dtype=np.float64) for a in brdf.sample(wo_n, rng.random((n_samples, 2))))
    produced = pdf > 0.0
    cells = _cells(wi[produced], n_cos, n_phi)
    n_cells = n_cos * n_phi
    counts = np.bincount(cells, minlength=n_cells).astype(np.float64)
    grey = weight[produced].mean(axis=1)
    weight_sum = np.bincount(cells, weights=grey, minlength=n_cells)
    weight_sq = np.bincount(cells, weights=grey * grey, minlength=n_cells)

    dirs, qw = _cell_quadrature(n_cos, n_phi, quad)
    flat = np.ascontiguousarray(dirs.reshape(-1, 3))
    wo_q = np.ascontiguousarray(np.broadcast_to(wo, flat.shape))
    pdf_q = np.asarray(brdf.pdf(wo_q, flat), dtype=np.float64).reshape(qw.shape)
    f_cos = np.asarray(brdf.eval(flat, wo_q), dtype=np.float64).mean(axis=-1) * np.maximum(flat[:, 2], 0.0)
    pdf_cell = (pdf_q * qw).sum(axis=-1).ravel()
    fcos_cell = (f_cos.reshape(qw.shape) * qw).sum(axis=-1).ravel()
    integral = float(pdf_cell.sum())

    expected = np.append(n_samples * pdf_cell, n_samples * max(0.0, 1.0 - integral))
    observed = np.append(counts, float((~produced).sum()))
    statistic, dof = _pearson(observed, expected)
    p_sample = float(stats.chi2.sf(statistic, dof))

    # the cell sums of the weights estimate the cells' integrals of f cos; their variance from the samples
    mean = weight_sum / n_samples
    variance = (weight_sq / n_samples - mean * mean) / n_samples
    used = (counts >= 5) & (variance > 0.0)
    z2 = (mean[used] - fcos_cell[used]) ** 2 / variance[used]
    p_eval = float(stats.chi2.sf(float(z2.sum()), max(int(used.sum()), 1)))
    # and no cell the sampler never reaches may hold a share of f cos the weights cannot carry
    total = max(float(fcos_cell.sum()), 1e-300)
    if float(fcos_cell[counts == 0].sum()) > 1e-3 * total:
        p_eval = 0.0

    check = produced.nonzero()[0][: min(20_000, int(produced.sum()))]
    if check.size:
        expect_w = np.asarray(brdf.eval(wi[check], wo_n[check]), dtype=np.float64) * (
            np.abs(wi[check, 2:3]) / pdf[check, None]
        )
        scale = np.maximum(np.abs(expect_w), 1e-12)
        weight_error = float(np.max(np.abs(weight[check] - expect_w) / scale))
    else:
        weight_error = 0.0
    passes = p_sample > significance and p_eval > significance and weight_error <= 1e-6
    return GoodnessOfFit(
        wo, p_sample, dof, p_eval, int(used.sum()), integral, weight_error, n_samples, significance, passes
    )
