"""Viewport transform: clip space -> screen (sample-grid) coordinates.

After the perspective division (x/w, y/w, z/w: normalised device coordinates in [-1, 1]) the NDC square
is stretched over the sample grid, x to the right and y *down* (row 0 at the top), and x, y are snapped
to 1/SUBPIXEL of a sample, as GPUs do: every edge function the rasterizer evaluates is then an exact
floating-point number, so the fill rule decides shared edges consistently.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..brdf.jit import JIT, PARALLEL_JIT
from .buffers import frame_buffer

SUBPIXEL = 256.0


@nb.njit(**JIT)
def to_screen(x, y, z, w, width, height):
    """Clip coordinates -> (x_s, y_s, z_ndc, 1/w): samples, y down, snapped; z_ndc in [-1, 1]."""
    inv_w = 1.0 / w
    xs = (0.5 + 0.5 * x * inv_w) * width
    ys = (0.5 - 0.5 * y * inv_w) * height
    xs = np.floor(xs * SUBPIXEL + 0.5) / SUBPIXEL
    ys = np.floor(ys * SUBPIXEL + 0.5) / SUBPIXEL
    return xs, ys, z * inv_w, inv_w


@nb.njit(**PARALLEL_JIT)
def _vertices_to_screen(clip, width, height, screen):
    for v in nb.prange(clip.shape[0]):
        w = clip[v, 3]
        if w > 0.0:
            xs, ys, zs, iw = to_screen(clip[v, 0], clip[v, 1], clip[v, 2], w, width, height)
            screen[v, 0], screen[v, 1], screen[v, 2], screen[v, 3] = xs, ys, zs, iw
        else:  # behind the eye: only ever used through clipped triangles
            screen[v, :] = np.nan


@nb.njit(**JIT)
def _corners_to_screen(clip, width, height, screen):
    for t in range(clip.shape[0]):
        for k in range(3):
            xs, ys, zs, iw = to_screen(
                clip[t, k, 0], clip[t, k, 1], clip[t, k, 2], clip[t, k, 3], width, height
            )
            screen[t, k, 0], screen[t, k, 1], screen[t, k, 2], screen[t, k, 3] = xs, ys, zs, iw


def viewport_stage(clip: np.ndarray, clipped_clip: np.ndarray, width: int, height: int):
    """Map vertices (V, 4) and clipped-triangle corners (C, 3, 4) to screen coordinates.

    Returns screen (V, 4) and clipped_screen (C, 3, 4): x, y (samples, y down), z_ndc, 1/w.
    """
    screen = frame_buffer("screen", (clip.shape[0], 4), np.float64)
    _vertices_to_screen(clip, float(width), float(height), screen)
    return screen, corners_to_screen(clipped_clip, width, height)


def corners_to_screen(clipped_clip: np.ndarray, width: int, height: int) -> np.ndarray:
    """Clipped-triangle corners (C, 3, 4) clip space -> (C, 3, 4) screen coordinates (see to_screen)."""
    clipped_screen = np.empty((clipped_clip.shape[0], 3, 4))
    _corners_to_screen(clipped_clip, float(width), float(height), clipped_screen)
    return clipped_screen
