"""Clipping and frustum culling in homogeneous clip space.

A triangle wholly outside one plane of the view frustum is culled. A triangle that crosses the near
plane (z + w = 0) is clipped (Sutherland-Hodgman) into a polygon and fanned back into triangles (one or
two for the near plane alone), never dropped. Triangles reaching far outside the screen are also clipped
against a guard band, which keeps the snapped screen coordinates small enough for exact edge functions.
Clipping works before the division by w, where straight lines stay straight and interpolation is linear.

Each new corner is a blend of the original corners; its weights (3 barycentrics of the original face)
let the later stages interpolate the original vertex attributes unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ..brdf.jit import JIT, PARALLEL_JIT
from .buffers import frame_buffer

CULLED = 0
INSIDE = 1
NEEDS_CLIP = 2

GUARD_BAND = 8192.0  # samples beyond each screen edge that stay unclipped
MAX_POLYGON = 9  # a triangle clipped by 5 planes has at most 3 + 5 corners


@dataclass(frozen=True)
class ClippedTriangles:
    """The result of the clipping stage.

    face_state : (F,) int8 CULLED, INSIDE (rasterize the face as it is) or NEEDS_CLIP (replaced by
        the triangles below)
    clip : (C, 3, 4) float64 clip coordinates of the corners of the triangles made by clipping
    weights : (C, 3, 3) float64 barycentric weights of each corner w.r.t. the original face's corners
    face : (C,) int64 the original face of each clipped triangle
    """

    face_state: np.ndarray
    clip: np.ndarray
    weights: np.ndarray
    face: np.ndarray


def guard_planes(width: int, height: int) -> np.ndarray:
    """(5, 4) clip planes (a, b, c, d): a point is inside when a x + b y + c z + d w >= 0.

    Row 0 is the near plane; rows 1-4 the guard band, GUARD_BAND samples outside the screen.
    """
    gx = 1.0 + 2.0 * GUARD_BAND / width
    gy = 1.0 + 2.0 * GUARD_BAND / height
    return np.array(
        [
            [0.0, 0.0, 1.0, 1.0],
            [-1.0, 0.0, 0.0, gx],
            [1.0, 0.0, 0.0, gx],
            [0.0, -1.0, 0.0, gy],
            [0.0, 1.0, 0.0, gy],
        ]
    )


@nb.njit(**JIT)
def _outcode(clip, v, planes):
    """Bits 0-5: outside x<-w, x>w, y<-w, y>w, z<-w, z>w; bit 6: outside a near/guard clip plane."""
    x, y, z, w = clip[v, 0], clip[v, 1], clip[v, 2], clip[v, 3]
    code = 0
    if x < -w:
        code |= 1
    if x > w:
        code |= 2
    if y < -w:
        code |= 4
    if y > w:
        code |= 8
    if z < -w:
        code |= 16
    if z > w:
        code |= 32
    for p in range(planes.shape[0]):
        if planes[p, 0] * x + planes[p, 1] * y + planes[p, 2] * z + planes[p, 3] * w < 0.0:
            code |= 64
    return code


@nb.njit(**PARALLEL_JIT)
def vertex_outcodes(clip, planes, codes):
    """codes[v] = the outcode of vertex v (see _outcode); clip (V, 4)."""
    for v in nb.prange(clip.shape[0]):
        codes[v] = _outcode(clip, v, planes)


@nb.njit(**PARALLEL_JIT)
def classify_faces(codes, faces, face_state):
    """face_state[f] = CULLED / INSIDE / NEEDS_CLIP from the corners' outcodes; faces (F, 3)."""
    for f in nb.prange(faces.shape[0]):
        c0, c1, c2 = codes[faces[f, 0]], codes[faces[f, 1]], codes[faces[f, 2]]
        if (c0 & c1 & c2) & 63:
            face_state[f] = CULLED
        elif (c0 | c1 | c2) & 64:
            face_state[f] = NEEDS_CLIP
        else:
            face_state[f] = INSIDE


@nb.njit(**JIT)
def clip_polygon(poly, count, planes, scratch):
    """Sutherland-Hodgman: clip the polygon poly[:count] (rows: x, y, z, w, w0, w1, w2) by each plane.

    poly, scratch : (MAX_POLYGON, 7) work arrays; returns the new corner count (result in poly).
    """
    for p in range(planes.shape[0]):
        a, b, c, d = planes[p, 0], planes[p, 1], planes[p, 2], planes[p, 3]
        out = 0
        for i in range(count):
            j = (i + 1) % count
            di = a * poly[i, 0] + b * poly[i, 1] + c * poly[i, 2] + d * poly[i, 3]
            dj = a * poly[j, 0] + b * poly[j, 1] + c * poly[j, 2] + d * poly[j, 3]
            if di >= 0.0:
                scratch[out, :] = poly[i, :]
                out += 1
            if (di >= 0.0) != (dj >= 0.0):
                t = di / (di - dj)
                for k in range(7):
                    scratch[out, k] = poly[i, k] + t * (poly[j, k] - poly[i, k])
                out += 1
        count = out
        poly[:count, :] = scratch[:count, :]
        if count < 3:
            return 0
    return count


@nb.njit(**JIT)
def _clip_faces(clip, faces, todo, planes, out_clip, out_weights, out_face):
    poly = np.zeros((MAX_POLYGON, 7))
    scratch = np.zeros((MAX_POLYGON, 7))
    n = 0
    for f in todo:
        for k in range(3):
            poly[k, :4] = clip[faces[f, k], :]
            poly[k, 4:] = 0.0
            poly[k, 4 + k] = 1.0
        count = clip_polygon(poly, 3, planes, scratch)
        for t in range(1, count - 1):
            for k, corner in enumerate((0, t, t + 1)):
                out_clip[n, k, :] = poly[corner, :4]
                out_weights[n, k, :] = poly[corner, 4:]
            out_face[n] = f
            n += 1
    return n


def clip_stage(clip: np.ndarray, faces: np.ndarray, width: int, height: int) -> ClippedTriangles:
    """Cull faces outside the frustum and clip those crossing the near plane (or the guard band).

    clip : (V, 4) clip coordinates; faces : (F, 3) vertex indices; width, height : sample grid size.
    """
    planes = guard_planes(width, height)
    codes = frame_buffer("outcodes", (clip.shape[0],), np.int64)
    vertex_outcodes(clip, planes, codes)
    face_state = frame_buffer("face_state", (faces.shape[0],), np.int8)
    classify_faces(codes, faces, face_state)
    todo = np.flatnonzero(face_state == NEEDS_CLIP)
    return ClippedTriangles(face_state, *clip_listed_faces(clip, faces, todo, planes))


def clip_listed_faces(clip: np.ndarray, faces: np.ndarray, todo: np.ndarray, planes: np.ndarray):
    """Clip the faces ``todo`` (K,) by ``planes`` (see :func:`guard_planes`) and fan them into triangles.

    Returns clip (C, 3, 4), weights (C, 3, 3) and face (C,) as in :class:`ClippedTriangles`.
    """
    cap = len(todo) * (MAX_POLYGON - 2)
    out_clip, out_weights = np.empty((cap, 3, 4)), np.empty((cap, 3, 3))
    out_face = np.empty(cap, dtype=np.int64)
    n = _clip_faces(clip, faces, todo, planes, out_clip, out_weights, out_face) if len(todo) else 0
    return out_clip[:n], out_weights[:n], out_face[:n]
