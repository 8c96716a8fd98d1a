"""The BVH build: binned SAH, top-down, in Numba (:func:`build_tree`).

At each node the triangle centroids are dropped into ``N_BINS`` bins along each axis, and the split
between bins with the lowest surface-area-heuristic cost is taken (or a leaf, when that is cheaper).
Where the triangles of a node differ in size by a large factor (box areas 2^SIZE_SPLIT_MIN_LOG2 apart
or more), their size is binned as a fourth axis: centroids cannot part the walls of a room from a fine
mesh inside it (the walls' centroids lie all around the mesh's): without it the walls' triangles end in
leaves deep inside the mesh's subtrees, every box above them stretches to the whole room, and a ray
descends into the mesh to reach a wall. Below that factor the size axis is left out: among triangles
of like sizes its SAH-cheaper trees traverse slower. A leaf's intersection cost is counted in SIMD
groups of LANES triangles (one group test costs about one triangle test), so leaves fill their groups.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..brdf.jit import JIT
from .simd import LANES

N_BINS = 16
MAX_LEAF = 16  # a node with more triangles is always split (four SIMD groups)
COST_TRAVERSAL = 1.0
COST_TRIANGLE = 1.0
SPLIT_KEYS = 4  # what triangles are binned by: centroid x, y, z and the log2 of their box area
SIZE_KEY = 3
SIZE_SPLIT_MIN_LOG2 = 8.0  # size splits are tried where box areas in a node differ by 2^8 or more


@nb.njit(**JIT)
def _bin_of(c, lo, scale, n_bins):
    b = int((c - lo) * scale)
    if b < 0:
        return 0
    if b >= n_bins:
        return n_bins - 1
    return b


@nb.njit(**JIT)
def half_area(lo0, lo1, lo2, hi0, hi1, hi2):
    dx, dy, dz = hi0 - lo0, hi1 - lo1, hi2 - lo2
    if dx < 0.0 or dy < 0.0 or dz < 0.0:
        return 0.0
    return dx * dy + dy * dz + dz * dx


@nb.njit(cache=True, inline="always")
def _grown(lo0, lo1, lo2, hi0, hi1, hi2, lo, hi):
    """The box (lo0, lo1, lo2, hi0, hi1, hi2) grown to hold the box lo (3,), hi (3,)."""
    return (
        min(lo0, lo[0]),
        min(lo1, lo[1]),
        min(lo2, lo[2]),
        max(hi0, hi[0]),
        max(hi1, hi[1]),
        max(hi2, hi[2]),
    )


@nb.njit(cache=True, inline="always")
def _groups(n):
    """SIMD groups a leaf of n triangles takes: the SAH's unit of intersection cost, since one group test
    costs what one triangle test does (:func:`group_hit`)."""
    return (n + LANES - 1) // LANES


@nb.njit(cache=True)
def build_tree(tri_lo, tri_hi, keys):
    """Binned SAH build. tri_lo, tri_hi : (F, 3) triangle boxes; keys : (F, SPLIT_KEYS) what triangles are
    binned by (:func:`split_keys`). Returns the node arrays, order, depth."""
    n_tris = tri_lo.shape[0]
    max_nodes = max(1, 2 * n_tris - 1)
    bounds = np.empty((max_nodes, 6))
    first = np.zeros(max_nodes, np.int32)
    count = np.zeros(max_nodes, np.int32)
    order = np.arange(n_tris).astype(np.int32)

    bin_lo = np.empty((SPLIT_KEYS, N_BINS, 3))
    bin_hi = np.empty((SPLIT_KEYS, N_BINS, 3))
    bin_n = np.empty((SPLIT_KEYS, N_BINS), np.int64)
    axis_scale = np.empty(SPLIT_KEYS)
    right_area = np.empty(N_BINS)
    right_n = np.empty(N_BINS, np.int64)
    lo, hi, clo, chi = np.empty(3), np.empty(3), np.empty(SPLIT_KEYS), np.empty(SPLIT_KEYS)

    stack_node = np.empty(256, np.int64)
    stack_start = np.empty(256, np.int64)
    stack_end = np.empty(256, np.int64)
    stack_depth = np.empty(256, np.int64)
    sp = 0
    stack_node[0], stack_start[0], stack_end[0], stack_depth[0] = 0, 0, n_tris, 0
    sp = 1
    n_nodes = 1
    max_depth = 0
    while sp > 0:
        sp -= 1
        node, start, end, depth = stack_node[sp], stack_start[sp], stack_end[sp], stack_depth[sp]
        max_depth = max(max_depth, depth)
        for k in range(3):
            lo[k], hi[k] = np.inf, -np.inf
        for k in range(SPLIT_KEYS):
            clo[k], chi[k] = np.inf, -np.inf
        for i in range(start, end):
            t = order[i]
            for k in range(3):
                lo[k] = min(lo[k], tri_lo[t, k])
                hi[k] = max(hi[k], tri_hi[t, k])
            for k in range(SPLIT_KEYS):
                clo[k] = min(clo[k], keys[t, k])
                chi[k] = max(chi[k], keys[t, k])
        for k in range(3):
            bounds[node, k] = lo[k]
            bounds[node, 3 + k] = hi[k]
        n = end - start
        parent_area = half_area(lo[0], lo[1], lo[2], hi[0], hi[1], hi[2])

        best_cost = np.inf
        best_axis = -1
        best_split = 0
        n_bins = min(N_BINS, 4 + n // 4)  # small nodes need fewer candidate planes
        if n > 1:
            # one pass bins the node's triangles along every axis that can part them
            active = 0
            for axis in range(SPLIT_KEYS):
                extent = chi[axis] - clo[axis]
                if extent <= 0.0 or (axis == SIZE_KEY and extent < SIZE_SPLIT_MIN_LOG2):
                    axis_scale[axis] = -1.0
                    continue
                active += 1
                axis_scale[axis] = n_bins * (1.0 - 1e-9) / extent
                for b in range(n_bins):
                    bin_n[axis, b] = 0
                    for k in range(3):
                        bin_lo[axis, b, k] = np.inf
                        bin_hi[axis, b, k] = -np.inf
            if active > 0:
                for i in range(start, end):
                    t = order[i]
                    t_lo0, t_lo1, t_lo2 = tri_lo[t, 0], tri_lo[t, 1], tri_lo[t, 2]
                    t_hi0, t_hi1, t_hi2 = tri_hi[t, 0], tri_hi[t, 1], tri_hi[t, 2]
                    for axis in range(SPLIT_KEYS):
                        if axis_scale[axis] < 0.0:
                            continue
                        b = _bin_of(keys[t, axis], clo[axis], axis_scale[axis], n_bins)
                        bin_n[axis, b] += 1
                        bin_lo[axis, b, 0] = min(bin_lo[axis, b, 0], t_lo0)
                        bin_lo[axis, b, 1] = min(bin_lo[axis, b, 1], t_lo1)
                        bin_lo[axis, b, 2] = min(bin_lo[axis, b, 2], t_lo2)
                        bin_hi[axis, b, 0] = max(bin_hi[axis, b, 0], t_hi0)
                        bin_hi[axis, b, 1] = max(bin_hi[axis, b, 1], t_hi1)
                        bin_hi[axis, b, 2] = max(bin_hi[axis, b, 2], t_hi2)
            for axis in range(SPLIT_KEYS):
                if axis_scale[axis] < 0.0:
                    continue
                # sweep from the right: area and count of bins b .. n_bins-1
                r0, r1, r2, s0, s1, s2 = np.inf, np.inf, np.inf, -np.inf, -np.inf, -np.inf
                rn = 0
                for b in range(n_bins - 1, 0, -1):
                    r0, r1, r2, s0, s1, s2 = _grown(r0, r1, r2, s0, s1, s2, bin_lo[axis, b], bin_hi[axis, b])
                    rn += bin_n[axis, b]
                    right_area[b] = half_area(r0, r1, r2, s0, s1, s2)
                    right_n[b] = rn
                l0, l1, l2, m0, m1, m2 = np.inf, np.inf, np.inf, -np.inf, -np.inf, -np.inf
                ln = 0
                for b in range(n_bins - 1):  # split between bin b and b + 1
                    l0, l1, l2, m0, m1, m2 = _grown(l0, l1, l2, m0, m1, m2, bin_lo[axis, b], bin_hi[axis, b])
                    ln += bin_n[axis, b]
                    if ln == 0 or right_n[b + 1] == 0:
                        continue
                    cost = half_area(l0, l1, l2, m0, m1, m2) * _groups(ln) + right_area[b + 1] * _groups(
                        right_n[b + 1]
                    )
                    if cost < best_cost:
                        best_cost = cost
                        best_axis = axis
                        best_split = b
        leaf_cost = COST_TRIANGLE * _groups(n)
        split_cost = np.inf
        if best_axis >= 0:
            split_cost = COST_TRAVERSAL + COST_TRIANGLE * best_cost / max(parent_area, 1e-300)
        make_leaf = n == 1 or (n <= MAX_LEAF and leaf_cost <= split_cost) or depth >= 250
        if make_leaf and n <= 255:
            first[node] = start
            count[node] = n
            continue

        mid = start
        if best_axis >= 0:
            extent = chi[best_axis] - clo[best_axis]
            scale = n_bins * (1.0 - 1e-9) / extent
            i, j = start, end - 1
            while i <= j:
                b = _bin_of(keys[order[i], best_axis], clo[best_axis], scale, n_bins)
                if b <= best_split:
                    i += 1
                else:
                    order[i], order[j] = order[j], order[i]
                    j -= 1
            mid = i
        if mid == start or mid == end:  # all keys coincide: split the list in half
            mid = start + n // 2
        left = n_nodes
        n_nodes += 2
        first[node] = left
        count[node] = 0
        stack_node[sp], stack_start[sp], stack_end[sp], stack_depth[sp] = left + 1, mid, end, depth + 1
        sp += 1
        stack_node[sp], stack_start[sp], stack_end[sp], stack_depth[sp] = left, start, mid, depth + 1
        sp += 1
    return bounds[:n_nodes].copy(), first[:n_nodes].copy(), count[:n_nodes].copy(), order, max_depth


def split_keys(centroid: np.ndarray, tri_lo: np.ndarray, tri_hi: np.ndarray) -> np.ndarray:
    """(F, SPLIT_KEYS) float64: what the build bins each triangle by. Columns 0-2 the centroid (world,
    metres), column SIZE_KEY the log2 of its box's half surface area (m^2; boxes of no area count as
    2^-60 of the scene's, so one point triangle does not stretch the bins).

    centroid, tri_lo, tri_hi : (F, 3) the triangles' centroids and boxes.
    """
    extent = tri_hi - tri_lo
    half_area = extent[:, 0] * extent[:, 1] + extent[:, 1] * extent[:, 2] + extent[:, 2] * extent[:, 0]
    scene = float((tri_hi.max(axis=0) - tri_lo.min(axis=0)).sum()) ** 2
    keys = np.empty((centroid.shape[0], SPLIT_KEYS))
    keys[:, :3] = centroid
    keys[:, SIZE_KEY] = np.log2(np.maximum(half_area, scene * 2.0**-60 + 1e-300))
    return keys
