"""A bounding volume hierarchy over triangles, as the tracers and the rasterizer's shadow rays use it.

The build (:mod:`.bvh_build`) makes a binary tree flattened into arrays. Node ``i`` has the box
``node_bounds[i]`` (min xyz, max xyz). An interior node (``node_count[i] == 0``) has its two children at
``node_first[i]`` and ``node_first[i] + 1``; a leaf holds the triangles
``node_first[i] .. node_first[i] + node_count[i] - 1`` in leaf order, and ``tri_face`` maps a leaf-order
slot back to the mesh's face index. Traversal reads the 4-wide rows and triangle groups of
:mod:`.bvh_layout`, with the queries of :mod:`.bvh_traversal`. This module holds the :class:`BVH`,
its build from a mesh (:func:`build_bvh`: :func:`build_binary_tree`, then :func:`packed_bvh`,
which can leave room after the triangle groups for a caller's) and the batch queries from Python
(:func:`intersect`, :func:`occluded`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numba as nb
import numpy as np

from ..brdf.jit import PARALLEL_JIT
from .bvh_build import build_tree, build_tree_parallel, triangle_records
from .bvh_layout import WIDTH, leaf_lanes, pack_nodes, subset_bounds, triangle_groups
from .bvh_traversal import BIG, any_hit, closest_hit

PARALLEL_MIN_FACES = 1 << 17  # a smaller mesh is built on one thread (build_tree)
TASKS_PER_THREAD = 8  # subtrees per thread in the parallel build, for an even share


@dataclass(frozen=True)
class BVH:
    """A built hierarchy over F triangles with N nodes.

    node_bounds : (N, 6) float64, world-space box (min x, y, z, max x, y, z), metres; None in a
        scene's preparation, which lets it go once the traversal rows are packed (:func:`tree_bounds`
        gives it again)
    node_first : (N,) int32, first child (interior) or first triangle slot (leaf)
    node_count : (N,) int32, 0 for interior nodes, number of triangles for leaves
    tri_face : (F,) int32, the face index of each leaf-order slot
    depth : depth of the deepest leaf (the root is depth 0); it sizes the traversal stack (stack_size)
    nodes, links : (M, ROW_SLOTS) float32 and int32 views of one 64-byte-aligned buffer, the M rows of
        the 4-wide traversal layout (see :func:`pack_nodes`)
    groups : (G, TRIANGLE_COMPONENTS, LANES) float64, 64-byte aligned: the leaves' triangles in groups
        of LANES, component by component (see :func:`triangle_groups`); traversal returns a hit as the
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


class BinaryTree(NamedTuple):
    """The binary tree :func:`build_tree` makes over F triangles, N nodes (see :class:`BVH` for the
    fields), boxes padded; ``order`` (F,) the face of each leaf-order slot."""

    node_bounds: np.ndarray
    node_first: np.ndarray
    node_count: np.ndarray
    order: np.ndarray
    depth: int


def _mesh_arrays(positions: np.ndarray, faces: np.ndarray, int32_faces: bool = False):
    """positions (V, 3) as float64 and faces (F, 3) as int64, or int32 where they are int32 and
    ``int32_faces`` (the preparation's), both C-contiguous (copies only where they are not)."""
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    keep = int32_faces and faces.dtype == np.int32
    faces = np.ascontiguousarray(faces, dtype=np.int32 if keep else np.int64)
    if faces.shape[0] == 0:
        positions = np.zeros((3, 3))
        faces = np.array([[0, 1, 2]])  # a degenerate triangle that nothing hits
    return positions, faces


def build_binary_tree(positions: np.ndarray, faces: np.ndarray) -> BinaryTree:
    """The binary tree of :func:`build_bvh` (its first step), before the traversal layouts."""
    positions, faces = _mesh_arrays(positions, faces)
    threads = nb.get_num_threads()
    if len(faces) >= PARALLEL_MIN_FACES and threads > 1:  # the same tree (build_tree_parallel)
        grain = max(len(faces) // (TASKS_PER_THREAD * threads), 1024)
        # the records passed without a name of their own, so that the build lets them go before numbering
        bounds, first, count, order, depth = build_tree_parallel(
            triangle_records(positions, faces), grain, threads
        )
    else:
        bounds, first, count, order, depth = build_tree(triangle_records(positions, faces))
    return BinaryTree(padded(bounds), first, count, order, int(depth))


def packed_bvh(
    positions: np.ndarray,
    faces: np.ndarray,
    tree: BinaryTree,
    slot_face: np.ndarray | None = None,
    keep_bounds: bool = True,
) -> BVH:
    """The BVH of ``tree`` (built by :func:`build_binary_tree`), with its traversal layouts, over the
    triangles ``positions``, ``faces``: slot_face (F,) int32 the face in ``faces`` of each leaf-order
    slot, default ``tree.order`` (the faces the tree was built over; the same triangles renumbered in
    leaf order give the identity). ``BVH.tri_face`` is ``tree.order`` either way. Without
    ``keep_bounds`` the BVH's node_bounds is None (:func:`tree_bounds` gives it again), and where the
    caller keeps no reference to ``tree`` the boxes are let go once the rows are packed, before the
    triangle groups are made."""
    positions, faces = _mesh_arrays(positions, faces, int32_faces=True)
    first, count, order, depth = (
        tree.node_first,
        tree.node_count,
        np.asarray(tree.order, np.int32),
        tree.depth,
    )
    slot_face = order if slot_face is None else slot_face
    lane_slot, group_first = leaf_lanes(first, count)
    nodes, links = pack_nodes(tree.node_bounds, np.where(count > 0, group_first, first), count)
    bounds = tree.node_bounds if keep_bounds else None
    del tree
    groups = triangle_groups(positions, faces, slot_face, lane_slot)
    return BVH(bounds, first, count, order, depth, nodes, links, groups, lane_slot)


def tree_bounds(bvh: BVH, positions: np.ndarray, faces: np.ndarray, slot_face: np.ndarray) -> np.ndarray:
    """(N, 6) float64 the boxes of the binary tree of ``bvh`` over the triangles ``positions``,
    ``faces`` (F, 3), slot_face (F,) the face of each leaf-order slot: each node's box around its
    triangles' corners, padded as the build pads it, so bit for bit the build's ``node_bounds``."""
    slot_in = np.ones(len(slot_face), dtype=bool)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    bounds = subset_bounds(bvh.node_first, bvh.node_count, positions, faces, slot_face, slot_in)[0]
    return padded(bounds)


def box_pad(bounds: np.ndarray) -> np.ndarray:
    """(N, 1) the relative epsilon by which the build enlarges each of the node boxes (N, 6), none
    empty, so that flat boxes and rounding never lose a hit."""
    return 1e-9 * (1.0 + np.abs(bounds).max(axis=1, keepdims=True))


def padded(bounds: np.ndarray, pad: np.ndarray | None = None) -> np.ndarray:
    """The boxes (N, 6) enlarged in place by ``pad`` ((N, 1), default :func:`box_pad` of them)."""
    pad = box_pad(bounds) if pad is None else pad
    bounds[:, :3] -= pad
    bounds[:, 3:] += pad
    return bounds


def build_bvh(positions: np.ndarray, faces: np.ndarray) -> BVH:
    """Build a BVH over a triangle mesh.

    positions : (V, 3) float, world space, metres
    faces : (F, 3) int vertex indices (F >= 1)
    """
    return packed_bvh(positions, faces, build_binary_tree(positions, faces))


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
