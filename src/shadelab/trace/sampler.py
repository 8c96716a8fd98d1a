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
``sampler = "independent"`` does everywhere: past the second vertex, stratifying more dimensions
does not lower the error measurably (the noise of both samplers is in docs/performance.md).

The points are a table made once per render (:func:`net_points`), the per-pixel hashes and the keys of
every round of the permutations once per pixel and pass (:func:`pixel_table`). A sample permutes its
index for all groups at once, in 8-lane vectors of uint32 (:func:`shuffle_indices`), then takes a load
and an xor per group. At sample counts that are not powers of two the permuted indices are walked
until they land below the count (:func:`shuffled_index`), which costs more per sample.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from ..brdf.jit import JIT
from .rng import GOLDEN, hash_dim, mix64, pixel_key, sample_path_key, uniform
from .simd import splat

INDEPENDENT = "independent"
STRATIFIED = "stratified"
SAMPLERS = (STRATIFIED, INDEPENDENT)

DIMS_PER_VERTEX = 6  # emitter pick, point on the emitter (2), BRDF sample (2), Russian roulette
STRATIFIED_VERTICES = 2  # sample_key draws their numbers (two _stratified_vertex calls)
GROUPS_PER_VERTEX = 4
GROUPS = 1 + GROUPS_PER_VERTEX * STRATIFIED_VERTICES  # the pixel jitter, then 4 groups per vertex
VECTOR_LANES = 8  # uint32 lanes of the permutation's vectors (256-bit; see _permute_all_groups)
GROUP_LANES = VECTOR_LANES * -(-GROUPS // VECTOR_LANES)  # the table's columns: the groups, padded
PERMUTATION_ROUNDS = 5
XOR_ROW = 0  # table rows: the xor keys of the rounds, their odd multipliers, the digital shift (x, y),
MULTIPLIER_ROW = XOR_ROW + PERMUTATION_ROUNDS  # and the current sample's permuted index per group
SHIFT_X_ROW = MULTIPLIER_ROW + PERMUTATION_ROUNDS
SHIFT_Y_ROW = SHIFT_X_ROW + 1
INDEX_ROW = SHIFT_Y_ROW + 1
TABLE_ROWS = INDEX_ROW + 1
MAX_SPP = 1 << 32  # samples per pixel: the permutations work on 32-bit indices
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
    if not 1 <= count <= MAX_SPP:
        raise ValueError(f"samples per pixel: expected 1 to {MAX_SPP}, got {count}")
    bits = int(count - 1).bit_length()
    if name == STRATIFIED:
        net = net_points(max(1, min(count, NET_TABLE_MAX)))
    else:
        net = np.zeros((0, 2), np.uint64)
    return SamplerData(net, int(count), (1 << bits) - 1, (bits + 1) // 2)


class SampleKey(NamedTuple):
    """The random numbers of one camera sample.

    first : 2 + DIMS_PER_VERTEX STRATIFIED_VERTICES float64 in [0, 1), the pixel jitter (2) and the six
        numbers of each of the first STRATIFIED_VERTICES vertices, drawn when the sample starts;
        path : the sample's key for :func:`rng.uniform` (the deeper vertices).
    """

    first: tuple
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
    """Fill ``table`` (TABLE_ROWS, GROUP_LANES) uint32 with the hashes of the pixel whose key is
    ``pixel`` (:func:`rng.pixel_key`), one column per group: the keys of the permutation's rounds
    (rows XOR_ROW and MULTIPLIER_ROW on) and the digital shift (SHIFT_X_ROW, SHIFT_Y_ROW). The keys
    depend on the pixel alone, so a sample's permutations are a xor, a multiply and a xor-shift per
    round, for all groups at once (:func:`shuffle_indices`). Nothing for a table of no rows (the
    independent sampler's)."""
    if table.shape[0] == 0:
        return
    for group in range(GROUPS):  # the padding columns are permuted, never read
        h = hash_dim(pixel, group)
        g = mix64(h)
        k = h
        for r in range(PERMUTATION_ROUNDS):
            table[XOR_ROW + r, group] = k & _M32
            table[MULTIPLIER_ROW + r, group] = (k >> _S32) | _ONE
            k = g if r == 0 else (k ^ (g >> _S23)) * GOLDEN
        shift = mix64(g)
        table[SHIFT_X_ROW, group] = shift & _M32
        table[SHIFT_Y_ROW, group] = shift >> _S32


@nb.njit(**JIT, inline="always")
def permute_bits(x, table, group, mask, half):
    """A bijection of the integers 0 .. mask (mask = 2^m - 1 < 2^32, half = ceil(m / 2)) keyed by the
    round keys of group ``group`` in ``table`` (:func:`pixel_table`): PERMUTATION_ROUNDS rounds of xor,
    odd multiply and xor-shift, each invertible modulo 2^m. The scalar reference of
    :func:`shuffle_indices`.

    Their low bits are close to linear in the input's, so few rounds leave two groups' permutations
    related; with PERMUTATION_ROUNDS rounds the correlation of two groups' coordinates is within 10 %
    of that of independent permutations (tests/test_sampler.py)."""
    for r in range(PERMUTATION_ROUNDS):
        x = ((x ^ table[XOR_ROW + r, group]) * table[MULTIPLIER_ROW + r, group]) & mask
        x ^= x >> half
    return x


@nb.njit(**JIT, inline="always")
def shuffled_index(sampler, table, index, group):
    """Sample ``index``'s place in group ``group``'s permutation of 0 .. count - 1: :func:`permute_bits`
    of 0 .. mask, applied again until it lands below count. The scalar reference of
    :func:`shuffle_indices`."""
    mask, half = np.uint64(sampler.mask), np.uint64(sampler.half)
    i = np.uint64(index)
    while True:
        i = permute_bits(i, table, group, mask, half)
        if i < np.uint64(sampler.count):
            return i


@intrinsic
def _permute_all_groups(typingctx, table, index, mask, half):
    """:func:`permute_bits` of ``index`` for the GROUP_LANES columns of ``table`` at once, written to
    row INDEX_ROW: a sequence of <VECTOR_LANES x i32> instructions per VECTOR_LANES columns (the low
    32 bits of each product are all the 64-bit reference keeps, since mask < 2^32).

    LLVM does not vectorise the same loop written in Python (it cannot tell the rows read from the
    row written). The vectors are 256-bit, not 512-bit: 512-bit integer multiplies lower the core's
    clock for the rest of the render."""

    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        i32 = ir.IntType(32)
        lanes = ir.VectorType(i32, VECTOR_LANES)
        intp = context.get_value_type(types.intp)

        def row(k, first):
            slot = ir.Constant(intp, k * GROUP_LANES + first)
            return builder.bitcast(builder.gep(ary.data, [slot]), lanes.as_pointer())

        def lanes_of(k):
            return splat(
                builder, builder.trunc(context.cast(builder, args[k], sig.args[k], types.uint64), i32), lanes
            )

        start, m, h = lanes_of(1), lanes_of(2), lanes_of(3)
        for first in range(0, GROUP_LANES, VECTOR_LANES):
            x = start
            for r in range(PERMUTATION_ROUNDS):
                keyed = builder.xor(x, builder.load(row(XOR_ROW + r, first), align=4))
                x = builder.and_(builder.mul(keyed, builder.load(row(MULTIPLIER_ROW + r, first), align=4)), m)
                x = builder.xor(x, builder.lshr(x, h))
            builder.store(x, row(INDEX_ROW, first), align=4)
        return context.get_dummy_value()

    if not (isinstance(table, types.Array) and table.dtype == types.uint32 and table.layout == "C"):
        raise TypeError("_permute_all_groups needs a C-contiguous uint32 sampler table")
    return types.none(table, index, mask, half), codegen


@nb.njit(**JIT, inline="always")
def shuffle_indices(sampler, table, index):
    """Write sample ``index``'s place in every group's permutation of 0 .. count - 1 to ``table`` row
    INDEX_ROW (:func:`shuffled_index` of each group): :func:`permute_bits` of 0 .. mask for all groups
    at once, applied again to a group whose index lands at or above count (never when count is a power
    of two)."""
    mask, half = np.uint64(sampler.mask), np.uint64(sampler.half)
    _permute_all_groups(table, index, mask, half)
    if sampler.count == sampler.mask + 1:
        return
    count = np.uint64(sampler.count)
    for group in range(GROUPS):
        i = np.uint64(table[INDEX_ROW, group])
        while i >= count:
            i = permute_bits(i, table, group, mask, half)
        table[INDEX_ROW, group] = i


@nb.njit(**JIT, inline="always")
def _point(net, i):
    if i < net.shape[0]:
        return net[i, 0], net[i, 1]
    return net_point(i)


@nb.njit(**JIT, inline="always")
def stratified_2d(sampler, table, group):
    """Group ``group``'s two floats in [0, 1) for the sample whose indices :func:`shuffle_indices` wrote
    to ``table``."""
    x, y = _point(sampler.net, np.uint64(table[INDEX_ROW, group]))
    return float(x ^ table[SHIFT_X_ROW, group]) * _INV_2_32, float(y ^ table[SHIFT_Y_ROW, group]) * _INV_2_32


@nb.njit(**JIT, inline="always")
def stratified_1d(sampler, table, group):
    """Group ``group``'s first coordinate (see :func:`stratified_2d`)."""
    x, _ = _point(sampler.net, np.uint64(table[INDEX_ROW, group]))
    return float(x ^ table[SHIFT_X_ROW, group]) * _INV_2_32


@nb.njit(**JIT, inline="always")
def _uniform_vertex(path, depth):
    base = 2 + DIMS_PER_VERTEX * depth
    return (
        uniform(path, base),
        uniform(path, base + 1),
        uniform(path, base + 2),
        uniform(path, base + 3),
        uniform(path, base + 4),
        uniform(path, base + 5),
    )


@nb.njit(**JIT, inline="always")
def _stratified_vertex(sampler, table, depth):
    group = 1 + GROUPS_PER_VERTEX * depth
    pick = stratified_1d(sampler, table, group)
    light_u, light_v = stratified_2d(sampler, table, group + 1)
    brdf_u, brdf_v = stratified_2d(sampler, table, group + 2)
    return pick, light_u, light_v, brdf_u, brdf_v, stratified_1d(sampler, table, group + 3)


@nb.njit(**JIT, inline="always")
def sample_key(sampler, table, pixel, index):
    """The :class:`SampleKey` of sample ``index`` of the pixel whose key is ``pixel`` (:func:`rng.pixel_key`);
    sampler : :class:`SamplerData`; table : the pixel's :func:`pixel_table` (filled by the caller; it
    also receives the sample's permuted indices).

    The numbers of all stratified vertices are drawn here, before the camera ray is traced, since
    they do not depend on the path: one vector sequence permutes the sample index for every group."""
    path = sample_path_key(pixel, index)
    if table.shape[0] == 0:
        first = (uniform(path, 0), uniform(path, 1)) + _uniform_vertex(path, 0) + _uniform_vertex(path, 1)
    else:
        shuffle_indices(sampler, table, index)
        first = (
            stratified_2d(sampler, table, 0)
            + _stratified_vertex(sampler, table, 0)
            + _stratified_vertex(sampler, table, 1)
        )
    return SampleKey(first, path)


@nb.njit(**JIT, inline="always")
def pixel_jitter(key):
    """The sample's position inside its pixel, (jx, jy) in [0, 1)^2."""
    return key.first[0], key.first[1]


@nb.njit(**JIT, inline="always")
def vertex_samples(key, depth):
    """The six numbers of path vertex ``depth`` (0: the camera ray's hit), each in [0, 1): emitter pick,
    point on the emitter (2), BRDF sample (2), Russian roulette. Unstratified, they are dimensions
    2 + 6 depth + (0 .. 5) of :func:`rng.uniform`."""
    if depth >= STRATIFIED_VERTICES:
        return _uniform_vertex(key.path, depth)
    f = key.first
    base = 2 + DIMS_PER_VERTEX * depth
    return f[base], f[base + 1], f[base + 2], f[base + 3], f[base + 4], f[base + 5]


@nb.njit(cache=True)
def group_samples(sampler, seed, pixel, group):
    """(count, 2) float64: 2-d group ``group`` (0: the pixel jitter, 1 + 4 depth + (0: emitter pick, 1:
    point on the emitter, 2: BRDF sample, 3: Russian roulette)) for every sample of ``pixel`` (for tests
    and plots; the 1-d groups are the first column)."""
    table = np.empty((TABLE_ROWS, GROUP_LANES), np.uint32)
    key_of_pixel = pixel_key(seed, pixel)
    pixel_table(table, key_of_pixel)
    out = np.empty((sampler.count, 2))
    for s in range(sampler.count):
        shuffle_indices(sampler, table, s)
        out[s, 0], out[s, 1] = stratified_2d(sampler, table, group)
    return out
