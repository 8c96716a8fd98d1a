"""The sRGB transfer function (IEC 61966-2-1), exact piecewise form.

Renderers work in linear RGB; 8- and 16-bit image files store sRGB-encoded values. Both functions take
any array shape and work per element; values are in [0, 1] (inputs outside are clipped by ``encode``
and passed through the same formula by ``decode``).
"""

from __future__ import annotations

import numpy as np

LINEAR_KNEE = 0.0031308  # linear value where the power segment starts
ENCODED_KNEE = 0.04045  # = 12.92 * LINEAR_KNEE (rounded as in the standard)


def srgb_encode(linear) -> np.ndarray:
    """Linear [0, 1] -> sRGB-encoded [0, 1], float64 of the input's shape (inputs clipped to [0, 1])."""
    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= LINEAR_KNEE, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def srgb_decode(encoded) -> np.ndarray:
    """sRGB-encoded [0, 1] -> linear [0, 1], float64 of the input's shape."""
    c = np.asarray(encoded, dtype=np.float64)
    return np.where(c <= ENCODED_KNEE, c / 12.92, np.power((np.maximum(c, 0.0) + 0.055) / 1.055, 2.4))
