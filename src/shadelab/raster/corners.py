"""Where a triangle's screen corners come from: an original face or a triangle made by clipping.

Triangle ids 0..F-1 are the merged faces (corners = their vertices' screen positions, weights = the
identity); ids F..F+C-1 are clipped triangles (own corners, weights w.r.t. the original face's corners).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..brdf.jit import JIT


@nb.njit(**JIT)
def corner(t, k, n_faces, faces, screen, clipped_screen):
    """(x, y, z_ndc, 1/w) of corner k of triangle t, screen coordinates."""
    if t < n_faces:
        v = faces[t, k]
        return screen[v, 0], screen[v, 1], screen[v, 2], screen[v, 3]
    c = t - n_faces
    return clipped_screen[c, k, 0], clipped_screen[c, k, 1], clipped_screen[c, k, 2], clipped_screen[c, k, 3]


@nb.njit(**JIT)
def sample_bounds(x0, y0, x1, y1, x2, y2, width, height):
    """Inclusive sample index range (jmin, jmax, imin, imax) whose centres (j + 0.5, i + 0.5) lie in the
    triangle's bounding box, clamped to the grid (empty when jmin > jmax or imin > imax)."""
    jmin = max(int(np.ceil(min(x0, x1, x2) - 0.5)), 0)
    jmax = min(int(np.floor(max(x0, x1, x2) - 0.5)), width - 1)
    imin = max(int(np.ceil(min(y0, y1, y2) - 0.5)), 0)
    imax = min(int(np.floor(max(y0, y1, y2) - 0.5)), height - 1)
    return jmin, jmax, imin, imax


@nb.njit(**JIT)
def signed_area2(x0, y0, x1, y1, x2, y2):
    """Twice the signed screen area; negative for a triangle counter-clockwise in the world seen from the
    front (the screen's y axis points down)."""
    return (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
