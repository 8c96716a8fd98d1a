"""Resolve: supersampling anti-aliasing. Each pixel's sx x sy samples (a regular sub-grid, one sample
per stratum, at the strata centres) are averaged with a box filter."""

from __future__ import annotations

import numpy as np


def sample_grid(spp: int) -> tuple[int, int]:
    """(sx, sy) samples per pixel along x and y with sx * sy = spp, as square as possible (sx >= sy)."""
    sy = max(d for d in range(1, int(np.sqrt(spp)) + 1) if spp % d == 0)
    return spp // sy, sy


def box_filter(samples: np.ndarray, sx: int, sy: int) -> np.ndarray:
    """(H * sy, W * sx, ...) samples -> (H, W, ...) float32 per-pixel means.

    The sums are taken in float64, one sample position of the sub-grid at a time over the whole image
    (whole-array additions rather than a reduction over strided axes)."""
    hs, ws = samples.shape[:2]
    blocks = samples.reshape(hs // sy, sy, ws // sx, sx, *samples.shape[2:])
    total = np.zeros((hs // sy, ws // sx, *samples.shape[2:]), np.float64)
    for j in range(sy):
        for i in range(sx):
            total += blocks[:, j, :, i]
    return (total / (sx * sy)).astype(np.float32)


def centre_samples(samples: np.ndarray, sx: int, sy: int) -> np.ndarray:
    """(H * sy, W * sx, ...) -> (H, W, ...): the sample nearest each pixel's centre (no filtering)."""
    return np.ascontiguousarray(samples[sy // 2 :: sy, sx // 2 :: sx])
