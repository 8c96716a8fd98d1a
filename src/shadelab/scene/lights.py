"""Primary light sources as compiled records: a light returns the direction to it and the irradiance
it delivers at a point, and knows nothing about BRDFs.

A light record is a ``float64`` array of :data:`LIGHT_RECORD_SIZE`; :func:`pack_lights` builds the
(N, LIGHT_RECORD_SIZE) table the renderers pass to their kernels. Ambient lights are not in it: their
radiance La is summed into one RGB value (see :func:`ambient_radiance`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..brdf.jit import JIT
from .types import Light

LIGHT_RECORD_SIZE = 16
POINT = 0
DIRECTIONAL = 1
SPOT = 2

KIND = 0
POSITION = 1  # 1..3
DIRECTION = 4  # 4..6, unit, the direction the light travels
VALUE = 7  # 7..9: intensity (point, spot) or irradiance (directional)
COS_INNER = 10
COS_OUTER = 11

_KINDS = {"point": POINT, "directional": DIRECTIONAL, "spot": SPOT}


def pack_lights(lights) -> np.ndarray:
    """(N, LIGHT_RECORD_SIZE) float64 table of the point, directional and spot lights."""
    rows = []
    for light in lights:
        if light.kind == "ambient":
            continue
        rec = np.zeros(LIGHT_RECORD_SIZE)
        rec[KIND] = _KINDS[light.kind]
        rec[POSITION : POSITION + 3] = light.position
        d = np.asarray(light.direction, float)
        rec[DIRECTION : DIRECTION + 3] = d / np.linalg.norm(d)
        rec[VALUE : VALUE + 3] = light.value
        rec[COS_INNER] = math.cos(math.radians(light.inner_angle))
        rec[COS_OUTER] = math.cos(math.radians(light.outer_angle))
        rows.append(rec)
    return np.array(rows, dtype=np.float64).reshape(-1, LIGHT_RECORD_SIZE)


def ambient_radiance(lights) -> np.ndarray:
    """(3,) sum of the ambient lights' radiance La."""
    total = np.zeros(3)
    for light in lights:
        if light.kind == "ambient":
            total += np.asarray(light.value, float)
    return total


@nb.njit(**JIT)
def spot_falloff(cos_angle, cos_inner, cos_outer):
    """1 inside the inner cone, 0 outside the outer one, smoothstep between (cosines of half-angles)."""
    if cos_angle >= cos_inner:
        return 1.0
    if cos_angle <= cos_outer:
        return 0.0
    t = (cos_angle - cos_outer) / max(cos_inner - cos_outer, 1e-12)
    return t * t * (3.0 - 2.0 * t)


@nb.njit(inline="always", **JIT)  # inlined into the per-sample loops: no call per light and sample
def light_incidence(rec, px, py, pz):
    """Direction to a light and the irradiance it delivers at point p (world, metres).

    Returns (wx, wy, wz, er, eg, eb, dist): unit direction from p toward the light, the RGB
    irradiance on a surface facing the light (W/m^2; multiply by cos theta for a tilted one), and
    the distance to the light (inf for a directional light).
    """
    kind = int(rec[KIND])
    if kind == DIRECTIONAL:
        return (
            -rec[DIRECTION],
            -rec[DIRECTION + 1],
            -rec[DIRECTION + 2],
            rec[VALUE],
            rec[VALUE + 1],
            rec[VALUE + 2],
            np.inf,
        )
    dx = rec[POSITION] - px
    dy = rec[POSITION + 1] - py
    dz = rec[POSITION + 2] - pz
    d2 = dx * dx + dy * dy + dz * dz
    if d2 <= 0.0:
        return 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0
    dist = math.sqrt(d2)
    wx, wy, wz = dx / dist, dy / dist, dz / dist
    scale = 1.0 / d2
    if kind == SPOT:
        cos_a = -(wx * rec[DIRECTION] + wy * rec[DIRECTION + 1] + wz * rec[DIRECTION + 2])
        scale *= spot_falloff(cos_a, rec[COS_INNER], rec[COS_OUTER])
    return wx, wy, wz, rec[VALUE] * scale, rec[VALUE + 1] * scale, rec[VALUE + 2] * scale, dist


__all__ = ["Light", "pack_lights", "ambient_radiance", "light_incidence", "spot_falloff"]
