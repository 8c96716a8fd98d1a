"""Triangle setup culling on the screen: back faces (optional), degenerate triangles and triangles that
cover no sample centre are dropped before binning."""

from __future__ import annotations

import numba as nb
import numpy as np

from ..brdf.jit import PARALLEL_JIT
from .buffers import frame_buffer
from .clipping import INSIDE
from .corners import corner, sample_bounds, signed_area2


@nb.njit(**PARALLEL_JIT)
def _cull(faces, face_state, screen, clipped_screen, width, height, cull_backfaces, alive, bounds):
    n_faces = faces.shape[0]
    for t in nb.prange(alive.shape[0]):
        if t < n_faces and face_state[t] != INSIDE:
            alive[t] = False
            bounds[t, 0], bounds[t, 1], bounds[t, 2], bounds[t, 3] = 0, -1, 0, -1
            continue
        x0, y0, _, _ = corner(t, 0, n_faces, faces, screen, clipped_screen)
        x1, y1, _, _ = corner(t, 1, n_faces, faces, screen, clipped_screen)
        x2, y2, _, _ = corner(t, 2, n_faces, faces, screen, clipped_screen)
        area2 = signed_area2(x0, y0, x1, y1, x2, y2)
        jmin, jmax, imin, imax = sample_bounds(x0, y0, x1, y1, x2, y2, width, height)
        alive[t] = not (area2 == 0.0 or (cull_backfaces and area2 > 0.0) or jmin > jmax or imin > imax)
        bounds[t, 0], bounds[t, 1], bounds[t, 2], bounds[t, 3] = jmin, jmax, imin, imax


def cull_stage(faces, face_state, screen, clipped_screen, width: int, height: int, cull_backfaces: bool):
    """Which triangles (faces, then clipped triangles) go on to rasterization, and where.

    Returns alive (F + C,) bool and bounds (F + C, 4) int32: the inclusive sample ranges
    (jmin, jmax, imin, imax) of each alive triangle's bounding box, clamped to the grid.
    """
    n = faces.shape[0] + clipped_screen.shape[0]
    alive = frame_buffer("alive", (n,), np.bool_)
    bounds = frame_buffer("bounds", (n, 4), np.int32)
    _cull(faces, face_state, screen, clipped_screen, width, height, bool(cull_backfaces), alive, bounds)
    return alive, bounds
