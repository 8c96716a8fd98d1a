"""Counter-based random numbers: every sample is a hash of (seed, pixel, sample index, dimension).

There is no generator state to share between threads, so an image depends only on the seed, never
on how rows were scheduled. :func:`path_key` hashes (seed, pixel, sample) once per path and
:func:`uniform` hashes (key, dimension) into a float64 in [0, 1). The mixing function is the
SplitMix64 finaliser (Steele, Lea and Flood 2014).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..brdf.jit import JIT

GOLDEN = np.uint64(0x9E3779B97F4A7C15)  # 2^64 / golden ratio, odd
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_INV_2_53 = 1.0 / 9007199254740992.0


@nb.njit(**JIT, inline="always")
def mix64(z):
    """SplitMix64 finaliser: a bijective avalanche hash of a uint64."""
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@nb.njit(**JIT, inline="always")
def pixel_key(seed, pixel):
    """uint64 key of one pixel: hash of (seed, pixel index y * W + x)."""
    h = mix64(np.uint64(seed) * GOLDEN + np.uint64(0x632BE59BD9B4E019))
    return mix64(h ^ (np.uint64(pixel) * GOLDEN))


@nb.njit(**JIT, inline="always")
def sample_path_key(pixel, sample):
    """uint64 key of camera path ``sample`` of the pixel with key ``pixel`` (:func:`pixel_key`)."""
    return mix64(pixel ^ (np.uint64(sample) * _M2))


@nb.njit(**JIT, inline="always")
def path_key(seed, pixel, sample):
    """uint64 key of one camera path: hash of (seed, pixel index y * W + x, sample index)."""
    return sample_path_key(pixel_key(seed, pixel), sample)


@nb.njit(**JIT, inline="always")
def hash_dim(key, dim):
    """uint64 hash of dimension ``dim`` (>= 0) of ``key``: what :func:`uniform` turns into a float."""
    return mix64(key + (np.uint64(dim) + np.uint64(1)) * GOLDEN)


@nb.njit(**JIT, inline="always")
def uniform(key, dim):
    """Uniform float64 in [0, 1) for dimension ``dim`` (>= 0) of the path with ``key``."""
    return float(hash_dim(key, dim) >> _S11) * _INV_2_53


@nb.njit(cache=True)
def uniform_table(seed, pixel, n_samples, n_dims):
    """(n_samples, n_dims) float64 of :func:`uniform` values for one pixel (for tests)."""
    out = np.empty((n_samples, n_dims))
    for s in range(n_samples):
        key = path_key(seed, pixel, s)
        for d in range(n_dims):
            out[s, d] = uniform(key, d)
    return out
