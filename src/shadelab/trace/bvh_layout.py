"""The BVH's layouts for traversal: 4-wide rows of child boxes and groups of triangles.

Traversal reads a second layout of the binary tree, made for it (:func:`pack_nodes`): a 4-wide tree.
Each binary interior node whose children are not already grouped into a row becomes one 128-byte
row (two cache lines) of up to four children: its two children, with the interior child of largest
surface replaced by its two children until four are there. A row holds the four child boxes plane by
plane (float32, rounded outward) and their links, so a visit tests four boxes from adjacent slots, a
leaf child is intersected from its parent's row without a visit of its own, and a ray makes about half
as many visits as in the binary tree. A leaf's triangles lie in groups of LANES
(:func:`triangle_groups`, component by component, padded with triangles nothing hits), and one SIMD
sequence tests a group.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .bvh_build import half_area
from .simd import LANES, TRIANGLE_COMPONENTS

WIDTH = LANES  # children per traversal row: the boxes one SIMD box test takes
LO, HI, REF, COUNT = 0, 3 * WIDTH, 6 * WIDTH, 7 * WIDTH  # slot bases in a row (see pack_nodes)
ROW_SLOTS = 8 * WIDTH
GROUP_SLOTS = TRIANGLE_COMPONENTS * LANES  # float64 slots of a leaf group of LANES triangles (288 bytes)
FAR_X, FAR_Y, FAR_Z = LO + HI, LO + HI + 2 * WIDTH, LO + HI + 4 * WIDTH  # far plane base = FAR_a - near base


@nb.njit(cache=True)
def subset_bounds(first, count, positions, faces, slot_face, slot_in):
    """The binary tree's boxes around only the triangles whose leaf-order slots have slot_in set
    ((N, 6), inverted (+inf, -inf) for a node with none), and each node's number of them (N,).
    first, count : the tree's node arrays; positions (V, 3), faces (F, 3) the mesh it was built over;
    slot_face (F,) the face of each leaf-order slot (a triangle's box: its corners' minimum and
    maximum). Children are numbered after their parents, so one backward sweep suffices."""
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
                    f = slot_face[s]
                    for k in range(3):
                        for a in range(3):
                            x = positions[faces[f, k], a]
                            out[i, a] = min(out[i, a], x)
                            out[i, 3 + a] = max(out[i, 3 + a], x)
        else:
            for c in range(first[i], first[i] + 2):
                inside[i] += inside[c]
                for a in range(3):
                    out[i, a] = min(out[i, a], out[c, a])
                    out[i, 3 + a] = max(out[i, 3 + a], out[c, 3 + a])
    return out, inside


def subset_bounds_reference(first, count, positions, faces, slot_face, slot_in):
    """:func:`subset_bounds` in NumPy, node by node (the reference)."""
    n = len(count)
    out = np.empty((n, 6))
    out[:, :3], out[:, 3:] = np.inf, -np.inf
    inside = np.zeros(n, np.int64)
    for i in range(n):
        pending, slots = [i], []
        while pending:
            j = pending.pop()
            if count[j] > 0:
                slots.extend(range(first[j], first[j] + count[j]))
            else:
                pending += [first[j], first[j] + 1]
        chosen = [s for s in slots if slot_in[s]]
        inside[i] = len(chosen)
        if chosen:
            corners = positions[faces[slot_face[chosen]]].reshape(-1, 3)
            out[i, :3], out[i, 3:] = corners.min(axis=0), corners.max(axis=0)
    return out, inside


def _aligned_empty(shape: tuple[int, ...], dtype) -> np.ndarray:
    """An uninitialised C-contiguous array whose data starts on a 64-byte (cache line) boundary."""
    dtype = np.dtype(dtype)
    n = int(np.prod(shape))
    raw = np.empty(n + 64 // dtype.itemsize, dtype)
    skip = (-raw.ctypes.data % 64) // dtype.itemsize
    return raw[skip : skip + n].reshape(shape)


def leaf_lanes(first: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the leaves' triangles go in the groups of :func:`triangle_groups`, from the binary tree's
    node arrays first, count: each leaf of n triangles gets ceil(n / LANES) consecutive groups, its
    triangles in leaf order. Returns (lane_slot (G LANES,) int32 the leaf-order slot of each lane or
    -1, group_first (N,) int32 the first group of each leaf node)."""
    n_nodes = count.shape[0]
    leaves = np.flatnonzero(count > 0)
    leaves = leaves[np.argsort(first[leaves], kind="stable")]
    n_groups = -(-count[leaves].astype(np.int64) // LANES)
    starts = np.concatenate([[0], np.cumsum(n_groups)[:-1]]).astype(np.int64)
    group_first = np.zeros(n_nodes, np.int32)
    group_first[leaves] = starts
    total = int(n_groups.sum())
    lane_slot = np.full(total * LANES, -1, np.int32)
    n_slots = int(count[leaves].sum())
    lane = np.repeat(starts * LANES - first[leaves].astype(np.int64), count[leaves]) + np.arange(n_slots)
    lane_slot[lane] = np.arange(n_slots, dtype=np.int32)
    return lane_slot, group_first


def triangle_groups(positions: np.ndarray, faces: np.ndarray, order: np.ndarray, lane_slot: np.ndarray):
    """The leaves' triangles in groups of LANES for the SIMD test
    (:func:`shadelab.trace.bvh_traversal.group_hit`).

    positions (V, 3) float64 world, metres; faces (F, 3) int32 or int64; order (F,) the face of each
    leaf-order slot; lane_slot : the lanes of :func:`leaf_lanes`. Lane j of group g holds, as
    groups[g, k, j], component k of the rows v0, e1 = v1 - v0 and e2 = v2 - v0 of the triangle in its
    slot (the test computes the normal e1 x e2 from them). Unused lanes hold a triangle with zero
    edges, which no ray hits (its determinant is 0).
    Returns groups (G, TRIANGLE_COMPONENTS, LANES) float64, 64-byte aligned.
    """
    groups = _aligned_empty((len(lane_slot) // LANES, TRIANGLE_COMPONENTS, LANES), np.float64)
    _fill_groups(positions, faces, order, lane_slot, groups)
    return groups


@nb.njit(cache=True, parallel=True)
def _fill_groups(positions, faces, order, lane_slot, groups):
    """groups[g, :, j]: v0, e1, e2 of the face in the leaf slot of lane g LANES + j, zeros for a padding
    lane (the arithmetic of NumPy's subtraction)."""
    for lane in nb.prange(lane_slot.shape[0]):
        _fill_lane(positions, faces, order, lane_slot, groups, lane)


@nb.njit(cache=True)
def _fill_lane(positions, faces, order, lane_slot, groups, lane):
    g, j = lane // LANES, lane % LANES
    slot = lane_slot[lane]
    if slot < 0:
        for k in range(TRIANGLE_COMPONENTS):
            groups[g, k, j] = 0.0
        return
    f = order[slot]
    p0, p1, p2 = positions[faces[f, 0]], positions[faces[f, 1]], positions[faces[f, 2]]
    ax, ay, az = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    bx, by, bz = p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]
    row = (
        p0[0],
        p0[1],
        p0[2],
        ax,
        ay,
        az,
        bx,
        by,
        bz,
    )
    for k in range(TRIANGLE_COMPONENTS):
        groups[g, k, j] = row[k]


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
    (R, WIDTH): the row of each interior child (-1 for leaves and empty slots), as views of arrays with
    room for the most rows a tree of N nodes can have (one per interior node: N // 2).
    """
    n = count.shape[0]
    most_rows = n // 2 + 1
    child = np.full((most_rows, WIDTH), -1, np.int32)
    child_row = np.full((most_rows, WIDTH), -1, np.int32)
    row_node = np.empty(most_rows, np.int64)
    pending = np.empty(most_rows, np.int64)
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
                    area = half_area(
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
    return child[:n_rows], child_row[:n_rows]


def row_children(bounds: np.ndarray, first: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows of the traversal layout of a built tree (the root's first): child (R, WIDTH) int32 the
    binary node in each slot (-1: empty) and child_row (R, WIDTH) int32 the row of each interior child
    (-1 for leaves and empty slots); see :func:`_collapse`."""
    if count[0] > 0:  # the root is a leaf: one row with the leaf in slot 0
        child = np.full((1, WIDTH), -1, np.int32)
        child[0, 0] = 0
        return child, np.full((1, WIDTH), -1, np.int32)
    return _collapse(bounds, np.ascontiguousarray(first, np.int32), np.ascontiguousarray(count, np.int32))


def pack_nodes(bounds: np.ndarray, first: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The traversal layout of a built tree: rows of WIDTH children, ROW_SLOTS four-byte slots each.

    bounds, count : the binary tree's node boxes and triangle counts; first : each interior node's first
    child, and each leaf's first triangle group (:func:`leaf_lanes`).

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
    the rows of one tree can so be packed with the boxes and groups of a subset of its triangles.
    One pass over the rows; :func:`pack_rows_reference` is the reference (the same bytes)."""
    nodes = _aligned_empty((child.shape[0], ROW_SLOTS), np.float32)
    links = nodes.view(np.int32)
    _fill_rows(
        np.ascontiguousarray(child, np.int32),
        np.ascontiguousarray(child_row, np.int32),
        np.ascontiguousarray(bounds, np.float64),
        np.ascontiguousarray(first, np.int32),  # the tree's own arrays, no copies
        np.ascontiguousarray(leaf_groups, np.int32),
        nodes,
        links,
    )
    return nodes, links


@nb.njit(cache=True)
def _outward(x, toward):
    """x (float64) as the float32 nearest to it, moved one step toward ``toward`` (float32 +-inf)
    where that rounding went the other way: never inside x."""
    f = np.float32(x)
    if (f > x and toward < 0) or (f < x and toward > 0):
        f = np.nextafter(f, toward)
    return f


@nb.njit(cache=True)
def _fill_rows(child, child_row, bounds, first, leaf_groups, nodes, links):
    down, up = np.float32(-np.inf), np.float32(np.inf)
    for r in range(child.shape[0]):
        for c in range(WIDTH):
            node = child[r, c]
            if node < 0:
                for a in range(3):
                    nodes[r, LO + WIDTH * a + c] = np.inf
                    nodes[r, HI + WIDTH * a + c] = -np.inf
                links[r, REF + c] = child_row[r, c]
                links[r, COUNT + c] = 0
                continue
            for a in range(3):
                nodes[r, LO + WIDTH * a + c] = _outward(bounds[node, a], down)
                nodes[r, HI + WIDTH * a + c] = _outward(bounds[node, 3 + a], up)
            if child_row[r, c] < 0:
                links[r, REF + c] = -first[node] - 1
                links[r, COUNT + c] = leaf_groups[node]
            else:
                links[r, REF + c] = child_row[r, c]
                links[r, COUNT + c] = 0


def pack_rows_reference(child, child_row, bounds, first, leaf_groups) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pack_rows` in NumPy, slot by slot across all rows (the reference)."""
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
