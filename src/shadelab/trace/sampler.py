"""Stratified samples for the first path vertices: a padded (0, 2)-sequence, shuffled and shifted per pixel.

The tracers draw their random numbers in 1-d and 2-d groups (see :mod:`shadelab.trace.integrators`):
the position inside the pixel, then at each path vertex the emitter pick, the point on the emitter, the
BRDF sample and the Russian-roulette number. With ``sampler = "stratified"`` (the default) the N
samples of a pixel take each group from the first N points of a (0, 2)-sequence in base 2 (van der
Corput's sequence and the second Sobol dimension), so that for N = 2^m each of the N elementary boxes
of area 1/N of every shape (1 x 1/N, 2/N x 1/2, ..., 1/N x 1) holds one point; a 1-d group takes the
first coordinate, one point per interval of length 1/N. Each group of each pixel gets

- its own random permutation of the sample index, so that groups are not correlated with each other
  (padding: a 4-d integral over two 2-d groups sees two independently shuffled nets), and
- its own random digital shift, an xor of the 32-bit fixed-point coordinates, which keeps every box's
  one point and makes each point on its own uniform on [0, 1)^2, so the estimate is unbiased for any
  N and any prefix of the samples (a render stopped early).

Only the first STRATIFIED_VERTICES vertices are stratified; deeper ones take :func:`rng.uniform`, as
``sampler = "independent"`` does everywhere. On the Cornell box (256 x 256, 64 spp) the RMSE against
an 8192-spp reference is 0.0100 with two stratified vertices (0.0100 with all of them, in a first
version with Owen scrambling), against 0.0240 independent (Mitsuba 3's ``ldsampler``, the same
construction: 0.0101 - 0.0104).

The points are a table made once per render (:func:`net_points`), the per-pixel hashes once per pixel
and pass (:func:`pixel_table`): a sample costs a permutation, a load and an xor per group.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from ..brdf.jit import JIT
from .rng import GOLDEN, hash_dim, mix64, pixel_key, sample_path_key, uniform

INDEPENDENT = "independent"
STRATIFIED = "stratified"
SAMPLERS = (STRATIFIED, INDEPENDENT)

DIMS_PER_VERTEX = 6  # emitter pick, point on the emitter (2), BRDF sample (2), Russian roulette
STRATIFIED_VERTICES = 2
GROUPS_PER_VERTEX = 4
TABLE_ROWS = 1 + GROUPS_PER_VERTEX * STRATIFIED_VERTICES  # the pixel jitter, then 4 groups per vertex
PERMUTATION_ROUNDS = 5
NET_TABLE_MAX = 1 << 20  # points kept in the render's table (16 MiB); more samples per pixel compute theirs

_ONE = np.uint64(1)
_S23 = np.uint64(23)
_S32 = np.uint64(32)
_M32 = np.uint64(0xFFFFFFFF)
_TOP = np.uint64(0x80000000)
_INV_2_32 = 1.0 / 4294967296.0


class SamplerData(NamedTuple):
    """What every sample of a render shares.

    net : (min(count, NET_TABLE_MAX), 2) uint64, the first points of the (0, 2)-sequence as 32-bit
        fractions (:func:`net_points`; later ones are computed when drawn); (0, 2) for the independent
        sampler
    count : samples per pixel; mask = 2^m - 1 with 2^m >= count; half = ceil(m / 2) (the permutation's
        shift)
    """

    net: np.ndarray
    count: int
    mask: int
    half: int


def make_sampler(name: str, count: int) -> SamplerData:
    """The :class:`SamplerData` of sampler ``name`` (one of SAMPLERS) for ``count`` samples per pixel."""
    bits = max(0, int(count - 1).bit_length())
    if name == STRATIFIED:
        net = net_points(max(1, min(count, NET_TABLE_MAX)))
    else:
        net = np.zeros((0, 2), np.uint64)
    return SamplerData(net, int(count), (1 << bits) - 1, (bits + 1) // 2)


class SampleKey(NamedTuple):
    """What the random numbers of one camera sample depend on.

    net, count, mask, half : the render's :class:`SamplerData`; table : (TABLE_ROWS, 3) uint64, the pixel's
    hashes (:func:`pixel_table`), (0, 3) for the independent sampler; index : the sample's index in its
    pixel; path : the sample's key for :func:`rng.uniform` (the dimensions that are not stratified).
    """

    net: np.ndarray
    table: np.ndarray
    index: int
    count: int
    mask: int
    half: int
    path: np.uint64


def net_points(count: int) -> np.ndarray:
    """(count, 2) uint64: points 0 .. count - 1 of the (0, 2)-sequence as 32-bit fractions (x 2^-32 in
    [0, 1)); the vectorised :func:`net_point`."""
    i = np.arange(count, dtype=np.uint64)
    x = np.zeros(count, np.uint64)
    y = np.zeros(count, np.uint64)
    c0 = c1 = 0x80000000
    for j in range(int(count - 1).bit_length() if count > 1 else 0):
        take = ((i >> np.uint64(j)) & np.uint64(1)).astype(bool)
        x[take] ^= np.uint64(c0)
        y[take] ^= np.uint64(c1)
        c0 >>= 1
        c1 ^= c1 >> 1
    return np.ascontiguousarray(np.stack([x, y], axis=1))


@nb.njit(**JIT)
def net_point(i):
    """Point i of the (0, 2)-sequence as two 32-bit fractions: column j of each generator matrix (van der
    Corput: the bit 31 - j; Sobol: the rows of Pascal's triangle mod 2) xored in where bit j of i is set.
    The reference of :func:`net_points`."""
    x = np.uint64(0)
    y = np.uint64(0)
    c0 = _TOP
    c1 = _TOP
    i = np.uint64(i)
    while i != np.uint64(0):
        if i & _ONE:
            x ^= c0
            y ^= c1
        i >>= _ONE
        c0 >>= _ONE
        c1 ^= c1 >> _ONE
    return x, y


@nb.njit(**JIT)
def pixel_table(table, pixel):
    """Fill ``table`` (TABLE_ROWS, 3) uint64 with the hashes of the pixel whose key is ``pixel``
    (:func:`rng.pixel_key`): per group two permutation keys and the digital shift (x in the low 32
    bits, y in the high ones)."""
    for k in range(table.shape[0]):
        h = hash_dim(pixel, k)
        g = mix64(h)
        table[k, 0] = h
        table[k, 1] = g
        table[k, 2] = mix64(g)


@nb.njit(**JIT, inline="always")
def permute_bits(x, k1, k2, mask, half):
    """A bijection of the integers 0 .. mask (mask = 2^m - 1, half = ceil(m / 2)) keyed by k1, k2:
    PERMUTATION_ROUNDS rounds of xor, odd multiply and xor-shift, each invertible modulo 2^m.

    Their low bits are close to linear in the input's, so few rounds leave two groups' permutations
    related: the correlation of two groups' coordinates over 64 samples was 1.62x (2 rounds), 1.15x (3)
    and 1.02x (5) that of independent permutations (tests/test_sampler.py)."""
    k = k1
    for r in range(PERMUTATION_ROUNDS):
        x ^= k & mask
        x = (x * ((k >> _S32) | _ONE)) & mask
        x ^= x >> half
        k = k2 if r == 0 else (k ^ (k2 >> _S23)) * GOLDEN
    return x


@nb.njit(**JIT, inline="always")
def shuffled_index(key, row):
    """The sample index of ``key`` permuted with the keys of table row ``row``: a permutation of
    0 .. count - 1 (:func:`permute_bits` of 0 .. mask, applied again until it lands below count)."""
    k1, k2 = key.table[row, 0], key.table[row, 1]
    mask, half = np.uint64(key.mask), np.uint64(key.half)
    i = np.uint64(key.index)
    while True:
        i = permute_bits(i, k1, k2, mask, half)
        if i < np.uint64(key.count):
            return i


@nb.njit(**JIT, inline="always")
def _point(key, i):
    if i < key.net.shape[0]:
        return key.net[i, 0], key.net[i, 1]
    return net_point(i)


@nb.njit(**JIT, inline="always")
def stratified_2d(key, row):
    """The 2-d group of table row ``row`` for the sample of ``key``: two floats in [0, 1)."""
    x, y = _point(key, shuffled_index(key, row))
    shift = key.table[row, 2]
    return float(x ^ (shift & _M32)) * _INV_2_32, float(y ^ (shift >> _S32)) * _INV_2_32


@nb.njit(**JIT, inline="always")
def stratified_1d(key, row):
    """The 1-d group of table row ``row``: the first coordinate of :func:`stratified_2d`."""
    x, _ = _point(key, shuffled_index(key, row))
    return float(x ^ (key.table[row, 2] & _M32)) * _INV_2_32


@nb.njit(**JIT, inline="always")
def sample_key(sampler, table, pixel, index):
    """The :class:`SampleKey` of sample ``index`` of the pixel whose key is ``pixel`` (:func:`rng.pixel_key`);
    sampler : :class:`SamplerData`; table : the pixel's :func:`pixel_table` (filled by the caller)."""
    path = sample_path_key(pixel, index)
    return SampleKey(sampler.net, table, index, sampler.count, sampler.mask, sampler.half, path)


@nb.njit(**JIT, inline="always")
def pixel_jitter(key):
    """The sample's position inside its pixel, (jx, jy) in [0, 1)^2."""
    if key.table.shape[0] == 0:
        return uniform(key.path, 0), uniform(key.path, 1)
    return stratified_2d(key, 0)


@nb.njit(**JIT, inline="always")
def vertex_samples(key, depth):
    """The six numbers of path vertex ``depth`` (0: the camera ray's hit), each in [0, 1): emitter pick,
    point on the emitter (2), BRDF sample (2), Russian roulette. Unstratified, they are dimensions
    2 + 6 depth + (0 .. 5) of :func:`rng.uniform`."""
    if depth >= STRATIFIED_VERTICES or key.table.shape[0] == 0:
        k = key.path
        base = 2 + DIMS_PER_VERTEX * depth
        return (
            uniform(k, base),
            uniform(k, base + 1),
            uniform(k, base + 2),
            uniform(k, base + 3),
            uniform(k, base + 4),
            uniform(k, base + 5),
        )
    row = 1 + GROUPS_PER_VERTEX * depth
    pick = stratified_1d(key, row)
    light_u, light_v = stratified_2d(key, row + 1)
    brdf_u, brdf_v = stratified_2d(key, row + 2)
    return pick, light_u, light_v, brdf_u, brdf_v, stratified_1d(key, row + 3)


@nb.njit(cache=True)
def group_samples(sampler, seed, pixel, row):
    """(count, 2) float64: the 2-d group of table row ``row`` (0: the pixel jitter, 1 + 4 depth + (0: emitter
    pick, 1: point on the emitter, 2: BRDF sample, 3: Russian roulette)) for every sample of ``pixel``
    (for tests and plots; the 1-d groups are the first column)."""
    table = np.empty((TABLE_ROWS, 3), np.uint64)
    key_of_pixel = pixel_key(seed, pixel)
    pixel_table(table, key_of_pixel)
    out = np.empty((sampler.count, 2))
    for s in range(sampler.count):
        key = sample_key(sampler, table, key_of_pixel, s)
        out[s, 0], out[s, 1] = stratified_2d(key, row)
    return out
