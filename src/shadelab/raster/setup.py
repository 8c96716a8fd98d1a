"""Triangle setup in two fused passes: the per-vertex steps (camera transform and projection, frustum
outcodes, viewport) in one loop over the vertices, and the per-face steps (frustum classification, then
for the faces wholly inside: back-face / degenerate / empty culling and sample bounds) in one loop over
the faces, so that each vertex and face is read once per frame.

The steps themselves are explained, one per module, in :mod:`.transform`, :mod:`.clipping`,
:mod:`.viewport` and :mod:`.culling`; :func:`shadelab.raster.pipeline.screen_stage_stepwise` runs them
one by one and is the reference this module is tested against.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..brdf.jit import JIT, PARALLEL_JIT
from .clipping import CULLED, INSIDE, NEEDS_CLIP, _outcode
from .corners import sample_bounds, signed_area2
from .viewport import to_screen

CHUNKS = 64


@nb.njit(**PARALLEL_JIT)
def project_vertices(positions, world_to_clip, planes, width, height, clip, codes, screen):
    """positions (V, 3) world metres -> clip (V, 4) clip coordinates, codes (V,) int64 outcodes (see
    :func:`.clipping._outcode` with the (5, 4) planes), screen (V, 4) x, y (samples), z_ndc, 1/w
    (NaN behind the eye); width, height : the sample grid."""
    for v in nb.prange(positions.shape[0]):
        x, y, z = positions[v, 0], positions[v, 1], positions[v, 2]
        for r in range(4):
            clip[v, r] = (
                world_to_clip[r, 0] * x
                + world_to_clip[r, 1] * y
                + world_to_clip[r, 2] * z
                + world_to_clip[r, 3]
            )
        codes[v] = _outcode(clip, v, planes)
        w = clip[v, 3]
        if w > 0.0:
            xs, ys, zs, iw = to_screen(clip[v, 0], clip[v, 1], clip[v, 2], w, width, height)
            screen[v, 0], screen[v, 1], screen[v, 2], screen[v, 3] = xs, ys, zs, iw
        else:
            for r in range(4):
                screen[v, r] = np.nan


@nb.njit(inline="always", **JIT)
def _cull_one(x0, y0, x1, y1, x2, y2, width, height, cull_backfaces, alive, bounds, t):
    area2 = signed_area2(x0, y0, x1, y1, x2, y2)
    jmin, jmax, imin, imax = sample_bounds(x0, y0, x1, y1, x2, y2, width, height)
    alive[t] = not (area2 == 0.0 or (cull_backfaces and area2 > 0.0) or jmin > jmax or imin > imax)
    bounds[t, 0], bounds[t, 1], bounds[t, 2], bounds[t, 3] = jmin, jmax, imin, imax


@nb.njit(**PARALLEL_JIT)
def setup_faces(faces, codes, screen, width, height, cull_backfaces, face_state, alive, bounds):
    """Classify faces (F, 3) by their corners' outcodes into face_state (F,) int8 (CULLED, INSIDE,
    NEEDS_CLIP) and cull the INSIDE ones: alive[:F] bool, bounds[:F] (jmin, jmax, imin, imax) int32
    (empty for faces not INSIDE). Returns the number of NEEDS_CLIP faces."""
    n_faces = faces.shape[0]
    to_clip = np.zeros(CHUNKS, dtype=np.int64)
    for c in nb.prange(CHUNKS):
        count = 0
        for f in range(c * n_faces // CHUNKS, (c + 1) * n_faces // CHUNKS):
            v0, v1, v2 = faces[f, 0], faces[f, 1], faces[f, 2]
            c0, c1, c2 = codes[v0], codes[v1], codes[v2]
            state = INSIDE
            if (c0 & c1 & c2) & 63:
                state = CULLED
            elif (c0 | c1 | c2) & 64:
                state = NEEDS_CLIP
                count += 1
            face_state[f] = state
            if state == INSIDE:
                _cull_one(
                    screen[v0, 0], screen[v0, 1], screen[v1, 0], screen[v1, 1], screen[v2, 0], screen[v2, 1],
                    width, height, cull_backfaces, alive, bounds, f,
                )  # fmt: skip
            else:
                alive[f] = False
                bounds[f, 0], bounds[f, 1], bounds[f, 2], bounds[f, 3] = 0, -1, 0, -1
        to_clip[c] = count
    return to_clip.sum()


@nb.njit(**JIT)
def cull_clipped(n_faces, clipped_screen, width, height, cull_backfaces, alive, bounds):
    """Cull the clipped triangles (C, 3, 4): entries n_faces..n_faces+C-1 of alive and bounds."""
    for c in range(clipped_screen.shape[0]):
        s = clipped_screen[c]
        _cull_one(
            s[0, 0], s[0, 1], s[1, 0], s[1, 1], s[2, 0], s[2, 1],
            width, height, cull_backfaces, alive, bounds, n_faces + c,
        )  # fmt: skip
