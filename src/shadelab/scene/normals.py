"""Face normals, degenerate faces and smooth vertex normals.

A mesh without normals gets the angle-weighted average of the face normals around each vertex (Thürmer
& Wüthrich 1998): each face contributes its unit normal times the angle of its corner at the vertex,
so the result does not depend on how the surface is triangulated. Files often duplicate a vertex along
a texture or modelling seam; averaging only over the faces that share the very same vertex index would
leave a visible crease there. So the positions are welded first (vertices at the same place are
treated as one) and the faces around the welded vertex are averaged, except faces that meet the
vertex's own faces at more than ``crease_degrees``: vertices duplicated on purpose along a hard edge
(the faces of a box) keep their flat normals. The vertex arrays themselves are not changed, so UV seams
stay.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True, inline="always")
def corner_edges(positions, a, b, c):
    """The edges from vertex a to vertices b and c of positions (V, 3), as six numbers
    (b - a, then c - a), in the caller's arithmetic (inlined)."""
    return (
        positions[b, 0] - positions[a, 0],
        positions[b, 1] - positions[a, 1],
        positions[b, 2] - positions[a, 2],
        positions[c, 0] - positions[a, 0],
        positions[c, 1] - positions[a, 1],
        positions[c, 2] - positions[a, 2],
    )


@nb.njit(cache=True)
def _face_geometry(positions, faces):
    normals = np.empty((faces.shape[0], 3))
    areas = np.empty(faces.shape[0])
    for f in range(faces.shape[0]):
        ax, ay, az, bx, by, bz = corner_edges(positions, faces[f, 0], faces[f, 1], faces[f, 2])
        cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
        double_area = math.sqrt(cx * cx + cy * cy + cz * cz)
        d = double_area if double_area > 0 else 1.0
        normals[f, 0], normals[f, 1], normals[f, 2] = cx / d, cy / d, cz / d
        areas[f] = 0.5 * double_area
    return normals, areas


def face_geometry(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit geometric normals (F, 3) (counter-clockwise = front; zero for degenerate faces) and areas
    (F,) in m^2 of triangles ``faces`` (F, 3) int over ``positions`` (V, 3), in one pass; the same
    numbers as :func:`face_geometry_reference`."""
    return _face_geometry(np.ascontiguousarray(positions, np.float64), np.ascontiguousarray(faces, np.int64))


def face_geometry_reference(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`face_geometry` in NumPy (the reference)."""
    p0, p1, p2 = (positions[faces[:, k]] for k in range(3))
    cross = np.cross(p1 - p0, p2 - p0)
    double_area = np.linalg.norm(cross, axis=1)
    normals = cross / np.where(double_area > 0, double_area, 1.0)[:, None]
    return normals, 0.5 * double_area


def bounding_box(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo (3,), hi (3,)): the smallest and largest coordinates of positions (V >= 1, 3) (what
    ``min(axis=0)`` and ``max(axis=0)`` give, column by column: several times faster on (V, 3))."""
    lo = np.array([positions[:, k].min() for k in range(positions.shape[1])])
    hi = np.array([positions[:, k].max() for k in range(positions.shape[1])])
    return lo, hi


def mesh_size(positions: np.ndarray) -> float:
    """The longest edge of the bounding box of positions (V, 3), in their units; 0 for none."""
    if len(positions) == 0:
        return 0.0
    lo, hi = bounding_box(positions)
    return float((hi - lo).max())


def degenerate_faces(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) bool: faces with a repeated vertex index or (relative to the mesh size) zero area."""
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
    _, area = face_geometry(positions, faces)
    extent = mesh_size(positions)
    return repeated | (area <= 1e-14 * max(extent, 1e-300) ** 2)


def weld_ids(positions: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
    """(V,) int64: the same id for vertices closer than ``tolerance`` x the mesh size (on a grid)."""
    if len(positions) == 0:
        return np.zeros(0, np.int64)
    extent = max(mesh_size(positions), 1e-300)
    keys = np.round((positions - bounding_box(positions)[0]) / (tolerance * extent)).astype(np.int64)
    _, ids = np.unique(keys, axis=0, return_inverse=True)
    return ids.reshape(-1).astype(np.int64)


def corner_angles(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) interior angle (radians) of each triangle at each of its corners."""
    angles = np.empty(faces.shape, dtype=np.float64)
    for k in range(3):
        p = positions[faces[:, k]]
        a = positions[faces[:, (k + 1) % 3]] - p
        b = positions[faces[:, (k + 2) % 3]] - p
        la = np.linalg.norm(a, axis=1)
        lb = np.linalg.norm(b, axis=1)
        cos = np.einsum("ij,ij->i", a, b) / np.maximum(la * lb, 1e-300)
        angles[:, k] = np.arccos(np.clip(cos, -1.0, 1.0))
    return angles


def _normalize_rows(v: np.ndarray, fallback=(0.0, 0.0, 1.0)) -> np.ndarray:
    length = np.linalg.norm(v, axis=1, keepdims=True)
    out = v / np.where(length > 0, length, 1.0)
    out[length[:, 0] == 0] = fallback
    return out


def smooth_vertex_normals(
    positions: np.ndarray, faces: np.ndarray, crease_degrees: float = 60.0
) -> np.ndarray:
    """(V, 3) unit angle-weighted vertex normals over welded positions (see the module docstring).

    positions : (V, 3) float64; faces : (F, 3) int64 without degenerate faces. A vertex no face uses
    gets +z.
    """
    n_vertices = len(positions)
    face_normals, _ = face_geometry(positions, faces)
    weights = corner_angles(positions, faces)  # (F, 3)
    corner_vertex = faces.reshape(-1)
    corner_normal = np.repeat(face_normals, 3, axis=0) * weights.reshape(-1, 1)

    own = np.zeros((n_vertices, 3))
    np.add.at(own, corner_vertex, corner_normal)
    own_unit = _normalize_rows(own)

    ids = weld_ids(positions)
    group_size = np.bincount(ids, minlength=ids.max() + 1 if n_vertices else 0)
    shared = group_size[ids] > 1
    if not shared.any():
        return own_unit

    # pairs (corner c, vertex v) with v at the same welded place as c's vertex, v != c's vertex
    order = np.argsort(ids, kind="stable")
    start = np.concatenate([[0], np.cumsum(group_size)])
    corner_group = ids[corner_vertex]
    corner_mask = group_size[corner_group] > 1
    corners = np.nonzero(corner_mask)[0]
    counts = group_size[corner_group[corners]]
    pair_corner = np.repeat(corners, counts)
    offset_in_group = np.arange(len(pair_corner)) - np.repeat(np.cumsum(counts) - counts, counts)
    pair_vertex = order[start[corner_group[pair_corner]] + offset_in_group]
    other = pair_vertex != corner_vertex[pair_corner]
    pair_corner, pair_vertex = pair_corner[other], pair_vertex[other]
    face_of_corner = pair_corner // 3
    cos_crease = np.cos(np.radians(crease_degrees))
    smooth = np.einsum("ij,ij->i", face_normals[face_of_corner], own_unit[pair_vertex]) >= cos_crease
    total = own.copy()
    np.add.at(total, pair_vertex[smooth], corner_normal[pair_corner[smooth]])
    return _normalize_rows(total)
