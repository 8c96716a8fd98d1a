"""A lit sphere computed per pixel without the rasterizer: the quickest way to see what a BRDF looks like.

An orthographic camera on the +z axis looks at a unit sphere at the origin. Each pixel inside the disc
has the sphere normal n = (x, y, sqrt(1 - x^2 - y^2)) (world frame: x right, y up, z toward the viewer).
One directional light with irradiance E (W/m^2 on a surface facing it) lights it, and the reflected
radiance is L = f_r(wi, wo) E cos(theta_i), with wi, wo expressed in the local frame built around n by
:func:`shadelab.brdf.frame.orthonormal_basis`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ..brdf.frame import orthonormal_basis, to_local
from ..brdf.jit import FASTMATH

DEFAULT_TO_LIGHT = (-0.5, 0.6, 1.0)


@dataclass(frozen=True)
class LitSphere:
    """radiance : (H, W, 3) float64 W/(sr m^2), 0 outside the disc
    mask : (H, W) bool, pixels on the sphere
    normals : (H, W, 3) unit world normals (0 outside the disc)
    to_light : (3,) unit world direction toward the light; irradiance : (3,) W/m^2
    """

    radiance: np.ndarray
    mask: np.ndarray
    normals: np.ndarray
    to_light: np.ndarray
    irradiance: np.ndarray


def sphere_normals(width: int, height: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World normals (H, W, 3) of the unit sphere seen along -z through pixel centres spanning [-1, 1]^2
    (row 0 at the top, y up), and the (H, W) mask of pixels on the sphere."""
    height = width if height is None else height
    x = (np.arange(width) + 0.5) / width * 2.0 - 1.0
    y = 1.0 - (np.arange(height) + 0.5) / height * 2.0
    xx, yy = np.meshgrid(x, y)
    r2 = xx * xx + yy * yy
    mask = r2 < 1.0
    zz = np.sqrt(np.maximum(0.0, 1.0 - r2))
    normals = np.stack([xx, yy, zz], axis=-1) * mask[..., None]
    return normals, mask


@nb.njit(cache=True, fastmath=FASTMATH, parallel=True)
def local_directions(normals, to_light, to_viewer, wi_out, wo_out):
    """Express the world directions to_light, to_viewer (3,) in the local frame of each normal (N, 3);
    writes wi_out, wo_out (N, 3)."""
    lt = (to_light[0], to_light[1], to_light[2])
    vw = (to_viewer[0], to_viewer[1], to_viewer[2])
    for k in nb.prange(normals.shape[0]):
        n = (normals[k, 0], normals[k, 1], normals[k, 2])
        t, b = orthonormal_basis(n[0], n[1], n[2])
        wi = to_local(t, b, n, lt)
        wo = to_local(t, b, n, vw)
        wi_out[k, 0], wi_out[k, 1], wi_out[k, 2] = wi
        wo_out[k, 0], wo_out[k, 1], wo_out[k, 2] = wo


def local_directions_reference(normals, to_light, to_viewer) -> tuple[np.ndarray, np.ndarray]:
    """Plain-Python reference of :func:`local_directions`: (N, 3) normals -> wi, wo (N, 3)."""
    wi, wo = np.empty_like(normals), np.empty_like(normals)
    for k, n in enumerate(normals):
        t, b = orthonormal_basis.py_func(*n)
        wi[k] = to_local.py_func(t, b, tuple(n), tuple(to_light))
        wo[k] = to_local.py_func(t, b, tuple(n), tuple(to_viewer))
    return wi, wo


def lit_sphere(brdf, resolution: int = 128, to_light=DEFAULT_TO_LIGHT, irradiance=np.pi) -> LitSphere:
    """Render ``brdf`` on a unit sphere, ``resolution`` x ``resolution`` pixels, lit by one directional
    light arriving from world direction ``to_light`` (3,) with ``irradiance`` (scalar or (3,), W/m^2; the
    default pi makes a white Lambert surface facing the light L = 1)."""
    normals, mask = sphere_normals(resolution)
    light = np.asarray(to_light, dtype=np.float64)
    light = light / np.linalg.norm(light)
    e = np.broadcast_to(np.asarray(irradiance, dtype=np.float64), (3,)).copy()
    n_on = np.ascontiguousarray(normals[mask])
    wi, wo = np.empty_like(n_on), np.empty_like(n_on)
    local_directions(n_on, light, np.array([0.0, 0.0, 1.0]), wi, wo)
    cos_i = np.maximum(wi[:, 2], 0.0)
    radiance = np.zeros(normals.shape)
    radiance[mask] = brdf.eval(wi, wo) * e * cos_i[:, None]
    return LitSphere(radiance, mask, normals, light, e)
