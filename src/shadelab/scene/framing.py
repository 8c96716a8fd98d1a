"""Defaults for a scene that does not say: a camera that frames the model, a key light, an ambient term."""

from __future__ import annotations

import math

import numpy as np

from .normals import bounding_box
from .transforms import row_lengths
from .types import Light

DEFAULT_FOV_Y = 40.0
VIEW_DIRECTION = np.array([0.5, 0.4, 1.0]) / np.linalg.norm([0.5, 0.4, 1.0])  # from the model to the camera
MARGIN = 1.1  # a framed model's extent on screen is 1 / MARGIN of the view in one dimension
UP = np.array([0.0, 1.0, 0.0])


def bounding_sphere(positions: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (3,) (of the bounding box) and radius (metres) of a sphere holding all (N, 3) positions."""
    lo, hi = bounding_box(positions)
    centre = 0.5 * (lo + hi)
    radius = float(row_lengths(positions - centre).max())
    return centre, max(radius, 1e-6)


OUTLINE_DIRECTIONS = 16  # directions of the extreme points whose polygon prunes a 2D hull's input


def outline_candidates(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Indices of the 2D points (a_k, b_k) (N,) that may be vertices of their convex hull: all but those
    strictly inside the polygon of the points extreme along OUTLINE_DIRECTIONS directions (Akl and
    Toussaint's heuristic; a point inside a polygon of the points is a vertex of no hull of them)."""
    if len(a) < 8:
        return np.arange(len(a))
    angles = 2.0 * np.pi * np.arange(OUTLINE_DIRECTIONS) / OUTLINE_DIRECTIONS
    corners = []
    for c, s in zip(np.cos(angles), np.sin(angles), strict=True):  # counter-clockwise
        k = int(np.argmax(a * c + b * s))
        if not corners or (k != corners[-1] and k != corners[0]):
            corners.append(k)
    if len(corners) < 3:
        return np.arange(len(a))
    scale = max(float(np.ptp(a)), float(np.ptp(b)))
    margin = 1e-9 * scale * scale  # of the cross products: points that near an edge are kept
    inside = np.ones(len(a), dtype=bool)
    for i, j in zip(corners, corners[1:] + corners[:1], strict=True):
        ea, eb = a[j] - a[i], b[j] - b[i]
        inside &= ea * (b - b[i]) - eb * (a - a[i]) > margin  # strictly left of the edge
    return np.flatnonzero(~inside)


def _centred(x: np.ndarray, depth: np.ndarray) -> float:
    """The sideways shift a of a camera (along the axis of the coordinates x (N,)) that centres the
    points' screen extent, max (x - a) / depth = max (a - x) / depth, for depths (N,) > 0 (bisection:
    the difference falls as a grows)."""
    from scipy.spatial import ConvexHull, QhullError

    lo, hi = float(x.min()), float(x.max())
    try:  # the extreme (x - a) / depth for any a is a vertex of the hull of the (depth, x) points
        candidates = outline_candidates(depth, x)
        keep = candidates[ConvexHull(np.column_stack([depth[candidates], x[candidates]])).vertices]
        x, depth = x[keep], depth[keep]
    except QhullError:  # all on one line
        pass
    inverse = 1.0 / depth
    scaled = x * inverse
    for _ in range(40):
        a = 0.5 * (lo + hi)
        if np.max(scaled - a * inverse) > np.max(a * inverse - scaled):
            lo = a
        else:
            hi = a
    return 0.5 * (lo + hi)


def framing_camera(positions: np.ndarray, resolution=(512, 512), fov_y: float = DEFAULT_FOV_Y) -> dict:
    """Camera keyword arguments (position, look_at, up, fov_y, resolution, near, far, ortho_height) for
    a camera looking along -VIEW_DIRECTION that frames ``positions`` (N, 3), world metres, as seen from
    that direction: the nearest camera (moved sideways to centre them) whose view, shrunk by MARGIN,
    holds every point, so the model's extent on screen is 1 / MARGIN of the view in one dimension and
    centred in both; ``ortho_height`` does the same in orthographic projection."""
    centre, radius = bounding_sphere(positions)
    width, height = resolution
    tan_y = math.tan(math.radians(fov_y) / 2) / MARGIN
    tan_x = tan_y * width / height
    back = VIEW_DIRECTION
    right = np.cross(UP, back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    offsets = np.asarray(positions, dtype=np.float64) - centre
    x, y, z = offsets @ right, offsets @ up, offsets @ back  # z grows toward the camera
    # a camera at (a, b, d) in this frame sees point k when |x_k - a| <= (d - z_k) tan_x (and so for
    # y); the two sides of each pair of planes touching the points fix a and d (b and d)
    x_plus, x_minus = float(np.max(x + z * tan_x)), float(np.max(z * tan_x - x))
    y_plus, y_minus = float(np.max(y + z * tan_y)), float(np.max(z * tan_y - y))
    distance = max(0.5 * (x_plus + x_minus) / tan_x, 0.5 * (y_plus + y_minus) / tan_y)
    distance = max(distance, float(z.max()) + 1e-3 * radius)
    a, b = _centred(x, distance - z), _centred(y, distance - z)
    look_at = centre + a * right + b * up
    nearest = distance - float(z.max())
    half_height = max(float(np.abs(y - b).max()), float(np.abs(x - a).max()) * height / width, 1e-6)
    return {
        "position": look_at + distance * back,
        "look_at": look_at,
        "up": UP.copy(),
        "fov_y": fov_y,
        "resolution": tuple(resolution),
        "near": max(0.5 * nearest, 1e-4 * distance),
        "far": 2.0 * (distance + radius),
        "ortho_height": 2.0 * MARGIN * half_height,
    }


def clip_planes(camera_position: np.ndarray, positions: np.ndarray) -> tuple[float, float]:
    """(near, far) clip distances in metres for a camera at ``camera_position`` (3,) seeing the (N, 3)
    world positions: far is twice the distance to the farthest corner of their bounding box, near half
    the distance to the box (nothing in the box is nearer) but at least 1e-4 far, so a camera inside
    the box clips nothing farther than a ten-thousandth of that distance."""
    lo, hi = bounding_box(positions)
    eye = np.asarray(camera_position, float)
    outside = np.maximum(np.maximum(lo - eye, eye - hi), 0.0)
    farthest = np.maximum(np.abs(lo - eye), np.abs(hi - eye))
    far = max(2.0 * float(np.linalg.norm(farthest)), 1e-6)
    return max(0.5 * float(np.linalg.norm(outside)), 1e-4 * far), far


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
