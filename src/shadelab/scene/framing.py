"""Defaults for a scene that does not say: a camera that frames the model, a key light, an ambient term."""

from __future__ import annotations

import math

import numpy as np

from .types import Light

DEFAULT_FOV_Y = 40.0
VIEW_DIRECTION = np.array([0.5, 0.4, 1.0]) / np.linalg.norm([0.5, 0.4, 1.0])  # from the model to the camera
MARGIN = 1.1  # the bounding sphere fills 1 / MARGIN of the smaller field of view


def bounding_sphere(positions: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (3,) (of the bounding box) and radius (metres) of a sphere holding all (N, 3) positions."""
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = float(np.linalg.norm(positions - centre, axis=1).max())
    return centre, max(radius, 1e-6)


def framing_camera(positions: np.ndarray, resolution=(512, 512), fov_y: float = DEFAULT_FOV_Y) -> dict:
    """Camera keyword arguments (position, look_at, up, fov_y, resolution, near, far, ortho_height) for
    a camera that sees the whole bounding sphere of ``positions`` (N, 3), world metres, in perspective
    and (through ``ortho_height``) in orthographic projection."""
    centre, radius = bounding_sphere(positions)
    width, height = resolution
    half_y = math.radians(fov_y) / 2
    half_x = math.atan(math.tan(half_y) * width / height)
    distance = MARGIN * radius / math.sin(min(half_x, half_y))
    return {
        "position": centre + distance * VIEW_DIRECTION,
        "look_at": centre,
        "up": np.array([0.0, 1.0, 0.0]),
        "fov_y": fov_y,
        "resolution": tuple(resolution),
        "near": max(0.5 * (distance - radius), 1e-4 * distance),
        "far": 2.0 * (distance + radius),
        "ortho_height": 2.0 * MARGIN * radius * max(1.0, height / width),
    }


def default_lights(camera_position: np.ndarray, look_at: np.ndarray) -> tuple[Light, ...]:
    """A directional key light from above-left of the camera (irradiance pi W/m^2, so a white
    Lambertian surface facing it has radiance ~1) and an ambient radiance of 0.05."""
    to_camera = np.asarray(camera_position, float) - np.asarray(look_at, float)
    to_camera /= np.linalg.norm(to_camera)
    toward_light = to_camera + np.array([-0.5, 1.0, 0.0])
    toward_light /= np.linalg.norm(toward_light)
    return (
        Light(kind="directional", value=np.full(3, math.pi), direction=-toward_light),
        Light(kind="ambient", value=np.full(3, 0.05)),
    )
