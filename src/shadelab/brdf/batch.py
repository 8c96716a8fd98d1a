"""Vectorised NumPy entry points over the compiled kernels: loops over N direction pairs in parallel.

Arrays are (N, 3) C-contiguous (``eval_batch_soa``: (3, N)), float64, or float32 for the variants that
:func:`rows_kernel` compiles; the public wrappers in :mod:`shadelab.brdf.models` reshape (..., 3) inputs
to this form. :func:`rows` as compiled here is the reference path the fast loops are tested against.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from . import record as R
from . import specialize
from .jit import JIT, PARALLEL_JIT, UNCOUNTED_JIT
from .kernels import brdf_eval, brdf_pdf, brdf_sample
from .lambert import lambert_eval
from .phong import MAX_SQUARING_EXPONENT, phong_eval
from .record import BLINN_PHONG, LAMBERT, PHONG
from .rough import microfacet_lobes
from .specialize import record_tuple

CHUNK = 16384  # pairs per parallel task: long enough for a vector loop, short enough to share the threads


ANY = specialize.GENERIC  # the value of a FIXED_* constant as compiled from this source
FIXED_MODEL = specialize.constant("FIXED_MODEL")
FIXED_DIST = specialize.constant("FIXED_DIST")
FIXED_SHADOW = specialize.constant("FIXED_SHADOW")
FIXED_FRESNEL = specialize.constant("FIXED_FRESNEL")
FIXED_MULTISCATTER = specialize.constant("FIXED_MULTISCATTER")
"""The ids :func:`fixed_eval` evaluates. As compiled from this source they are ANY, and every kernel
that tests ``FIXED_MODEL == ANY`` takes its generic branch (brdf_eval on the record: the reference
path); :func:`rows_kernel` (and ``raster.shading.shade_kernel``) compile variants with them fixed to
one model's ids (:func:`fixed_ids`, :func:`shadelab.brdf.specialize.variant`), where only the other
branch is left. A kernel reads them under these names (``from ..brdf.batch import FIXED_MODEL``):
the variant replaces the globals a function names, and refuses a kernel that reads one otherwise."""


@nb.njit(inline="always", **JIT)
def fixed_eval(params, wi, wo):
    """f_r(wi, wo) of the model the FIXED_* constants name (Lambert, Phong, Blinn-Phong or the microfacet
    model, all its ids fixed); ``params`` is the record as a tuple."""
    if FIXED_MODEL == LAMBERT:
        return lambert_eval(params, wi, wo)
    if FIXED_MODEL == PHONG or FIXED_MODEL == BLINN_PHONG:
        return phong_eval(params, wi, wo)
    return microfacet_lobes(FIXED_DIST, FIXED_SHADOW, FIXED_FRESNEL, FIXED_MULTISCATTER != 0, params, wi, wo)


@nb.njit(**UNCOUNTED_JIT)
def rows(rec, blob, wi, wo, out):
    """out = f_r(wi, wo) for the pairs of a chunk; wi, wo, out: (3 n,) flat views of (n, 3) arrays.

    As compiled here (FIXED_MODEL = ANY) every pair goes through brdf_eval: the reference path the
    fixed kernels are tested against. In a variant for one model (:func:`rows_kernel`) they go through
    :func:`fixed_eval` on the record copied into a tuple: no array reaches the inlined model code (each
    would be reference-counted per pair, which LLVM removes only after its loop vectoriser has given
    up), so LLVM vectorises the loop. The loops start at 0 (a chunk is a view): from a start that might
    be negative, Numba's wrap-around of negative indices would make the accesses non-consecutive.
    """
    n = wi.shape[0] // 3
    if FIXED_MODEL == ANY:
        for k in range(n):
            a, c = (wi[3 * k], wi[3 * k + 1], wi[3 * k + 2]), (wo[3 * k], wo[3 * k + 1], wo[3 * k + 2])
            out[3 * k], out[3 * k + 1], out[3 * k + 2] = brdf_eval(rec, blob, a, c)
    else:
        params = record_tuple(rec)
        for k in range(n):
            a, c = (wi[3 * k], wi[3 * k + 1], wi[3 * k + 2]), (wo[3 * k], wo[3 * k + 1], wo[3 * k + 2])
            out[3 * k], out[3 * k + 1], out[3 * k + 2] = fixed_eval(params, a, c)


@nb.njit(**UNCOUNTED_JIT)
def rows_soa(rec, blob, ix, iy, iz, ox, oy, oz, r, g, b):
    """:func:`rows` over structure-of-arrays: wi = (ix, iy, iz), wo = (ox, oy, oz), f_r = (r, g, b),
    each (n,) contiguous."""
    if FIXED_MODEL == ANY:
        for k in range(ix.shape[0]):
            r[k], g[k], b[k] = brdf_eval(rec, blob, (ix[k], iy[k], iz[k]), (ox[k], oy[k], oz[k]))
    else:
        params = record_tuple(rec)
        for k in range(ix.shape[0]):
            r[k], g[k], b[k] = fixed_eval(params, (ix[k], iy[k], iz[k]), (ox[k], oy[k], oz[k]))


@nb.njit(**PARALLEL_JIT)
def eval_batch(rec, blob, wi, wo, out):
    """out[k] = f_r(wi[k], wo[k]); wi, wo, out: (N, 3) C-contiguous, in chunks of CHUNK pairs. This one is
    the generic kernel; :func:`rows_kernel` gives the one compiled for a record's model."""
    n = wi.shape[0]
    a, b, f = wi.reshape(3 * n), wo.reshape(3 * n), out.reshape(3 * n)
    for c in nb.prange((n + CHUNK - 1) // CHUNK):
        lo, hi = 3 * c * CHUNK, 3 * min(n, (c + 1) * CHUNK)
        rows(rec, blob, a[lo:hi], b[lo:hi], f[lo:hi])


@nb.njit(**PARALLEL_JIT)
def eval_batch_soa(rec, blob, wi, wo, out):
    """:func:`eval_batch` over structure-of-arrays: wi, wo (3, N), out (3, N), C-contiguous."""
    n = wi.shape[1]
    for c in nb.prange((n + CHUNK - 1) // CHUNK):
        lo, hi = c * CHUNK, min(n, (c + 1) * CHUNK)
        i = wi[0, lo:hi], wi[1, lo:hi], wi[2, lo:hi]  # rows of C layout: wi[:, lo:hi][0] would not be
        o = wo[0, lo:hi], wo[1, lo:hi], wo[2, lo:hi]
        f = out[0, lo:hi], out[1, lo:hi], out[2, lo:hi]
        rows_soa(rec, blob, i[0], i[1], i[2], o[0], o[1], o[2], f[0], f[1], f[2])


def fixed_ids(rec: np.ndarray) -> dict[str, int]:
    """The FIXED_* constants for a record: its model's ids where a fixed kernel exists for it (Lambert,
    Phong and Blinn-Phong with whether cosine_power squares its exponent, the microfacet model), else {}
    (the generic kernel)."""
    model = int(rec[R.MODEL])
    if model == R.LAMBERT:
        return {"FIXED_MODEL": model}
    if model in (R.PHONG, R.BLINN_PHONG):
        e = float(rec[R.EXPONENT])
        whole = e == int(e) and 0 <= e <= MAX_SQUARING_EXPONENT
        return {"FIXED_MODEL": model, "FIXED_WHOLE_EXPONENT": 1 if whole else 0}
    if model == R.MICROFACET and rec[R.IS_DELTA] == 0.0:
        return {
            "FIXED_MODEL": model,
            "FIXED_DIST": int(rec[R.DIST]),
            "FIXED_SHADOW": int(rec[R.SHADOW]),
            "FIXED_FRESNEL": int(rec[R.FRESNEL_TYPE]),
            "FIXED_MULTISCATTER": int(rec[R.MULTISCATTER] != 0.0),
        }
    return {}


FIXED_MIN_PAIRS = 1 << 16
"""Batches from this many pairs on run the kernel compiled for their model (once per combination of
ids, then loaded from the disk cache); smaller ones run the generic kernel, which takes less time for
them than a first compilation would."""


def rows_kernel(kernel, rec: np.ndarray, precision: type = np.float64, pairs: int = FIXED_MIN_PAIRS):
    """``kernel`` (:func:`eval_batch` or :func:`eval_batch_soa`) to evaluate ``pairs`` pairs of the
    record's model in ``precision`` (np.float64 or np.float32): compiled for that model when it has a
    fixed kernel (:func:`fixed_ids`) and the batch is large (FIXED_MIN_PAIRS), else the generic kernel
    (compiled in float32 where asked). Call the result with the record and blob cast to ``precision``."""
    ids = fixed_ids(rec) if pairs >= FIXED_MIN_PAIRS else {}
    if not ids and precision is np.float64:
        return kernel
    return specialize.variant(kernel, precision, ids)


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


def as_dirs(a, precision=np.float64) -> tuple[np.ndarray, tuple[int, ...]]:
    """(..., 3) array-like -> ((N, 3) contiguous array of ``precision``, leading shape)."""
    a = np.asarray(a, dtype=precision)
    if a.shape[-1:] != (3,):
        raise ValueError(f"directions must have shape (..., 3), got {a.shape}")
    lead = a.shape[:-1]
    return np.ascontiguousarray(a.reshape(-1, 3)), lead
