"""A bounding volume hierarchy over triangles: binned SAH build and stack traversal, all in Numba.

The build output is a binary tree flattened into arrays. Node ``i`` has the box ``node_bounds[i]``
(min xyz, max xyz). An interior node (``node_count[i] == 0``) has its two children at
``node_first[i]`` and ``node_first[i] + 1``; a leaf holds the triangles
``node_first[i] .. node_first[i] + node_count[i] - 1`` in leaf order, and ``tri_face`` maps a leaf-order
slot back to the mesh's face index.

The build is top-down: at each node the triangle centroids are dropped into ``N_BINS`` bins along
each axis, and the split between bins with the lowest surface-area-heuristic cost is taken (or a
leaf, when that is cheaper). Where the triangles of a node differ in size by a large factor (box areas
2^SIZE_SPLIT_MIN_LOG2 apart or more), their size is binned as a fourth axis: centroids cannot part the
walls of a room from a fine mesh inside it (the walls' centroids lie all around the mesh's): without
it the walls' triangles end in leaves deep inside the mesh's subtrees, every box above them stretches
to the whole room, and a ray descends into the mesh to reach a wall. Below that factor the size axis
is left out: among triangles of like sizes its SAH-cheaper trees traverse slower. A leaf's
intersection cost is counted in SIMD groups of LANES triangles (one group test costs about one
triangle test), so leaves fill their groups.

Traversal reads a second layout of the same tree, made for it (:func:`pack_nodes`): a 4-wide tree.
Each binary interior node whose children are not already grouped into a row becomes one 128-byte
row (two cache lines) of up to four children: its two children, with the interior child of largest
surface replaced by its two children until four are there. A row holds the four child boxes plane by
plane (float32, rounded outward) and their links, so a visit tests four boxes from adjacent slots, a
leaf child is intersected from its parent's row without a visit of its own, and a ray makes about half
as many visits as in the binary tree. A visit tests the four boxes with SIMD instructions
(:mod:`shadelab.trace.simd`). A leaf's triangles lie in groups of LANES (:func:`pack_triangles`,
component by component, padded with triangles nothing hits), and one SIMD sequence tests a group.
The nearest interior child the ray enters is visited next and the others are pushed on a small
explicit stack, so :func:`closest_hit` and :func:`any_hit` can be called from inside other njit
kernels. The two traversals, :func:`closest_hit_from` and :func:`any_hit_from`, are compiled once as
functions of their own (``UNCOUNTED_JIT``, not inlined by Numba): the tracers query the scene from
several places, and a Numba-inlined traversal is typed and lowered again at every one of them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numba as nb
import numpy as np

from ..brdf.jit import JIT, PARALLEL_JIT, UNCOUNTED_JIT
from .simd import LANES, TRIANGLE_COMPONENTS, any_triangle_hit, box_entries, nearest_triangle_hit

N_BINS = 16
MAX_LEAF = 16  # a node with more triangles is always split (four SIMD groups)
COST_TRAVERSAL = 1.0
COST_TRIANGLE = 1.0
SPLIT_KEYS = 4  # what triangles are binned by: centroid x, y, z and the log2 of their box area
SIZE_KEY = 3
SIZE_SPLIT_MIN_LOG2 = 8.0  # size splits are tried where box areas in a node differ by 2^8 or more
WIDTH = LANES  # children per traversal row: the boxes one SIMD box test takes
LO, HI, REF, COUNT = 0, 3 * WIDTH, 6 * WIDTH, 7 * WIDTH  # slot bases in a row (see pack_nodes)
ROW_SLOTS = 8 * WIDTH
GROUP_SLOTS = TRIANGLE_COMPONENTS * LANES  # float64 slots of a leaf group of LANES triangles
FAR_X, FAR_Y, FAR_Z = LO + HI, LO + HI + 2 * WIDTH, LO + HI + 4 * WIDTH  # far plane base = FAR_a - near base
DIR_EPS = 1e-12  # direction components are kept at least this far from 0 so 1/d stays finite
BIG = 1e30  # "no hit" distance


@dataclass(frozen=True)
class BVH:
    """A built hierarchy over F triangles with N nodes.

    node_bounds : (N, 6) float64, world-space box (min x, y, z, max x, y, z), metres
    node_first : (N,) int32, first child (interior) or first triangle slot (leaf)
    node_count : (N,) int32, 0 for interior nodes, number of triangles for leaves
    tri_face : (F,) int32, the face index of each leaf-order slot
    depth : depth of the deepest leaf (the root is depth 0); it sizes the traversal stack (stack_size)
    nodes, links : (M, ROW_SLOTS) float32 and int32 views of one 64-byte-aligned buffer, the M rows of
        the 4-wide traversal layout (see :func:`pack_nodes`)
    groups : (G, TRIANGLE_COMPONENTS, LANES) float64, 64-byte aligned: the leaves' triangles in groups
        of LANES, component by component (see :func:`pack_triangles`); traversal returns a hit as the
        lane index g LANES + j
    lane_slot : (G LANES,) int32, the leaf-order slot of each lane (-1 for padding)
    """

    node_bounds: np.ndarray
    node_first: np.ndarray
    node_count: np.ndarray
    tri_face: np.ndarray
    depth: int
    nodes: np.ndarray
    links: np.ndarray
    groups: np.ndarray
    lane_slot: np.ndarray

    @property
    def stack_size(self) -> int:
        """Entries of the float64 traversal stack: a row pushes at most WIDTH - 1 more than it pops, and
        closest_hit keeps (row, entry distance) pairs."""
        return 2 * ((WIDTH - 1) * self.depth + WIDTH)

    def arrays(self):
        """The arrays the njit queries take, in their argument order."""
        return self.nodes, self.links, self.groups

    @cached_property
    def lane_face(self) -> np.ndarray:
        """(G LANES,) int32: the face index of each lane of :attr:`groups` (-1 for padding)."""
        return np.where(self.lane_slot >= 0, self.tri_face[np.maximum(self.lane_slot, 0)], -1).astype(
            np.int32
        )


@nb.njit(**JIT)
def _bin_of(c, lo, scale, n_bins):
    b = int((c - lo) * scale)
    if b < 0:
        return 0
    if b >= n_bins:
        return n_bins - 1
    return b


@nb.njit(**JIT)
def _half_area(lo0, lo1, lo2, hi0, hi1, hi2):
    dx, dy, dz = hi0 - lo0, hi1 - lo1, hi2 - lo2
    if dx < 0.0 or dy < 0.0 or dz < 0.0:
        return 0.0
    return dx * dy + dy * dz + dz * dx


@nb.njit(cache=True, inline="always")
def _groups(n):
    """SIMD groups a leaf of n triangles takes: the SAH's unit of intersection cost, since one group test
    costs what one triangle test does (:func:`group_hit`)."""
    return (n + LANES - 1) // LANES


@nb.njit(cache=True)
def _build_tree(tri_lo, tri_hi, keys):
    """Binned SAH build. tri_lo, tri_hi : (F, 3) triangle boxes; keys : (F, SPLIT_KEYS) what triangles are
    binned by (:func:`split_keys`). Returns the node arrays, order, depth."""
    n_tris = tri_lo.shape[0]
    max_nodes = max(1, 2 * n_tris - 1)
    bounds = np.empty((max_nodes, 6))
    first = np.zeros(max_nodes, np.int32)
    count = np.zeros(max_nodes, np.int32)
    order = np.arange(n_tris).astype(np.int32)

    bin_lo = np.empty((N_BINS, 3))
    bin_hi = np.empty((N_BINS, 3))
    bin_n = np.empty(N_BINS, np.int64)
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
        parent_area = _half_area(lo[0], lo[1], lo[2], hi[0], hi[1], hi[2])

        best_cost = np.inf
        best_axis = -1
        best_split = 0
        n_bins = min(N_BINS, 4 + n // 4)  # small nodes need fewer candidate planes
        if n > 1:
            for axis in range(SPLIT_KEYS):
                extent = chi[axis] - clo[axis]
                if extent <= 0.0 or (axis == SIZE_KEY and extent < SIZE_SPLIT_MIN_LOG2):
                    continue
                scale = n_bins * (1.0 - 1e-9) / extent
                for b in range(n_bins):
                    bin_n[b] = 0
                    for k in range(3):
                        bin_lo[b, k] = np.inf
                        bin_hi[b, k] = -np.inf
                for i in range(start, end):
                    t = order[i]
                    b = _bin_of(keys[t, axis], clo[axis], scale, n_bins)
                    bin_n[b] += 1
                    for k in range(3):
                        bin_lo[b, k] = min(bin_lo[b, k], tri_lo[t, k])
                        bin_hi[b, k] = max(bin_hi[b, k], tri_hi[t, k])
                # sweep from the right: area and count of bins b .. n_bins-1
                r0, r1, r2 = np.inf, np.inf, np.inf
                s0, s1, s2 = -np.inf, -np.inf, -np.inf
                rn = 0
                for b in range(n_bins - 1, 0, -1):
                    r0, r1, r2 = min(r0, bin_lo[b, 0]), min(r1, bin_lo[b, 1]), min(r2, bin_lo[b, 2])
                    s0, s1, s2 = max(s0, bin_hi[b, 0]), max(s1, bin_hi[b, 1]), max(s2, bin_hi[b, 2])
                    rn += bin_n[b]
                    right_area[b] = _half_area(r0, r1, r2, s0, s1, s2)
                    right_n[b] = rn
                l0, l1, l2 = np.inf, np.inf, np.inf
                m0, m1, m2 = -np.inf, -np.inf, -np.inf
                ln = 0
                for b in range(n_bins - 1):  # split between bin b and b + 1
                    l0, l1, l2 = min(l0, bin_lo[b, 0]), min(l1, bin_lo[b, 1]), min(l2, bin_lo[b, 2])
                    m0, m1, m2 = max(m0, bin_hi[b, 0]), max(m1, bin_hi[b, 1]), max(m2, bin_hi[b, 2])
                    ln += bin_n[b]
                    if ln == 0 or right_n[b + 1] == 0:
                        continue
                    cost = _half_area(l0, l1, l2, m0, m1, m2) * _groups(ln) + right_area[b + 1] * _groups(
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


def build_bvh(positions: np.ndarray, faces: np.ndarray) -> BVH:
    """Build a BVH over a triangle mesh.

    positions : (V, 3) float, world space, metres
    faces : (F, 3) int vertex indices (F >= 1)
    """
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if faces.shape[0] == 0:
        positions = np.zeros((3, 3))
        faces = np.array([[0, 1, 2]])  # a degenerate triangle that nothing hits
    v0, v1, v2 = positions[faces[:, 0]], positions[faces[:, 1]], positions[faces[:, 2]]
    tri_lo = np.minimum(np.minimum(v0, v1), v2)
    tri_hi = np.maximum(np.maximum(v0, v1), v2)
    keys = split_keys((v0 + v1 + v2) / 3.0, tri_lo, tri_hi)
    bounds, first, count, order, depth = _build_tree(tri_lo, tri_hi, keys)
    # enlarge boxes by a relative epsilon so flat boxes and rounding never lose a hit
    pad = 1e-9 * (1.0 + np.abs(bounds).max(axis=1, keepdims=True))
    bounds[:, :3] -= pad
    bounds[:, 3:] += pad
    e1, e2 = v1 - v0, v2 - v0
    tri_verts = np.concatenate([v0, e1, e2, np.cross(e1, e2)], axis=1)[order]
    groups, lane_slot, group_first = pack_triangles(tri_verts, first, count)
    nodes, links = pack_nodes(bounds, np.where(count > 0, group_first, first), count)
    return BVH(bounds, first, count, order.astype(np.int32), int(depth), nodes, links, groups, lane_slot)


@nb.njit(cache=True)
def subset_bounds(first, count, slot_lo, slot_hi, slot_in):
    """The binary tree's boxes around only the triangles whose leaf-order slots have slot_in set
    ((N, 6), inverted (+inf, -inf) for a node with none), and each node's number of them (N,).
    first, count : the tree's node arrays; slot_lo, slot_hi : (F, 3) the triangles' boxes in leaf
    order. Children are numbered after their parents, so one backward sweep suffices."""
    n = count.shape[0]
    out = np.empty((n, 6))
    out[:, :3] = np.inf
    out[:, 3:] = -np.inf
    inside = np.zeros(n, np.int64)
    for i in range(n - 1, -1, -1):
        if count[i] > 0:
            for s in range(first[i], first[i] + count[i]):
                if slot_in[s]:
                    inside[i] += 1
                    for a in range(3):
                        out[i, a] = min(out[i, a], slot_lo[s, a])
                        out[i, 3 + a] = max(out[i, 3 + a], slot_hi[s, a])
        else:
            for c in range(first[i], first[i] + 2):
                inside[i] += inside[c]
                for a in range(3):
                    out[i, a] = min(out[i, a], out[c, a])
                    out[i, 3 + a] = max(out[i, 3 + a], out[c, 3 + a])
    return out, inside


def _aligned_empty(shape: tuple[int, ...], dtype) -> np.ndarray:
    """An uninitialised C-contiguous array whose data starts on a 64-byte (cache line) boundary."""
    dtype = np.dtype(dtype)
    n = int(np.prod(shape))
    raw = np.empty(n + 64 // dtype.itemsize, dtype)
    skip = (-raw.ctypes.data % 64) // dtype.itemsize
    return raw[skip : skip + n].reshape(shape)


def pack_triangles(tri_verts: np.ndarray, first: np.ndarray, count: np.ndarray):
    """The leaves' triangles in groups of LANES for the SIMD test (:func:`group_hit`).

    tri_verts : (F, TRIANGLE_COMPONENTS) leaf-order rows v0, e1 = v1 - v0, e2 = v2 - v0 (world, metres) and
    the unnormalised normal n = e1 x e2 (m^2); first, count : the binary tree's node arrays.
    Each leaf of n triangles gets ceil(n / LANES) consecutive groups; lane j of group g holds, as
    groups[g, k, j], component k of one of its triangles, in leaf order. Unused lanes hold a triangle
    with zero edges, which no ray hits (its determinant is 0).
    Returns (groups (G, TRIANGLE_COMPONENTS, LANES) float64 64-byte aligned, lane_slot (G LANES,)
    int32 leaf-order slot of each lane or -1, group_first (N,) int32 first group of each leaf node).
    """
    n_nodes = count.shape[0]
    leaves = np.flatnonzero(count > 0)
    leaves = leaves[np.argsort(first[leaves], kind="stable")]
    n_groups = -(-count[leaves].astype(np.int64) // LANES)
    starts = np.concatenate([[0], np.cumsum(n_groups)[:-1]]).astype(np.int64)
    group_first = np.zeros(n_nodes, np.int32)
    group_first[leaves] = starts
    total = int(n_groups.sum())
    lane_slot = np.full(total * LANES, -1, np.int32)
    lane = np.repeat(starts * LANES - first[leaves].astype(np.int64), count[leaves]) + np.arange(
        len(tri_verts)
    )
    lane_slot[lane] = np.arange(len(tri_verts), dtype=np.int32)
    by_lane = np.zeros((total * LANES, TRIANGLE_COMPONENTS))
    by_lane[lane] = tri_verts
    groups = _aligned_empty((total, TRIANGLE_COMPONENTS, LANES), np.float64)
    groups[...] = by_lane.reshape(total, LANES, TRIANGLE_COMPONENTS).transpose(0, 2, 1)
    return groups, lane_slot, group_first


def _outward_float32(bounds: np.ndarray) -> np.ndarray:
    """(N, 6) boxes (min xyz, max xyz) as float32, each side rounded outward (never smaller)."""
    out = bounds.astype(np.float32)
    lo, hi = out[:, :3], out[:, 3:]
    lo[...] = np.where(lo > bounds[:, :3], np.nextafter(lo, np.float32(-np.inf)), lo)
    hi[...] = np.where(hi < bounds[:, 3:], np.nextafter(hi, np.float32(np.inf)), hi)
    return out


@nb.njit(cache=True)
def _collapse(bounds, first, count):
    """Group the binary tree into rows of up to WIDTH children (the root's row first).

    A row starts from an interior node's two children; while it has fewer than WIDTH, the interior
    child with the largest box surface is replaced by its own two children. Rows are numbered as they
    are met (depth first). Returns child (R, WIDTH) binary node ids (-1: empty) and child_row
    (R, WIDTH): the row of each interior child (-1 for leaves and empty slots).
    """
    n = count.shape[0]
    child = np.full((n, WIDTH), -1, np.int64)
    child_row = np.full((n, WIDTH), -1, np.int64)
    row_node = np.empty(n, np.int64)
    pending = np.empty(n, np.int64)
    kids = np.empty(WIDTH, np.int64)
    row_node[0] = 0
    n_rows = 1
    pending[0] = 0
    sp = 1
    while sp > 0:
        sp -= 1
        r = pending[sp]
        b = row_node[r]
        kids[0], kids[1] = first[b], first[b] + 1
        k = 2
        while k < WIDTH:
            widest, widest_area = -1, -1.0
            for q in range(k):
                c = kids[q]
                if count[c] == 0:
                    area = _half_area(
                        bounds[c, 0], bounds[c, 1], bounds[c, 2], bounds[c, 3], bounds[c, 4], bounds[c, 5]
                    )
                    if area > widest_area:
                        widest, widest_area = q, area
            if widest < 0:
                break
            c = kids[widest]
            kids[widest], kids[k] = first[c], first[c] + 1
            k += 1
        for q in range(k):
            c = kids[q]
            child[r, q] = c
            if count[c] == 0:
                row_node[n_rows] = c
                child_row[r, q] = n_rows
                pending[sp] = n_rows
                sp += 1
                n_rows += 1
    return child[:n_rows].copy(), child_row[:n_rows].copy()


def row_children(bounds: np.ndarray, first: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows of the traversal layout of a built tree (the root's first): child (R, WIDTH) the binary
    node in each slot (-1: empty) and child_row (R, WIDTH) the row of each interior child (-1 for
    leaves and empty slots); see :func:`_collapse`."""
    if count[0] > 0:  # the root is a leaf: one row with the leaf in slot 0
        child = np.full((1, WIDTH), -1, np.int64)
        child[0, 0] = 0
        return child, np.full((1, WIDTH), -1, np.int64)
    return _collapse(bounds, first.astype(np.int64), count.astype(np.int64))


def pack_nodes(bounds: np.ndarray, first: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The traversal layout of a built tree: rows of WIDTH children, ROW_SLOTS four-byte slots each.

    bounds, count : the binary tree's node boxes and triangle counts; first : each interior node's first
    child, and each leaf's first triangle group (:func:`pack_triangles`).

    Row r (the root's is row 0) holds, for its children c = 0..WIDTH-1, the boxes as planes in
    structure-of-arrays order (float32, rounded outward): slot LO + WIDTH a + c is the min and
    HI + WIDTH a + c the max along axis a; then, read as int32, REF + c the child's link and COUNT + c
    its number of triangle groups. A link >= 0 is the row of an interior child; < 0 a leaf whose
    ``count`` groups start at group -link - 1. An empty slot has an inverted box (min +inf, max -inf)
    that no ray enters. Returns (nodes (M, ROW_SLOTS) float32, links (M, ROW_SLOTS) int32), two views of one
    64-byte-aligned buffer.
    """
    child, child_row = row_children(bounds, first, count)
    return pack_rows(child, child_row, bounds, first, -(-count // LANES))


def pack_rows(child, child_row, bounds, first, leaf_groups) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pack_nodes` for the rows ``child``, ``child_row`` of :func:`row_children`, with the boxes
    ``bounds`` (N, 6) and each leaf's number of groups ``leaf_groups`` (N,) (0 for interior nodes);
    the rows of one tree can so be packed with the boxes and groups of a subset of its triangles."""
    m = child.shape[0]
    nodes = _aligned_empty((m, ROW_SLOTS), np.float32)
    links = nodes.view(np.int32)
    boxes = _outward_float32(bounds)
    for c in range(WIDTH):
        node = child[:, c]
        present = node >= 0
        node = np.maximum(node, 0)
        for a in range(3):
            nodes[:, LO + WIDTH * a + c] = np.where(present, boxes[node, a], np.inf)
            nodes[:, HI + WIDTH * a + c] = np.where(present, boxes[node, 3 + a], -np.inf)
        leaf = present & (child_row[:, c] < 0)
        links[:, REF + c] = np.where(leaf, -first[node].astype(np.int64) - 1, child_row[:, c])
        links[:, COUNT + c] = np.where(leaf, leaf_groups[node], 0)
    return nodes, links


@nb.njit(**JIT, inline="always")
def safe_inverse(d):
    """1/d with |d| clamped to at least DIR_EPS (keeps slab tests free of inf * 0)."""
    if abs(d) < DIR_EPS:
        d = DIR_EPS if d >= 0.0 else -DIR_EPS
    return 1.0 / d


@nb.njit(**JIT, inline="always")
def near_planes(ix, iy, iz):
    """Slot bases of the planes a ray with inverse direction i meets first in a child box: per axis the
    min planes where i >= 0, else the max planes. The far planes' bases are FAR_X - near[0] and so on."""
    return (
        LO if ix >= 0.0 else HI,
        LO + WIDTH if iy >= 0.0 else HI + WIDTH,
        LO + 2 * WIDTH if iz >= 0.0 else HI + 2 * WIDTH,
    )


@nb.njit(**JIT, inline="always")
def row_entries(nodes, row, near, oi, i, t_max):
    """Entry distances (float64 WIDTH-tuple, +inf: missed before t_max) of the ray into the child boxes
    of traversal row ``row``, all four in one SIMD sequence (:func:`shadelab.trace.simd.box_entries`):
    the values :func:`child_entry` gives child by child (which says BIG for a miss).

    nodes : (M, ROW_SLOTS) float32 traversal rows; near : from :func:`near_planes`; oi : (ox ix, oy iy,
    oz iz); i : the ray's inverse direction (world, 1/metres); t_max : metres.
    """
    start = row * ROW_SLOTS
    return box_entries(
        nodes,
        start + near[0],
        start + near[1],
        start + near[2],
        start + FAR_X - near[0],
        start + FAR_Y - near[1],
        start + FAR_Z - near[2],
        oi[0],
        oi[1],
        oi[2],
        i[0],
        i[1],
        i[2],
        t_max,
    )


@nb.njit(**JIT, inline="always")
def child_entry(nodes, row, c, near, oi, i, t_max):
    """Entry distance of the ray into the box of child c of ``row``, BIG when it misses the box before
    t_max: the scalar reference of :func:`row_entries`, which traversal calls.
    near : from :func:`near_planes`; oi : (ox ix, oy iy, oz iz); i : the inverse direction. A plane p
    is met at p i - o i (one fused multiply-add; the boxes are padded against its rounding)."""
    nx, ny, nz = near[0] + c, near[1] + c, near[2] + c
    fx, fy, fz = FAR_X - near[0] + c, FAR_Y - near[1] + c, FAR_Z - near[2] + c
    t_near = max(
        max(nodes[row, nx] * i[0] - oi[0], nodes[row, ny] * i[1] - oi[1]),
        max(nodes[row, nz] * i[2] - oi[2], 0.0),
    )
    t_far = min(
        min(nodes[row, fx] * i[0] - oi[0], nodes[row, fy] * i[1] - oi[1]),
        min(nodes[row, fz] * i[2] - oi[2], t_max),
    )
    if t_near <= t_far:
        return t_near
    return BIG


@nb.njit(**JIT, inline="always")
def scaled_hit(t, u, v, det, t_max):
    """(t, u, v) of a hit from numerators scaled by det >= 0, or (BIG, 0, 0) outside the triangle or
    0 < t < t_max: one combined test (bitwise &: no unpredictable early exits), then one division."""
    inside = (u >= 0.0) & (v >= 0.0) & (u + v <= det) & (det > 0.0) & (t > 0.0) & (t < t_max * det)
    if not inside:
        return BIG, 0.0, 0.0
    inv = 1.0 / det
    return t * inv, u * inv, v * inv


@nb.njit(**JIT, inline="always")
def triangle_test(v0x, v0y, v0z, e1x, e1y, e1z, e2x, e2y, e2z, nx, ny, nz, ox, oy, oz, dx, dy, dz, t_max):
    """Test of the ray o + t d against the triangle v0, v0 + e1, v0 + e2 (unnormalised normal
    n = e1 x e2) for 0 < t < t_max (world, metres). Returns (t, u, v); t = BIG on a miss.

    Cramer's rule on o + t d = v0 + u e1 + v e2, with c = v0 - o and r = d x c: det = d.n,
    t = c.n / det, u = -e2.r / det, v = e1.r / det (Moller-Trumbore's solution, with the normal
    stored: one cross product per test instead of two). Both sides of the triangle are hit; u, v are
    the barycentric weights of v1 and v2. The tests run on numerators scaled by |det|, so only an
    accepted hit pays for the division. The SIMD :func:`shadelab.trace.simd.nearest_triangle_hit` does
    this arithmetic on four triangles at once; :func:`moller_trumbore` is the textbook form.
    """
    cx, cy, cz = v0x - ox, v0y - oy, v0z - oz
    rx = dy * cz - dz * cy
    ry = dz * cx - dx * cz
    rz = dx * cy - dy * cx
    det = dx * nx + dy * ny + dz * nz
    sign = 1.0 if det > 0.0 else -1.0
    det *= sign
    u = (e2x * rx + e2y * ry + e2z * rz) * -sign
    v = (e1x * rx + e1y * ry + e1z * rz) * sign
    t = (cx * nx + cy * ny + cz * nz) * sign
    return scaled_hit(t, u, v, det, t_max)


@nb.njit(**JIT, inline="always")
def moller_trumbore(v0x, v0y, v0z, e1x, e1y, e1z, e2x, e2y, e2z, ox, oy, oz, dx, dy, dz, t_max):
    """The Moller-Trumbore test as published (no stored normal): :func:`triangle_test`'s reference, and
    the brute-force intersector's test. Same arguments (less n) and result."""
    px = dy * e2z - dz * e2y
    py = dz * e2x - dx * e2z
    pz = dx * e2y - dy * e2x
    det = e1x * px + e1y * py + e1z * pz
    sign = 1.0 if det > 0.0 else -1.0
    det *= sign
    tx, ty, tz = ox - v0x, oy - v0y, oz - v0z
    u = (tx * px + ty * py + tz * pz) * sign
    qx = ty * e1z - tz * e1y
    qy = tz * e1x - tx * e1z
    qz = tx * e1y - ty * e1x
    v = (dx * qx + dy * qy + dz * qz) * sign
    t = (e2x * qx + e2y * qy + e2z * qz) * sign
    return scaled_hit(t, u, v, det, t_max)


@nb.njit(**JIT, inline="always")
def ray_triangle(tri, s, ox, oy, oz, dx, dy, dz, t_max):
    """:func:`moller_trumbore` against row s of a (F, 9) table of v0, e1, e2 rows. Returns (t, u, v)."""
    return moller_trumbore(
        tri[s, 0], tri[s, 1], tri[s, 2], tri[s, 3], tri[s, 4], tri[s, 5], tri[s, 6], tri[s, 7], tri[s, 8],
        ox, oy, oz, dx, dy, dz, t_max,
    )  # fmt: skip


@nb.njit(**JIT, inline="always")
def group_hit(groups, g, ox, oy, oz, dx, dy, dz, t_max):
    """The nearest hit among the LANES triangles of group g (:func:`pack_triangles`), one SIMD sequence.

    Returns (t, lane, u, v): t = +inf when no lane has a hit with 0 < t < t_max (metres); the first
    lane on a tie. :func:`group_hit_reference` is its scalar reference.
    """
    return nearest_triangle_hit(groups, g * GROUP_SLOTS, ox, oy, oz, dx, dy, dz, t_max)


@nb.njit(**JIT, inline="always")
def group_blocks(groups, g, ox, oy, oz, dx, dy, dz, t_max):
    """True when a triangle of group g is hit for 0 < t < t_max: :func:`group_hit`'s test alone."""
    return any_triangle_hit(groups, g * GROUP_SLOTS, ox, oy, oz, dx, dy, dz, t_max)


@nb.njit(**JIT, inline="always")
def group_hit_reference(groups, g, ox, oy, oz, dx, dy, dz, t_max):
    """:func:`group_hit` one lane at a time with :func:`triangle_test` (every lane against t_max)."""
    best_t, best_lane, best_u, best_v = np.inf, 0, 0.0, 0.0
    c = groups[g]
    for j in range(LANES):
        t, u, v = triangle_test(
            c[0, j], c[1, j], c[2, j], c[3, j], c[4, j], c[5, j], c[6, j], c[7, j], c[8, j],
            c[9, j], c[10, j], c[11, j], ox, oy, oz, dx, dy, dz, t_max,
        )  # fmt: skip
        if t < BIG and t < best_t:
            best_t, best_lane, best_u, best_v = t, j, u, v
    return best_t, best_lane, best_u, best_v


@nb.njit(**JIT, inline="always")
def _closest_child(links, groups, stack, row, c, entry, ox, oy, oz, dx, dy, dz, hit, near_row, near_t, sp):
    """Child c of ``row`` in :func:`closest_hit`, entered at ``entry``: a leaf's triangles are tested
    now (which may shorten the hit), the nearest interior child is kept in (near_row, near_t) and the
    others are pushed. hit : (t, lane, u, v) so far. Returns (hit, near_row, near_t, sp)."""
    best_t = hit[0]
    if entry > best_t:  # missed (+inf), or entered beyond a hit found in this row's leaves
        return hit, near_row, near_t, sp
    ref = links[row, REF + c]
    if ref < 0:
        best_t, best_lane, best_u, best_v = hit
        g0 = -ref - 1
        for g in range(g0, g0 + links[row, COUNT + c]):
            t, lane, u, v = group_hit(groups, g, ox, oy, oz, dx, dy, dz, best_t)
            if t < best_t:
                best_t, best_lane, best_u, best_v = t, g * LANES + lane, u, v
        return (best_t, best_lane, best_u, best_v), near_row, near_t, sp
    if entry < near_t:
        ref, entry, near_row, near_t = near_row, near_t, ref, entry
    if ref >= 0:
        stack[sp] = ref
        stack[sp + 1] = entry
        sp += 2
    return hit, near_row, near_t, sp


@nb.njit(**JIT, inline="always")
def closest_hit(nodes, links, groups, stack, ox, oy, oz, dx, dy, dz, t_max):
    """Nearest intersection of the ray o + t d, 0 < t < t_max (world, metres; d need not be unit).

    nodes, links : the traversal layout (:func:`pack_nodes`); groups : the leaves' triangle groups
        (:func:`pack_triangles`).
    stack : (S,) float64 scratch of at least BVH.stack_size entries (one per thread): pairs of
        (row, entry distance); a row number is exact in float64 up to 2^53 rows.
    Returns (lane, t, u, v): the lane index g LANES + j of the triangle hit (-1 on a miss; see
    BVH.lane_slot) and the barycentric weights of its v1 and v2.
    """
    return closest_hit_from(nodes, links, groups, 0, stack, ox, oy, oz, dx, dy, dz, t_max)


@nb.njit(**UNCOUNTED_JIT)
def closest_hit_from(nodes, links, groups, root, stack, ox, oy, oz, dx, dy, dz, t_max):
    """:func:`closest_hit` from traversal row ``root`` (see :func:`any_hit_from`)."""
    i = (safe_inverse(dx), safe_inverse(dy), safe_inverse(dz))
    oi = (ox * i[0], oy * i[1], oz * i[2])
    near = near_planes(i[0], i[1], i[2])
    best_t = t_max
    best_slot = -1
    best_u = 0.0
    best_v = 0.0
    row = root
    sp = 0
    while True:
        near_row, near_t = -1, BIG  # the nearest interior child, visited next; the others are pushed
        entries = row_entries(nodes, row, near, oi, i, best_t)
        # the four children one after the other, written out: a loop indexes the tuple through a jump table
        hit = (best_t, best_slot, best_u, best_v)
        hit, near_row, near_t, sp = _closest_child(
            links, groups, stack, row, 0, entries[0], ox, oy, oz, dx, dy, dz, hit, near_row, near_t, sp
        )
        hit, near_row, near_t, sp = _closest_child(
            links, groups, stack, row, 1, entries[1], ox, oy, oz, dx, dy, dz, hit, near_row, near_t, sp
        )
        hit, near_row, near_t, sp = _closest_child(
            links, groups, stack, row, 2, entries[2], ox, oy, oz, dx, dy, dz, hit, near_row, near_t, sp
        )
        hit, near_row, near_t, sp = _closest_child(
            links, groups, stack, row, 3, entries[3], ox, oy, oz, dx, dy, dz, hit, near_row, near_t, sp
        )
        best_t, best_slot, best_u, best_v = hit
        if near_row >= 0 and near_t <= best_t:
            row = near_row
            continue
        # pop the next row the ray enters before the current closest hit
        found = False
        while sp > 0:
            sp -= 2
            if stack[sp + 1] <= best_t:
                row = int(stack[sp])
                found = True
                break
        if not found:
            break
    return best_slot, best_t, best_u, best_v


@nb.njit(**JIT, inline="always")
def _any_child(links, groups, stack, row, c, entry, ox, oy, oz, dx, dy, dz, t_max, blocked, sp):
    """Child c of ``row`` in :func:`any_hit`, unless an earlier child already ``blocked`` the ray: a
    leaf's triangles are tested, an interior child entered before t_max is pushed. Returns (blocked, sp)."""
    if blocked or entry > t_max:
        return blocked, sp
    ref = links[row, REF + c]
    if ref < 0:
        g0 = -ref - 1
        for g in range(g0, g0 + links[row, COUNT + c]):
            if group_blocks(groups, g, ox, oy, oz, dx, dy, dz, t_max):
                return True, sp
        return False, sp
    stack[sp] = ref
    return False, sp + 1


@nb.njit(**JIT, inline="always")
def any_hit(nodes, links, groups, stack, ox, oy, oz, dx, dy, dz, t_max):
    """True when anything blocks the ray o + t d for 0 < t < t_max (a shadow query)."""
    return any_hit_from(nodes, links, groups, 0, stack, ox, oy, oz, dx, dy, dz, t_max)


@nb.njit(**UNCOUNTED_JIT)
def any_hit_from(nodes, links, groups, root, stack, ox, oy, oz, dx, dy, dz, t_max):
    """:func:`any_hit` from traversal row ``root`` (the root of a tree whose rows follow another's in
    the same arrays: :func:`shadelab.trace.occluders.shadow_rows`)."""
    i = (safe_inverse(dx), safe_inverse(dy), safe_inverse(dz))
    oi = (ox * i[0], oy * i[1], oz * i[2])
    near = near_planes(i[0], i[1], i[2])
    row = root
    sp = 0
    while True:
        entries = row_entries(nodes, row, near, oi, i, t_max)
        # written out, child by child, as in closest_hit (a loop indexes the tuple through a jump table)
        blocked, sp = _any_child(
            links, groups, stack, row, 0, entries[0], ox, oy, oz, dx, dy, dz, t_max, False, sp
        )
        blocked, sp = _any_child(
            links, groups, stack, row, 1, entries[1], ox, oy, oz, dx, dy, dz, t_max, blocked, sp
        )
        blocked, sp = _any_child(
            links, groups, stack, row, 2, entries[2], ox, oy, oz, dx, dy, dz, t_max, blocked, sp
        )
        blocked, sp = _any_child(
            links, groups, stack, row, 3, entries[3], ox, oy, oz, dx, dy, dz, t_max, blocked, sp
        )
        if blocked:
            return True
        if sp == 0:
            return False
        sp -= 1
        row = int(stack[sp])


@nb.njit(**PARALLEL_JIT)
def _closest_batch(nodes, links, groups, lane_face, stack_size, o, d, t_max, out_t, out_f, out_uv):
    for i in nb.prange(o.shape[0]):
        stack = np.empty(stack_size)
        ox, oy, oz, dx, dy, dz = o[i, 0], o[i, 1], o[i, 2], d[i, 0], d[i, 1], d[i, 2]
        lane, t, u, v = closest_hit(nodes, links, groups, stack, ox, oy, oz, dx, dy, dz, t_max[i])
        if lane >= 0:
            out_t[i] = t
            out_f[i] = lane_face[lane]
            out_uv[i, 0] = u
            out_uv[i, 1] = v
        else:
            out_t[i] = np.inf
            out_f[i] = -1
            out_uv[i, 0] = 0.0
            out_uv[i, 1] = 0.0


@nb.njit(**PARALLEL_JIT)
def _occluded_batch(nodes, links, groups, stack_size, o, d, t_max, out):
    for i in nb.prange(o.shape[0]):
        stack = np.empty(stack_size)
        ox, oy, oz, dx, dy, dz = o[i, 0], o[i, 1], o[i, 2], d[i, 0], d[i, 1], d[i, 2]
        out[i] = any_hit(nodes, links, groups, stack, ox, oy, oz, dx, dy, dz, t_max[i])


def _rays(origins, directions, t_max):
    o = np.ascontiguousarray(np.asarray(origins, dtype=np.float64).reshape(-1, 3))
    d = np.ascontiguousarray(np.asarray(directions, dtype=np.float64).reshape(-1, 3))
    tm = np.broadcast_to(np.asarray(np.inf if t_max is None else t_max, dtype=np.float64), o.shape[:1])
    return o, d, np.ascontiguousarray(np.minimum(tm, BIG))


def intersect(bvh: BVH, origins, directions, t_max=None):
    """Closest hits of a batch of rays from Python.

    origins, directions : (N, 3) world space (directions need not be unit; t is in units of |d|)
    t_max : scalar or (N,) upper bound on t, default inf
    Returns t (N,) float64 (inf on a miss), face (N,) int32 (-1 on a miss), uv (N, 2) barycentrics
    of vertices 1 and 2 of the face.
    """
    o, d, tm = _rays(origins, directions, t_max)
    n = o.shape[0]
    t, f, uv = np.empty(n), np.empty(n, np.int32), np.empty((n, 2))
    _closest_batch(*bvh.arrays(), bvh.lane_face, bvh.stack_size, o, d, tm, t, f, uv)
    return t, f, uv


def occluded(bvh: BVH, origins, directions, t_max=None) -> np.ndarray:
    """(N,) bool: does any triangle cross the ray for 0 < t < t_max (shadow rays)."""
    o, d, tm = _rays(origins, directions, t_max)
    out = np.empty(o.shape[0], np.bool_)
    _occluded_batch(*bvh.arrays(), bvh.stack_size, o, d, tm, out)
    return out


def bvh_stats(bvh: BVH) -> dict:
    """Node count, leaf count, depth and mean triangles per leaf (for docs and benchmarks)."""
    leaves = bvh.node_count > 0
    return {
        "nodes": int(bvh.node_count.size),
        "leaves": int(leaves.sum()),
        "depth": bvh.depth,
        "tris_per_leaf": float(bvh.node_count[leaves].mean()),
    }
