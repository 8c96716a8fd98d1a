"""(No tests here.) Small scenes built directly from shadelab.scene.types for the rasterizer tests."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from shadelab.brdf import from_spec
from shadelab.scene.types import Camera, Light, Material, Mesh, RenderSettings, Scene


def mesh(positions, faces, normals=None, uvs=None, material=0, name="m") -> Mesh:
    positions = np.asarray(positions, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if normals is None:
        p0, p1, p2 = positions[faces[0, 0]], positions[faces[0, 1]], positions[faces[0, 2]]
        n = np.cross(p1 - p0, p2 - p0)
        normals = np.tile(n / np.linalg.norm(n), (len(positions), 1))
    fm = np.broadcast_to(np.asarray(material, dtype=np.int32), (len(faces),)).copy()
    return Mesh(
        name,
        positions,
        np.asarray(normals, dtype=np.float64),
        faces,
        fm,
        None if uvs is None else np.asarray(uvs, dtype=np.float64),
    )


def quad(z=0.0, half=1.0, material=0, uvs=True) -> Mesh:
    """The square |x|, |y| <= half in the plane z, facing +z, two triangles sharing the diagonal."""
    p = [[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]]
    uv = [[0, 0], [1, 0], [1, 1], [0, 1]] if uvs else None
    return mesh(p, [[0, 1, 2], [0, 2, 3]], uvs=uv, material=material)


def lambert(albedo=0.5, **kw) -> Material:
    return Material("lambert", from_spec({"brdf": "lambert", "albedo": albedo}), **kw)


def ortho_camera(res=(32, 32), height=2.0, position=(0, 0, 5.0)) -> Camera:
    return Camera(
        np.asarray(position, float),
        np.zeros(3),
        np.array([0.0, 1.0, 0.0]),
        resolution=res,
        projection="orthographic",
        ortho_height=height,
    )


def persp_camera(res=(32, 32), position=(0, 0, 5.0), look_at=(0, 0, 0), fov_y=40.0, near=1e-3) -> Camera:
    return Camera(
        np.asarray(position, float),
        np.asarray(look_at, float),
        np.array([0.0, 1.0, 0.0]),
        fov_y=fov_y,
        resolution=res,
        near=near,
    )


def directional(direction, irradiance=1.0) -> Light:
    return Light("directional", np.full(3, irradiance), direction=np.asarray(direction, float))


def scene(meshes, materials, lights=(), camera=None, **render) -> Scene:
    settings = dataclasses.replace(RenderSettings(), **render)
    return Scene(camera or ortho_camera(), tuple(materials), tuple(meshes), tuple(lights), settings)


COS45 = math.cos(math.radians(45.0))


def test_box_filter_is_the_mean_of_each_pixels_samples():
    from shadelab.raster.resolve import box_filter

    rng = np.random.default_rng(5)
    for sx, sy, channels in [(4, 4, (3,)), (3, 2, (3,)), (2, 1, ())]:
        samples = rng.random((7 * sy, 5 * sx, *channels), dtype=np.float32)
        blocks = samples.reshape(7, sy, 5, sx, *channels)
        reference = blocks.mean(axis=(1, 3), dtype=np.float64).astype(np.float32)
        result = box_filter(samples, sx, sy)
        assert result.dtype == np.float32 and result.shape == (7, 5, *channels)
        assert np.array_equal(result, reference)
