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

Each triangle's record (its box and keys, :func:`triangle_records`) moves with it when a node's
triangles are partitioned, so that every pass over a node reads its records in memory order; read
through the triangle order instead, the passes jump about memory as soon as the order is shuffled
(the faces of a mesh file in an order of no spatial sense most of all).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..brdf.jit import JIT
from .rows import take_row
from .simd import LANES

N_BINS = 16
MAX_LEAF = 16  # a node with more triangles is always split (four SIMD groups)
COST_TRAVERSAL = 1.0
COST_TRIANGLE = 1.0
SPLIT_KEYS = 4  # what triangles are binned by: centroid x, y, z and the log2 of their box area
SIZE_KEY = 3
SIZE_SPLIT_MIN_LOG2 = 8.0  # size splits are tried where box areas in a node differ by 2^8 or more
KEY = 6  # a triangle record's columns: its box (min xyz, max xyz), then its SPLIT_KEYS keys
RECORD_SIZE = KEY + SPLIT_KEYS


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


@nb.njit(cache=True, inline="always")
def _scratch():
    """The working arrays of :func:`_split_node` (one set per subtree built)."""
    return (
        np.empty((SPLIT_KEYS, N_BINS, 3)),
        np.empty((SPLIT_KEYS, N_BINS, 3)),
        np.empty((SPLIT_KEYS, N_BINS), np.int64),
        np.empty(SPLIT_KEYS),
        np.empty(N_BINS),
        np.empty(N_BINS, np.int64),
        np.empty(3),
        np.empty(3),
        np.empty(SPLIT_KEYS),
        np.empty(SPLIT_KEYS),
    )


@nb.njit(cache=True, inline="always")
def _split_node(node, start, end, depth, records, order, bounds, first, count, scratch):
    """The SAH decision for the node over the triangles order[start:end] (their records
    records[start:end], kept in the same order) at ``depth``: writes its box to bounds[node]; for a
    leaf writes first[node], count[node] and returns -1, else returns mid, with order[start:end] and
    records[start:end] partitioned alike so that order[start:mid] is the left child's (the decision
    reads that range alone)."""
    bin_lo, bin_hi, bin_n, axis_scale, right_area, right_n, lo, hi, clo, chi = scratch
    for k in range(3):
        lo[k], hi[k] = np.inf, -np.inf
    for k in range(SPLIT_KEYS):
        clo[k], chi[k] = np.inf, -np.inf
    for i in range(start, end):
        for k in range(3):
            lo[k] = min(lo[k], records[i, k])
            hi[k] = max(hi[k], records[i, 3 + k])
        for k in range(SPLIT_KEYS):
            clo[k] = min(clo[k], records[i, KEY + k])
            chi[k] = max(chi[k], records[i, KEY + k])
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
                t_lo0, t_lo1, t_lo2 = records[i, 0], records[i, 1], records[i, 2]
                t_hi0, t_hi1, t_hi2 = records[i, 3], records[i, 4], records[i, 5]
                for axis in range(SPLIT_KEYS):
                    if axis_scale[axis] < 0.0:
                        continue
                    b = _bin_of(records[i, KEY + axis], clo[axis], axis_scale[axis], n_bins)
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
        return -1

    mid = start
    if best_axis >= 0:
        extent = chi[best_axis] - clo[best_axis]
        scale = n_bins * (1.0 - 1e-9) / extent
        i, j = start, end - 1
        while i <= j:
            b = _bin_of(records[i, KEY + best_axis], clo[best_axis], scale, n_bins)
            if b <= best_split:
                i += 1
            else:
                order[i], order[j] = order[j], order[i]
                for k in range(RECORD_SIZE):
                    records[i, k], records[j, k] = records[j, k], records[i, k]
                j -= 1
        mid = i
    if mid == start or mid == end:  # all keys coincide: split the list in half
        mid = start + n // 2
    return mid


@nb.njit(cache=True)
def _build_below(root, start, end, depth, records, order, bounds, first, count, next_node):
    """The subtree of node ``root`` over order[start:end] at ``depth``, depth first and left first, its
    new nodes numbered in pairs from next_node up (a subtree over n triangles adds at most 2 n - 2).
    Returns (the next free number, the depth of its deepest leaf)."""
    scratch = _scratch()
    stack_node = np.empty(256, np.int64)
    stack_start = np.empty(256, np.int64)
    stack_end = np.empty(256, np.int64)
    stack_depth = np.empty(256, np.int64)
    stack_node[0], stack_start[0], stack_end[0], stack_depth[0] = root, start, end, depth
    sp = 1
    max_depth = depth
    while sp > 0:
        sp -= 1
        node, start, end, depth = stack_node[sp], stack_start[sp], stack_end[sp], stack_depth[sp]
        max_depth = max(max_depth, depth)
        mid = _split_node(node, start, end, depth, records, order, bounds, first, count, scratch)
        if mid < 0:
            continue
        left = next_node
        next_node += 2
        first[node] = left
        count[node] = 0
        stack_node[sp], stack_start[sp], stack_end[sp], stack_depth[sp] = left + 1, mid, end, depth + 1
        sp += 1
        stack_node[sp], stack_start[sp], stack_end[sp], stack_depth[sp] = left, start, mid, depth + 1
        sp += 1
    return next_node, max_depth


@nb.njit(cache=True)
def build_tree(records):
    """Binned SAH build. records : (F, RECORD_SIZE) each triangle's box (min xyz, max xyz) and what it is
    binned by (:func:`split_keys`, from column KEY), as :func:`triangle_records` makes them; the build
    moves them with the triangles (reading them in the order it visits them): after it, records[s] is
    the record of triangle order[s]. Returns the node arrays (nodes numbered as a depth-first,
    left-first build allocates them: the root 0, each split's children the next two numbers), order,
    depth."""
    n_tris = records.shape[0]
    max_nodes = max(1, 2 * n_tris - 1)
    bounds = np.empty((max_nodes, 6))
    first = np.zeros(max_nodes, np.int32)
    count = np.zeros(max_nodes, np.int32)
    order = np.arange(n_tris).astype(np.int32)
    n_nodes, max_depth = _build_below(0, 0, n_tris, 0, records, order, bounds, first, count, 1)
    return bounds[:n_nodes].copy(), first[:n_nodes].copy(), count[:n_nodes].copy(), order, max_depth


@nb.njit(cache=True)
def _grown_rows(rows):
    grown = np.empty((2 * rows.shape[0], rows.shape[1]), rows.dtype)
    grown[: rows.shape[0]] = rows
    return grown


def build_tree_parallel(records, grain, n_threads):
    """:func:`build_tree`'s tree (the same arrays, bit for bit: each node's decision reads its own
    range of triangles alone; the records moved alike), built on all threads: the nodes over more
    than ``grain`` triangles are split first, one after another; the subtrees below them are built
    side by side on n_threads threads, largest first, each thread taking the next from a shared
    counter (:func:`_grown_tree`); a last pass numbers the nodes as build_tree does
    (:func:`_numbered_tree`). The records are let go before that pass when the caller keeps no
    reference to them (as :func:`shadelab.trace.bvh.build_binary_tree` does): at 10M triangles they
    are 0.8 GB, and the pass allocates the tree's arrays anew."""
    n_tris = records.shape[0]
    bounds, first, count, order, max_depth = _grown_tree(records, grain, n_threads)
    del records
    return (*_numbered_tree(bounds, first, count, n_tris, max_depth), order, max_depth)


@nb.njit(cache=True, parallel=True)
def _grown_tree(records, grain, n_threads):
    """The nodes of :func:`build_tree_parallel` in the order the build makes them: (bounds, first,
    count) arrays of room for 2 F nodes (their unused rows never written), order, depth."""
    n_tris = records.shape[0]
    capacity = max(1, 2 * n_tris)
    bounds = np.empty((capacity, 6))
    first = np.zeros(capacity, np.int32)
    count = np.zeros(capacity, np.int32)
    order = np.arange(n_tris).astype(np.int32)
    # the top, breadth first: a node over at most grain triangles becomes a task
    queue = np.empty((64, 4), np.int64)  # (node, start, end, depth), grown as needed
    tasks = np.empty((64, 4), np.int64)
    queue[0, 0], queue[0, 1], queue[0, 2], queue[0, 3] = 0, 0, n_tris, 0
    head, tail, n_tasks, next_node, max_depth = 0, 1, 0, 1, 0
    scratch = _scratch()
    while head < tail:
        node, start, end, depth = queue[head, 0], queue[head, 1], queue[head, 2], queue[head, 3]
        head += 1
        if end - start <= grain:
            if n_tasks == tasks.shape[0]:
                tasks = _grown_rows(tasks)
            tasks[n_tasks, 0], tasks[n_tasks, 1], tasks[n_tasks, 2], tasks[n_tasks, 3] = (
                node,
                start,
                end,
                depth,
            )
            n_tasks += 1
            continue
        max_depth = max(max_depth, depth)
        mid = _split_node(node, start, end, depth, records, order, bounds, first, count, scratch)
        if mid < 0:
            continue
        first[node] = next_node
        count[node] = 0
        if tail + 2 > queue.shape[0]:
            queue = _grown_rows(queue)
        queue[tail, 0], queue[tail, 1], queue[tail, 2], queue[tail, 3] = next_node, start, mid, depth + 1
        queue[tail + 1, 0], queue[tail + 1, 1], queue[tail + 1, 2], queue[tail + 1, 3] = (
            next_node + 1,
            mid,
            end,
            depth + 1,
        )
        tail += 2
        next_node += 2
    # each task's numbers: 2 n - 2 of its own after the top's
    sizes = np.empty(n_tasks, np.int64)  # (loops: Numba's parallel lowering of the array expression
    for t in range(n_tasks):  # tasks[:n][np.argsort(...)] indexed out of bounds)
        sizes[t] = tasks[t, 1] - tasks[t, 2]
    by_size = np.argsort(sizes, kind="mergesort")
    largest_first = np.empty((n_tasks, 4), np.int64)
    for t in range(n_tasks):
        for c in range(4):
            largest_first[t, c] = tasks[by_size[t], c]
    tasks = largest_first
    base = np.empty(n_tasks + 1, np.int64)
    base[0] = next_node
    for k in range(n_tasks):
        base[k + 1] = base[k] + max(0, 2 * (tasks[k, 2] - tasks[k, 1]) - 2)
    deepest = np.zeros(n_tasks, np.int64)
    counter = np.zeros(1, np.int64)
    for _ in nb.prange(n_threads):  # (names of its own: Numba's parallel loops share outer ones)
        task = take_row(counter, 0, n_tasks)
        while task >= 0:
            subtree = _build_below(
                tasks[task, 0], tasks[task, 1], tasks[task, 2], tasks[task, 3], records, order, bounds, first,
                count, base[task],
            )  # fmt: skip
            deepest[task] = subtree[1]
            task = take_row(counter, 0, n_tasks)
    for k in range(n_tasks):
        max_depth = max(max_depth, deepest[k])
    return bounds, first, count, order, max_depth


@nb.njit(cache=True)
def _numbered_tree(bounds, first, count, n_tris, max_depth):
    """(bounds, first, count) of the nodes of :func:`_grown_tree` renumbered as :func:`build_tree`
    numbers them: depth first, left first, each split's children the next two."""
    capacity = count.shape[0]
    number = np.full(capacity, -1, np.int32)
    number[0] = 0
    n_nodes = 1
    stack = np.empty(max_depth + 3, np.int64)
    stack[0] = 0
    sp = 1
    while sp > 0:
        sp -= 1
        node = stack[sp]
        if count[node] == 0 and n_tris > 0:
            left = first[node]
            number[left] = n_nodes
            number[left + 1] = n_nodes + 1
            n_nodes += 2
            stack[sp] = left + 1
            stack[sp + 1] = left
            sp += 2
    out_bounds = np.empty((n_nodes, 6))
    out_first = np.empty(n_nodes, np.int32)
    out_count = np.empty(n_nodes, np.int32)
    for node in range(capacity):
        m = number[node]
        if m < 0:
            continue
        for k in range(6):
            out_bounds[m, k] = bounds[node, k]
        out_count[m] = count[node]
        out_first[m] = first[node] if count[node] > 0 or n_tris == 0 else number[first[node]]
    return out_bounds, out_first, out_count


def split_keys(centroid: np.ndarray, tri_lo: np.ndarray, tri_hi: np.ndarray) -> np.ndarray:
    """(F, SPLIT_KEYS) float64: what the build bins each triangle by. Columns 0-2 the centroid (world,
    metres), column SIZE_KEY the log2 of its box's half surface area (m^2; boxes of no area count as
    2^-60 of the scene's, so one point triangle does not stretch the bins).

    centroid, tri_lo, tri_hi : (F, 3) the triangles' centroids and boxes.
    """
    extent = tri_hi - tri_lo
    half_area = extent[:, 0] * extent[:, 1] + extent[:, 1] * extent[:, 2] + extent[:, 2] * extent[:, 0]
    keys = np.empty((centroid.shape[0], SPLIT_KEYS))
    keys[:, :3] = centroid
    keys[:, SIZE_KEY] = _size_key(half_area, tri_hi.max(axis=0) - tri_lo.min(axis=0))
    return keys


def _size_key(half_area: np.ndarray, scene_extent: np.ndarray) -> np.ndarray:
    """(F,) log2 of the boxes' half areas (F,), at least 2^-60 of the square of the scene box's edge
    sum (scene_extent (3,): its edge lengths)."""
    scene = float(scene_extent.sum()) ** 2
    return np.log2(np.maximum(half_area, scene * 2.0**-60 + 1e-300))


def triangle_records(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, RECORD_SIZE) float64 the build's input (:func:`build_tree`): each triangle's box and its
    :func:`split_keys`, from positions (V, 3) float64 and faces (F, 3) int64 in one pass on all
    threads; the same numbers as :func:`split_keys` of NumPy's corner gathers (the reference; put in
    one array by :func:`records_of`)."""
    n_chunks = max(1, min(nb.get_num_threads() * RECORD_CHUNKS_PER_THREAD, len(faces) // 4096))
    records, union = _triangle_records(positions, faces, n_chunks)
    records[:, KEY + SIZE_KEY] = _size_key(records[:, KEY + SIZE_KEY], union[3:] - union[:3])
    return records


def triangle_keys(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tri_lo (F, 3), tri_hi (F, 3), keys (F, SPLIT_KEYS)): the columns of :func:`triangle_records`."""
    records = triangle_records(positions, faces)
    return records[:, :3], records[:, 3:KEY], records[:, KEY:]


def records_of(tri_lo: np.ndarray, tri_hi: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """(F, RECORD_SIZE) the build's records of the boxes tri_lo, tri_hi (F, 3) and keys (F, SPLIT_KEYS)."""
    return np.ascontiguousarray(np.concatenate([tri_lo, tri_hi, keys], axis=1), np.float64)


RECORD_CHUNKS_PER_THREAD = 4


@nb.njit(cache=True, parallel=True)
def _triangle_records(positions, faces, n_chunks):
    """The boxes, the centroids and the boxes' half areas (in column KEY + SIZE_KEY) of the triangles,
    and the union (6,) of their boxes: NumPy's arithmetic (no fused operations, the same order), in
    n_chunks runs of faces side by side (each with its own union: minima and maxima are exact)."""
    n = faces.shape[0]
    records = np.empty((n, RECORD_SIZE))
    unions = np.empty((n_chunks, 6))
    for chunk in nb.prange(n_chunks):
        unions[chunk, :3], unions[chunk, 3:] = np.inf, -np.inf
        for f in range(chunk * n // n_chunks, (chunk + 1) * n // n_chunks):
            a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
            for k in range(3):
                x0, x1, x2 = positions[a, k], positions[b, k], positions[c, k]
                lo, hi = min(min(x0, x1), x2), max(max(x0, x1), x2)
                records[f, k], records[f, 3 + k] = lo, hi
                records[f, KEY + k] = (x0 + x1 + x2) / 3.0
                unions[chunk, k] = min(unions[chunk, k], lo)
                unions[chunk, 3 + k] = max(unions[chunk, 3 + k], hi)
            ex, ey, ez = (
                records[f, 3] - records[f, 0],
                records[f, 4] - records[f, 1],
                records[f, 5] - records[f, 2],
            )
            records[f, KEY + SIZE_KEY] = ex * ey + ey * ez + ez * ex
    union = np.array([np.inf, np.inf, np.inf, -np.inf, -np.inf, -np.inf])
    for chunk in range(n_chunks):
        for k in range(3):
            union[k] = min(union[k], unions[chunk, k])
            union[3 + k] = max(union[3 + k], unions[chunk, 3 + k])
    return records, union
