"""The sRGB transfer function (IEC 61966-2-1), exact piecewise form.

Renderers work in linear RGB; 8- and 16-bit image files store sRGB-encoded values. The functions take
any array shape and work per element; values are in [0, 1] (inputs outside are clipped by ``encode``
and passed through the same formula by ``decode``). :func:`srgb_encode_8bit` gives the 8-bit codes
``round(255 srgb_encode(x))`` by a table of the 255 linear values where the code steps, without the
power function per pixel.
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


def _codes_8bit(linear: np.ndarray) -> np.ndarray:
    """The 8-bit sRGB code of each value by the formula: round(255 srgb_encode(x)), ties to even."""
    return np.round(srgb_encode(linear) * 255.0)


def _steps_8bit() -> np.ndarray:
    """(255,) float64: entry k - 1 is the smallest float64 x in [0, 1] whose code is at least k.

    Found by bisection on the bit patterns of non-negative doubles, which are ordered as the values."""
    target = np.arange(1, 256, dtype=np.float64)
    lo = np.zeros(255, np.int64)  # code(lo) < k
    hi = np.full(255, np.float64(1.0).view(np.int64))  # code(hi) >= k
    while np.any(hi - lo > 1):
        mid = lo + (hi - lo) // 2
        above = _codes_8bit(mid.view(np.float64)) >= target
        hi = np.where(above, mid, hi)
        lo = np.where(above, lo, mid)
    return hi.view(np.float64)


STEPS_8BIT = _steps_8bit()
_BUCKETS = 1 << 16  # narrower than the closest two steps (1 / (255 x 12.92) apart): at most one per bucket
_BUCKET_CODE = np.searchsorted(STEPS_8BIT, np.arange(_BUCKETS + 1) / _BUCKETS, side="right").astype(np.uint8)
_BUCKET_STEP = np.append(STEPS_8BIT, np.inf)[_BUCKET_CODE]


def _rounded_up_to_float32(x: np.ndarray) -> np.ndarray:
    """The smallest float32 at or above each float64 value."""
    y = x.astype(np.float32)
    below = y.astype(np.float64) < x
    y[below] = np.nextafter(y[below], np.float32(np.inf))
    return y


# a float32 x is at or above a step exactly when it is at or above the step rounded up to float32
_BUCKET_STEP_32 = _rounded_up_to_float32(_BUCKET_STEP)


def srgb_encode_8bit(linear) -> np.ndarray:
    """Linear -> 8-bit sRGB codes, uint8 of the input's shape: exactly ``round(255 srgb_encode(x))``,
    ties to even (inputs clipped to [0, 1], NaN -> 0).

    x falls in bucket floor(x 2^16), which holds at most one of the 255 steps: the code is the
    bucket's first code, plus one where x is at or above that step. float32 input is compared in
    float32 (x 2^16 is exact there, and each step is rounded up to float32), other input in float64."""
    x = np.asarray(linear)
    if x.dtype == np.float32:
        steps = _BUCKET_STEP_32
    else:
        x, steps = x.astype(np.float64, copy=False), _BUCKET_STEP
    x = np.minimum(np.fmax(x, x.dtype.type(0.0)), x.dtype.type(1.0))
    bucket = (x * x.dtype.type(_BUCKETS)).astype(np.int32)
    codes = _BUCKET_CODE[bucket]
    codes += x >= steps[bucket]
    return codes
