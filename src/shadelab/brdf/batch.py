"""Vectorised NumPy entry points over the compiled kernels: loops over N direction pairs in parallel.

Arrays are (N, 3) float64 C-contiguous; the public wrappers in :mod:`shadelab.brdf.models` reshape
(..., 3) inputs to this form.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import record as R
from .jit import JIT, PARALLEL_JIT, SERIAL_PARALLEL_JIT
from .kernels import brdf_eval, brdf_pdf, brdf_sample
from .lambert import lambert_eval

CHUNK = 4096  # pairs per parallel task: long enough for a vector loop, short enough to share the threads


@nb.njit(**SERIAL_PARALLEL_JIT)
def eval_rows(rec, blob, wi, wo, out, lo, hi):
    """The reference path: out = f_r(wi, wo) for pairs lo .. hi - 1 through the dispatching kernel.
    wi, wo, out: (3 N,) flat views of (N, 3) arrays."""
    for k in range(lo, hi):
        r, g, b = brdf_eval(
            rec, blob, (wi[3 * k], wi[3 * k + 1], wi[3 * k + 2]), (wo[3 * k], wo[3 * k + 1], wo[3 * k + 2])
        )
        out[3 * k], out[3 * k + 1], out[3 * k + 2] = r, g, b


@nb.njit(**JIT)  # SERIAL_PARALLEL_JIT made this vectorised loop 7% slower
def _lambert_rows(rec, wi, wo, out, lo, hi):
    """eval_rows for a Lambert record: the model test hoisted out of the loop, which LLVM then vectorises."""
    for k in range(lo, hi):
        r, g, b = lambert_eval(
            rec, (wi[3 * k], wi[3 * k + 1], wi[3 * k + 2]), (wo[3 * k], wo[3 * k + 1], wo[3 * k + 2])
        )
        out[3 * k], out[3 * k + 1], out[3 * k + 2] = r, g, b


@nb.njit(**PARALLEL_JIT)
def eval_batch(rec, blob, wi, wo, out):
    """out[k] = f_r(wi[k], wo[k]); wi, wo, out: (N, 3) C-contiguous, in chunks of CHUNK pairs."""
    n = wi.shape[0]
    a, b, f = wi.reshape(3 * n), wo.reshape(3 * n), out.reshape(3 * n)
    lambert = int(rec[R.MODEL]) == R.LAMBERT
    for c in nb.prange((n + CHUNK - 1) // CHUNK):
        lo, hi = c * CHUNK, min(n, (c + 1) * CHUNK)
        if lambert:
            _lambert_rows(rec, a, b, f, lo, hi)
        else:
            eval_rows(rec, blob, a, b, f, lo, hi)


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
