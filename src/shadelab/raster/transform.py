"""Camera transform and projection: world space -> camera space -> homogeneous clip space.

Camera space is right-handed, the camera at the origin looking down -z (see
:meth:`shadelab.scene.types.Camera.world_to_camera`). The projection maps the view volume to the clip
cube -w <= x, y, z <= w (OpenGL convention): near plane -> z = -w, far plane -> z = +w.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..brdf.jit import PARALLEL_JIT
from ..errors import ShadelabError
from ..scene.types import Camera
from .buffers import frame_buffer
from .types import ClipVertices


def perspective_matrix(fov_y: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4, 4) perspective projection: camera space -> clip space; w_clip = -z_camera (depth, metres).

    fov_y : vertical field of view in degrees; aspect = width / height.
    """
    f = 1.0 / math.tan(math.radians(fov_y) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic_matrix(height: float, aspect: float, near: float, far: float) -> np.ndarray:
    """(4, 4) orthographic projection of a box ``height * aspect`` x ``height`` metres; w_clip = 1."""
    m = np.eye(4)
    m[0, 0] = 2.0 / (height * aspect)
    m[1, 1] = 2.0 / height
    m[2, 2] = -2.0 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    return m


def projection_matrix(camera: Camera) -> np.ndarray:
    """(4, 4) the camera's projection (perspective or orthographic), aspect = width / height."""
    width, height = camera.resolution
    aspect = width / height
    if not 0.0 < camera.near < camera.far:
        raise ShadelabError(f"[camera] near = {camera.near}, far = {camera.far}: expected 0 < near < far")
    if camera.projection == "perspective":
        if not 0.0 < camera.fov_y < 180.0:
            raise ShadelabError(f"[camera] fov_y = {camera.fov_y}: expected degrees in (0, 180)")
        return perspective_matrix(camera.fov_y, aspect, camera.near, camera.far)
    if camera.projection == "orthographic":
        if not camera.ortho_height > 0.0:
            raise ShadelabError(f"[camera] ortho_height = {camera.ortho_height}: expected a positive number")
        return orthographic_matrix(camera.ortho_height, aspect, camera.near, camera.far)
    raise ShadelabError(
        f"[camera] projection = {camera.projection!r}: expected 'perspective' or 'orthographic'"
    )


@nb.njit(**PARALLEL_JIT)
def _transform_vertices(positions, world_to_clip, world_to_camera, clip, view_depth):
    for v in nb.prange(positions.shape[0]):
        x, y, z = positions[v, 0], positions[v, 1], positions[v, 2]
        for r in range(4):
            clip[v, r] = world_to_clip[r, 0] * x + world_to_clip[r, 1] * y + world_to_clip[r, 2] * z
            clip[v, r] += world_to_clip[r, 3]
        zc = world_to_camera[2, 0] * x + world_to_camera[2, 1] * y + world_to_camera[2, 2] * z
        view_depth[v] = -(zc + world_to_camera[2, 3])


def vertex_stage(positions: np.ndarray, camera: Camera) -> ClipVertices:
    """Transform world positions (V, 3) metres to clip space (camera transform, then projection)."""
    world_to_camera = camera.world_to_camera()
    world_to_clip = projection_matrix(camera) @ world_to_camera
    n = positions.shape[0]
    clip, view_depth = frame_buffer("clip", (n, 4), np.float64), frame_buffer("view_depth", (n,), np.float64)
    _transform_vertices(
        np.ascontiguousarray(positions, dtype=np.float64), world_to_clip, world_to_camera, clip, view_depth
    )
    return ClipVertices(clip=clip, view_depth=view_depth)
