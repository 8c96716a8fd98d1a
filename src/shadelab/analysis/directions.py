"""Directions in the local shading frame (normal +z, tangent +x), as NumPy arrays of shape (..., 3).

Angles are in degrees at the public API (what a user types); theta is measured from the normal, phi
around it from the tangent.
"""

from __future__ import annotations

import numpy as np


def from_angles(theta_deg, phi_deg=0.0) -> np.ndarray:
    """Unit vectors (..., 3) at polar angle theta and azimuth phi (degrees, broadcast together)."""
    theta = np.radians(np.asarray(theta_deg, dtype=np.float64))
    phi = np.radians(np.asarray(phi_deg, dtype=np.float64))
    theta, phi = np.broadcast_arrays(theta, phi)
    s = np.sin(theta)
    return np.stack([s * np.cos(phi), s * np.sin(phi), np.cos(theta)], axis=-1)


def uniform_hemisphere(u: np.ndarray) -> np.ndarray:
    """Map u (..., 2) in [0, 1) to directions (..., 3) uniform over the upper hemisphere (pdf 1 / 2 pi)."""
    z = u[..., 0]
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = 2.0 * np.pi * u[..., 1]
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


UNIFORM_HEMISPHERE_PDF = 1.0 / (2.0 * np.pi)
