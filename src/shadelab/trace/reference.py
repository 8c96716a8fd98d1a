"""Reference intersectors: brute force (every ray against every triangle) and Embree.

Both exist to check :mod:`shadelab.trace.bvh`. The brute-force loop is the definition of "closest
hit" for tiny scenes; Embree (through the ``embreex`` binding, single precision) is the independent
industrial reference and a batched backend for closest-hit queries from Python.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..brdf.jit import PARALLEL_JIT
from .bvh_traversal import BIG, ray_triangle


@nb.njit(**PARALLEL_JIT)
def _brute_force(tri, o, d, out_t, out_f, out_uv):
    for i in nb.prange(o.shape[0]):
        best_t, best_f, best_u, best_v = BIG, -1, 0.0, 0.0
        for s in range(tri.shape[0]):
            t, u, v = ray_triangle(tri, s, o[i, 0], o[i, 1], o[i, 2], d[i, 0], d[i, 1], d[i, 2], best_t)
            if t < best_t:
                best_t, best_f, best_u, best_v = t, s, u, v
        out_t[i] = best_t if best_f >= 0 else np.inf
        out_f[i] = best_f
        out_uv[i, 0] = best_u
        out_uv[i, 1] = best_v


def triangle_table(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 9) float64 rows v0, v1 - v0, v2 - v0 of each face (world, metres)."""
    p = np.asarray(positions, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    v0, v1, v2 = p[f[:, 0]], p[f[:, 1]], p[f[:, 2]]
    return np.ascontiguousarray(np.concatenate([v0, v1 - v0, v2 - v0], axis=1))


def brute_force_intersect(positions, faces, origins, directions):
    """Closest hits by testing every triangle (O(rays x triangles): tiny scenes only).

    positions : (V, 3), faces : (F, 3), origins, directions : (N, 3), world space.
    Returns t (N,) (inf on a miss), face (N,) int32 (-1 on a miss), uv (N, 2) barycentrics.
    """
    o = np.ascontiguousarray(np.asarray(origins, dtype=np.float64).reshape(-1, 3))
    d = np.ascontiguousarray(np.asarray(directions, dtype=np.float64).reshape(-1, 3))
    n = o.shape[0]
    t, f, uv = np.empty(n), np.empty(n, np.int32), np.empty((n, 2))
    _brute_force(triangle_table(positions, faces), o, d, t, f, uv)
    return t, f, uv


def embree_intersect(positions, faces, origins, directions):
    """Closest hits computed by Embree (single precision).

    positions : (V, 3), faces : (F, 3), origins, directions : (N, 3), world space.
    Returns t (N,) float64 (inf on a miss; in units of |direction|), face (N,) int32 (-1 on a
    miss), uv (N, 2) barycentrics of vertices 1 and 2, and Ng (N, 3) Embree's unnormalised
    geometric normal.
    """
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    scene = rtcs.EmbreeScene()
    TriangleMesh(
        scene, np.ascontiguousarray(positions, dtype=np.float32), np.ascontiguousarray(faces, dtype=np.int32)
    )
    o = np.ascontiguousarray(np.asarray(origins).reshape(-1, 3), dtype=np.float32)
    d = np.ascontiguousarray(np.asarray(directions).reshape(-1, 3), dtype=np.float32)
    res = scene.run(o, d, output=1)
    face = res["primID"].astype(np.int32)
    t = np.where(face >= 0, res["tfar"].astype(np.float64), np.inf)
    uv = np.stack([res["u"], res["v"]], axis=1).astype(np.float64)
    return t, face, uv, res["Ng"].astype(np.float64)
