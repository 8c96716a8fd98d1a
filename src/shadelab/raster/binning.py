"""Binning: sort the surviving triangles into square screen tiles, so that tiles can be rasterized in
parallel, each by one thread that owns its samples (no races, no locks).

Two passes over K chunks of the triangle ids: count (chunk, tile) pairs, prefix-sum them into offsets,
then write the ids. Within a tile the ids stay in increasing order, so the depth test resolves ties the
same way on any number of threads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ..brdf.jit import PARALLEL_JIT
from .buffers import frame_buffer, growable_buffer

# samples per tile side: fewer (triangle, tile) pairs than 32, and a tile's buffers (0.5 MB) still fit
# the L2 cache
TILE = 128
CHUNKS = 64


@dataclass(frozen=True)
class TileBins:
    """Triangle ids per tile.

    start : (n_tiles + 1,) int64; the ids of tile k are ids[start[k]:start[k + 1]]
    ids : (N,) int64 triangle ids (see :mod:`shadelab.raster.corners`)
    tiles_x, tiles_y : tile grid size; tile k covers tile row k // tiles_x, column k % tiles_x
    """

    start: np.ndarray
    ids: np.ndarray
    tiles_x: int
    tiles_y: int


@nb.njit(**PARALLEL_JIT)
def _count(alive, bounds, tiles_x, counts):
    n = alive.shape[0]
    chunks = counts.shape[0]
    for c in nb.prange(chunks):
        for t in range(c * n // chunks, (c + 1) * n // chunks):
            if alive[t]:
                tx0, tx1 = bounds[t, 0] // TILE, bounds[t, 1] // TILE
                ty0, ty1 = bounds[t, 2] // TILE, bounds[t, 3] // TILE
                for ty in range(ty0, ty1 + 1):
                    for tx in range(tx0, tx1 + 1):
                        counts[c, ty * tiles_x + tx] += 1


@nb.njit(**PARALLEL_JIT)
def _fill(alive, bounds, tiles_x, offsets, ids):
    n = alive.shape[0]
    chunks = offsets.shape[0]
    for c in nb.prange(chunks):
        for t in range(c * n // chunks, (c + 1) * n // chunks):
            if alive[t]:
                tx0, tx1 = bounds[t, 0] // TILE, bounds[t, 1] // TILE
                ty0, ty1 = bounds[t, 2] // TILE, bounds[t, 3] // TILE
                for ty in range(ty0, ty1 + 1):
                    for tx in range(tx0, tx1 + 1):
                        k = ty * tiles_x + tx
                        ids[offsets[c, k]] = t
                        offsets[c, k] += 1


def bin_stage(alive, bounds, width: int, height: int) -> TileBins:
    """Bin the alive triangles (F + C,) with sample bounds (F + C, 4) (see culling) into TILE x TILE
    sample tiles of the width x height grid."""
    tiles_x, tiles_y = -(-width // TILE), -(-height // TILE)
    n_tiles = tiles_x * tiles_y
    # CHUNKS chunks of triangle ids share the work among threads; on one thread a single chunk does (the
    # prefix sums over CHUNKS x n_tiles counts would cost as much as the binning itself)
    chunks = CHUNKS if nb.get_num_threads() > 1 else 1
    counts = frame_buffer("bin_counts", (chunks, n_tiles), np.int64)
    counts[:] = 0
    _count(alive, bounds, tiles_x, counts)
    per_tile = counts.sum(axis=0)
    start = np.zeros(n_tiles + 1, dtype=np.int64)
    np.cumsum(per_tile, out=start[1:])
    # offsets[c, k]: where chunk c writes its first id in tile k
    offsets = start[:-1][None, :] + np.cumsum(counts, axis=0) - counts
    ids = growable_buffer("bin_ids", (int(start[-1]),), np.int64)
    _fill(alive, bounds, tiles_x, np.ascontiguousarray(offsets), ids)
    return TileBins(start=start, ids=ids, tiles_x=tiles_x, tiles_y=tiles_y)
