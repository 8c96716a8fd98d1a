"""Textures: one bilinear lookup for the rasterizer and the tracers, glTF metallic-roughness textures
(base colour as albedo and metal F0, metallic and roughness from blue and green), normal maps."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from shadelab.brdf import from_spec
from shadelab.brdf import record as R
from shadelab.scene import load_scene
from shadelab.scene.texturing import mapped_normal, sample_texture, textured_record
from shadelab.scene.types import Material
from test_raster_helpers import quad, scene

DATA = Path(__file__).resolve().parent / "data"
TWO_SIDED_PLANE = DATA / "gltf" / "TwoSidedPlane" / "TwoSidedPlane.gltf"


def bilinear(texture: np.ndarray, u: float, v: float) -> np.ndarray:
    """The texture (H, W, 3) at (u, v), bilinear between texel centres, wrapping; row 0 = top (v = 1)."""
    h, w = texture.shape[:2]
    x, y = (u % 1.0) * w - 0.5, (1.0 - v % 1.0) * h - 0.5
    x0, y0 = int(np.floor(x)), int(np.floor(y))
    fx, fy = x - x0, y - y0
    out = np.zeros(3)
    for yy, wy in ((y0, 1 - fy), (y0 + 1, fy)):
        for xx, wx in ((x0, 1 - fx), (x0 + 1, fx)):
            out += wx * wy * texture[yy % h, xx % w]
    return out


def test_the_tracer_filters_a_texture_bilinearly_like_the_rasterizer():
    from shadelab.trace.prepare import prepare_scene
    from shadelab.trace.surface import material_record

    texture = np.random.default_rng(3).random((4, 5, 3)).astype(np.float32)
    material = Material("t", from_spec({"brdf": "lambert", "albedo": [0.5, 0.6, 0.7]}), texture=texture)
    ks = prepare_scene(scene([quad()], [material])).kernel
    scratch = np.zeros((2, R.RECORD_SIZE))
    scratch[0] = ks.records[0]
    for f, (b1, b2) in [(0, (0.3, 0.2)), (1, (0.05, 0.9)), (0, (0.61, 0.17))]:
        i = ks.faces[f]
        uv = (1 - b1 - b2) * ks.uvs[i[0]] + b1 * ks.uvs[i[1]] + b2 * ks.uvs[i[2]]
        rec = material_record(ks, 0, f, b1, b2, scratch)
        expected = np.array([0.5, 0.6, 0.7]) * bilinear(texture, *uv)
        np.testing.assert_allclose(rec[R.COLOR_A : R.COLOR_A + 3], expected, rtol=1e-6)
        # the rasterizer's record at the same texture coordinates: the same lookup
        raster = np.zeros(R.RECORD_SIZE)
        textured_record(raster, ks.records, 0, uv[0], uv[1], ks.texture_info, ks.texels)
        np.testing.assert_array_equal(raster, rec)


def test_an_all_ones_texture_leaves_the_traced_image_unchanged():
    from shadelab.api import render
    from shadelab.scene.types import Light

    plain = Material("p", from_spec({"brdf": "lambert", "albedo": 0.6}))
    ones = dataclasses.replace(plain, texture=np.ones((8, 8, 3), np.float32))
    light = Light("directional", np.full(3, 2.0), direction=np.array([0.3, -0.2, -1.0]) / 1.06)
    images = [
        render(scene([quad()], [m], [light]), integrator="path", spp=4, max_depth=2, seed=1)
        for m in (plain, ones)
    ]
    assert images[0].max() > 0.1
    np.testing.assert_array_equal(images[0], images[1])


def test_gltf_metallic_roughness_textures_reach_the_record():
    (material,) = load_scene(TWO_SIDED_PLANE).materials
    assert material.metallic_roughness_texture is not None and material.normal_texture is not None
    from shadelab.scene.geometry import merge_meshes

    g = merge_meshes(load_scene(TWO_SIDED_PLANE))
    u, v = 0.37, 0.61
    rec = np.zeros(R.RECORD_SIZE)
    textured_record(rec, g.records, 0, u, v, g.texture_table, g.texels)
    base = bilinear(material.texture, u, v)  # baseColorFactor 1
    mr = bilinear(material.metallic_roughness_texture, u, v)  # metallicFactor, roughnessFactor 1
    np.testing.assert_allclose(rec[R.COLOR_A : R.COLOR_A + 3], base, rtol=1e-6)
    assert rec[R.METALLIC] == pytest.approx(mr[2], abs=1e-6)
    assert rec[R.ALPHA_U] == pytest.approx(max(mr[1] ** 2, R.ALPHA_MIN), rel=1e-5)
    f0 = (1 - mr[2]) * rec[R.F0_DIELECTRIC] + mr[2] * base
    np.testing.assert_allclose(rec[R.FRESNEL_A : R.FRESNEL_A + 3], f0, rtol=1e-5, atol=1e-7)


def test_a_textured_metal_takes_its_f0_from_the_texture():
    metal = from_spec({"brdf": "metallic-roughness", "base_color": 0.8, "metallic": 1.0, "roughness": 0.5})
    texture = np.full((2, 2, 3), [1.0, 0.5, 0.25], np.float32)
    info = np.full((1, 9), -1, np.int64)
    info[0, :3] = (0, 2, 2)
    rec = np.zeros(R.RECORD_SIZE)
    textured_record(rec, metal.record[None, :].copy(), 0, 0.3, 0.3, info, texture.reshape(-1, 3))
    np.testing.assert_allclose(rec[R.FRESNEL_A : R.FRESNEL_A + 3], [0.8, 0.4, 0.2], rtol=1e-6)


@pytest.mark.parametrize("integrator", ["raster", "path"])
def test_the_two_sided_plane_shows_its_orange_texture(integrator):
    from shadelab.api import render

    image = render(load_scene(TWO_SIDED_PLANE), integrator=integrator, spp=2, resolution=(32, 32))
    centre = image[12:20, 12:20].reshape(-1, 3).mean(axis=0)
    # the base colour texture is orange (linear about 0.30, 0.08, 0.02), not a grey
    assert centre[0] > 2.0 * centre[1] > 2.0 * 1.5 * centre[2] > 0


def test_a_normal_map_bends_the_shading_normal_toward_its_tangent():
    faces = np.array([[0, 1, 2]])
    positions = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    uvs = np.array([[0.0, 0], [1, 0], [0, 1]])  # u grows along +x, v along +y
    info = np.full((1, 9), -1, np.int64)
    info[0, 6:] = (0, 1, 1)
    n = (0.0, 0.0, 1.0)
    flat = np.array([[0.0, 0.0, 1.0]], np.float32)  # packed: (2 c - 1) of the texel (0.5, 0.5, 1)
    assert mapped_normal(n, info, flat, 0, 0, faces, positions, uvs, 0.2, 0.2) == pytest.approx(n)
    tilted = np.array([[0.6, 0.0, 0.8]], np.float32)
    out = mapped_normal(n, info, tilted, 0, 0, faces, positions, uvs, 0.2, 0.2)
    assert out == pytest.approx((0.6, 0.0, 0.8), abs=1e-6)
    up = np.array([[0.0, 0.6, 0.8]], np.float32)
    assert mapped_normal(n, info, up, 0, 0, faces, positions, uvs, 0.2, 0.2) == pytest.approx((0.0, 0.6, 0.8))


def test_sample_texture_is_the_bilinear_lookup():
    texture = np.random.default_rng(5).random((3, 4, 3)).astype(np.float32)
    for u, v in [(0.1, 0.9), (0.5, 0.5), (0.99, 0.01), (1.3, -0.2)]:
        got = sample_texture(texture.reshape(-1, 3), 0, 4, 3, u, v)
        np.testing.assert_allclose(got, bilinear(texture, u, v), rtol=1e-6)
