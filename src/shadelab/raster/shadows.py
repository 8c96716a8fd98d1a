"""Shadow rays for the local model: is anything between a surface point and a light?

All shadow queries go through :func:`occluded` on an :class:`Occluder` (a small bounding-volume
hierarchy over the merged triangles), so another acceleration structure can replace it in one place.

The hierarchy is built the simple way: triangles sorted by the Morton code of their centroids, ranges
split in the middle, boxes computed bottom-up; leaves hold at most LEAF_SIZE triangles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ..brdf.jit import JIT

LEAF_SIZE = 4
STACK_SIZE = 64  # nodes a traversal can have pending: the median-split tree is log2(F / LEAF_SIZE) deep


@dataclass(frozen=True)
class Occluder:
    """A BVH over world-space triangles (metres).

    bounds : (N, 6) float64 node boxes (min xyz, max xyz)
    links : (N, 4) int64 (left child, right child, first triangle, triangle count); count > 0: leaf
    triangles : (F, 9) float64 corner coordinates p0, p1, p2 of each triangle, in leaf order
    """

    bounds: np.ndarray
    links: np.ndarray
    triangles: np.ndarray


def empty_occluder() -> Occluder:
    """An occluder that blocks nothing (used when shadows are off)."""
    return Occluder(np.zeros((1, 6)), np.array([[0, 0, 0, 0]], dtype=np.int64), np.zeros((0, 9)))


def _morton_order(centroids: np.ndarray) -> np.ndarray:
    lo, hi = centroids.min(axis=0), centroids.max(axis=0)
    q = ((centroids - lo) / np.maximum(hi - lo, 1e-30) * 1023.0).astype(np.uint64)
    code = np.zeros(len(centroids), dtype=np.uint64)
    for bit in range(10):
        for axis in range(3):
            code |= ((q[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
    return np.argsort(code, kind="stable")


@nb.njit(**JIT)
def _build(triangles, bounds, links):
    n_nodes = 1
    stack = np.empty((128, 2), dtype=np.int64)
    stack[0, 0], stack[0, 1] = 0, 0  # node, unused
    ranges = np.empty((links.shape[0], 2), dtype=np.int64)
    ranges[0, 0], ranges[0, 1] = 0, triangles.shape[0]
    top = 1
    while top > 0:
        top -= 1
        node = stack[top, 0]
        s, e = ranges[node, 0], ranges[node, 1]
        if e - s <= LEAF_SIZE:
            links[node, 0], links[node, 1], links[node, 2], links[node, 3] = -1, -1, s, e - s
            continue
        mid = (s + e) // 2
        left, right = n_nodes, n_nodes + 1
        n_nodes += 2
        ranges[left, 0], ranges[left, 1] = s, mid
        ranges[right, 0], ranges[right, 1] = mid, e
        links[node, 0], links[node, 1], links[node, 2], links[node, 3] = left, right, s, 0
        stack[top, 0] = right
        stack[top + 1, 0] = left
        top += 2
    for node in range(n_nodes - 1, -1, -1):  # children have larger indices than their parent
        if links[node, 3] > 0:
            for a in range(3):
                lo, hi = np.inf, -np.inf
                for t in range(links[node, 2], links[node, 2] + links[node, 3]):
                    for k in range(3):
                        lo = min(lo, triangles[t, 3 * k + a])
                        hi = max(hi, triangles[t, 3 * k + a])
                bounds[node, a], bounds[node, 3 + a] = lo, hi
        else:
            left, right = links[node, 0], links[node, 1]
            for a in range(3):
                bounds[node, a] = min(bounds[left, a], bounds[right, a])
                bounds[node, 3 + a] = max(bounds[left, 3 + a], bounds[right, 3 + a])
    return n_nodes


def build_occluder(positions: np.ndarray, faces: np.ndarray) -> Occluder:
    """BVH over the triangles ``positions[faces]``: positions (V, 3) metres, faces (F, 3)."""
    if len(faces) == 0:
        return empty_occluder()
    corners = positions[faces]  # (F, 3, 3)
    order = _morton_order(corners.mean(axis=1))
    triangles = np.ascontiguousarray(corners[order].reshape(-1, 9))
    cap = 2 * len(faces)
    bounds, links = np.zeros((cap, 6)), np.zeros((cap, 4), dtype=np.int64)
    n = _build(triangles, bounds, links)
    return Occluder(bounds[:n].copy(), links[:n].copy(), triangles)


@nb.njit(**JIT)
def _hits_box(bounds, node, ox, oy, oz, ix, iy, iz, tmax):
    t0, t1 = 0.0, tmax
    for a, o, inv in ((0, ox, ix), (1, oy, iy), (2, oz, iz)):
        ta = (bounds[node, a] - o) * inv
        tb = (bounds[node, 3 + a] - o) * inv
        if ta > tb:
            ta, tb = tb, ta
        t0, t1 = max(t0, ta), min(t1, tb)
    return t0 <= t1


@nb.njit(**JIT)
def _hits_triangle(tri, ox, oy, oz, dx, dy, dz, tmax):
    """Moller-Trumbore: does the ray hit the triangle at 0 < t < tmax?"""
    e1x, e1y, e1z = tri[3] - tri[0], tri[4] - tri[1], tri[5] - tri[2]
    e2x, e2y, e2z = tri[6] - tri[0], tri[7] - tri[1], tri[8] - tri[2]
    px, py, pz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x
    det = e1x * px + e1y * py + e1z * pz
    if det == 0.0:
        return False
    inv = 1.0 / det
    sx, sy, sz = ox - tri[0], oy - tri[1], oz - tri[2]
    u = (sx * px + sy * py + sz * pz) * inv
    if u < 0.0 or u > 1.0:
        return False
    qx, qy, qz = sy * e1z - sz * e1y, sz * e1x - sx * e1z, sx * e1y - sy * e1x
    v = (dx * qx + dy * qy + dz * qz) * inv
    if v < 0.0 or u + v > 1.0:
        return False
    t = (e2x * qx + e2y * qy + e2z * qz) * inv
    return 0.0 < t < tmax


@nb.njit(**JIT)
def occluded(bounds, links, triangles, stack, ox, oy, oz, dx, dy, dz, tmax):
    """True when a triangle blocks the ray o + t d, 0 < t < tmax (world space, d unit, metres).

    stack : (STACK_SIZE,) int64 work space for the traversal (the caller's, so that a loop of shadow
    rays allocates nothing)."""
    if triangles.shape[0] == 0:
        return False
    ix = 1.0 / (dx if dx != 0.0 else 1e-30)
    iy = 1.0 / (dy if dy != 0.0 else 1e-30)
    iz = 1.0 / (dz if dz != 0.0 else 1e-30)
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        if not _hits_box(bounds, node, ox, oy, oz, ix, iy, iz, tmax):
            continue
        count = links[node, 3]
        if count > 0:
            first = links[node, 2]
            for t in range(first, first + count):
                if _hits_triangle(triangles[t], ox, oy, oz, dx, dy, dz, tmax):
                    return True
        else:
            stack[top] = links[node, 0]
            stack[top + 1] = links[node, 1]
            top += 2
    return False
