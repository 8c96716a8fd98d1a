"""Vectorised NumPy entry points over the compiled kernels: loops over N direction pairs in parallel.

Arrays are (N, 3) float64 C-contiguous; the public wrappers in :mod:`shadelab.brdf.models` reshape
(..., 3) inputs to this form.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .jit import PARALLEL_JIT
from .kernels import brdf_eval, brdf_pdf, brdf_sample


@nb.njit(**PARALLEL_JIT)
def eval_batch(rec, blob, wi, wo, out):
    """out[k] = f_r(wi[k], wo[k]); wi, wo, out: (N, 3)."""
    for k in nb.prange(wi.shape[0]):
        r, g, b = brdf_eval(rec, blob, (wi[k, 0], wi[k, 1], wi[k, 2]), (wo[k, 0], wo[k, 1], wo[k, 2]))
        out[k, 0] = r
        out[k, 1] = g
        out[k, 2] = b


@nb.njit(**PARALLEL_JIT)
def sample_batch(rec, blob, wo, u, wi_out, weight_out, pdf_out):
    """Sample wi for each wo[k] with uniform numbers u[k] (N, 2); writes wi (N,3), weight (N,3), pdf (N,)."""
    for k in nb.prange(wo.shape[0]):
        wi, w, pdf, _delta = brdf_sample(rec, blob, (wo[k, 0], wo[k, 1], wo[k, 2]), u[k, 0], u[k, 1])
        wi_out[k, 0] = wi[0]
        wi_out[k, 1] = wi[1]
        wi_out[k, 2] = wi[2]
        weight_out[k, 0] = w[0]
        weight_out[k, 1] = w[1]
        weight_out[k, 2] = w[2]
        pdf_out[k] = pdf


@nb.njit(**PARALLEL_JIT)
def pdf_batch(rec, blob, wo, wi, out):
    """out[k] = pdf of sampling wi[k] given wo[k]; (N,)."""
    for k in nb.prange(wo.shape[0]):
        out[k] = brdf_pdf(rec, blob, (wo[k, 0], wo[k, 1], wo[k, 2]), (wi[k, 0], wi[k, 1], wi[k, 2]))


def as_dirs(a) -> tuple[np.ndarray, tuple[int, ...]]:
    """(..., 3) array-like -> ((N, 3) contiguous float64, leading shape)."""
    a = np.asarray(a, dtype=np.float64)
    if a.shape[-1:] != (3,):
        raise ValueError(f"directions must have shape (..., 3), got {a.shape}")
    lead = a.shape[:-1]
    return np.ascontiguousarray(a.reshape(-1, 3)), lead
