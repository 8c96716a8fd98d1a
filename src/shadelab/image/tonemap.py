"""Tone mapping: linear radiance (any non-negative value) -> display values in [0, 1].

All operators work per channel on arrays of any shape, after multiplying by ``exposure``. They are
monotonic, map 0 to 0 and never exceed 1. Only 8- and 16-bit outputs are tone mapped; EXR and NPY
files keep the linear values.
"""

from __future__ import annotations

import numpy as np

from ..errors import ShadelabError


def clamp(linear, exposure: float = 1.0) -> np.ndarray:
    """min(max(exposure * x, 0), 1): identity on [0, 1], clips the rest. At exposure 1 float32 input
    stays float32 (nothing is rounded, so the values are those float64 gives)."""
    x = np.asarray(linear)
    if exposure == 1.0 and x.dtype == np.float32:
        return np.clip(x, 0.0, 1.0)
    return np.clip(exposure * x.astype(np.float64, copy=False), 0.0, 1.0)


def reinhard(linear, exposure: float = 1.0) -> np.ndarray:
    """x / (1 + x) (Reinhard et al. 2002, the simple global operator): 1 is reached only at infinity."""
    x = np.maximum(exposure * np.asarray(linear, dtype=np.float64), 0.0)
    return x / (1.0 + x)


def aces(linear, exposure: float = 1.0) -> np.ndarray:
    """Narkowicz's (2015) rational fit of the ACES filmic curve, x (2.51 x + 0.03) / (x (2.43 x + 0.59)
    + 0.14), clipped to [0, 1]: a toe that darkens the shadows and a soft shoulder."""
    x = np.maximum(exposure * np.asarray(linear, dtype=np.float64), 0.0)
    return np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)


TONEMAPS = {"clamp": clamp, "reinhard": reinhard, "aces": aces}


def tonemap(linear, name: str = "clamp", exposure: float = 1.0) -> np.ndarray:
    """Apply the operator ``name`` (clamp | reinhard | aces): values in [0, 1] of the input's shape,
    float64 (float32 from :func:`clamp` at exposure 1 on float32 input)."""
    if name not in TONEMAPS:
        raise ShadelabError(f"tonemap = {name!r}: expected one of {', '.join(TONEMAPS)}")
    if not np.isfinite(exposure) or exposure <= 0:
        raise ShadelabError(f"exposure = {exposure!r}: expected a positive number")
    return TONEMAPS[name](linear, exposure)
