"""The lighting sum both renderers share (shadelab.scene.illumination): the same direct light at the
same textured surface in the rasterizer and the tracers, and no light through a face turned away from
it, whatever its shading normals say."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shadelab.brdf import from_spec
from shadelab.raster import render_raster
from shadelab.scene.types import Light, Material
from shadelab.trace import render_trace
from test_raster_helpers import directional, mesh, ortho_camera, quad, scene


def _point(position, intensity) -> Light:
    return Light("point", np.full(3, float(intensity)), position=np.asarray(position, float))


def test_raster_and_tracers_light_the_same_textured_surface_alike():
    # a textured Blinn-Phong square filling an orthographic view, under a point, a directional and an
    # ambient light, shadow rays on (the square must not shadow itself): Phong shading and Whitted's
    # direct light evaluate the same sum with the same bilinear texel at the same points, so pixel
    # means over 4 x 4 raster samples and 64 stratified tracer samples agree to their quadrature error
    texture = np.array([[[1.0, 0.2, 0.5], [0.3, 0.9, 0.1]], [[0.6, 0.6, 1.0], [0.1, 0.4, 0.8]]], np.float32)
    spec = {"brdf": "blinn-phong", "kd": [0.6, 0.5, 0.4], "ks": 0.3, "exponent": 20.0}
    material = Material("t", from_spec(spec), texture=texture)
    lights = [
        _point([0.4, -0.3, 1.2], 2.0),
        directional([-0.3, 0.5, -1.0], irradiance=0.8),
        Light("ambient", np.array([0.1, 0.1, 0.1])),
    ]
    camera = ortho_camera((16, 16), height=2.0)
    raster = render_raster(scene([quad()], [material], lights, camera, spp=16, shadows=True))
    traced = render_trace(scene([quad()], [material], lights, camera, integrator="whitted", spp=64))
    assert raster.image.min() > 0.05
    np.testing.assert_allclose(traced.image, raster.image, rtol=2e-3, atol=1e-4)


def _tilted_square():
    """The square |x|, |y| <= 1 in the plane z = 0 (geometric normal +z) with every vertex normal tilted
    53 degrees toward +x: a light a little below the plane, far along +x, is above the shading horizon
    (n . wi = 0.8) and behind the face (ng . wi < 0)."""
    square = quad()
    normals = np.tile([0.8, 0.0, 0.6], (4, 1))
    return mesh(square.positions, square.faces, normals=normals, uvs=square.uvs)


@pytest.mark.parametrize("below", [True, False])
def test_no_light_passes_through_a_face_its_shading_normals_lean_over(below):
    z = -0.05 if below else 0.05
    lights = [
        _point([4.0, 0.0, z], 16.0),
        directional([-1.0, 0.0, -z], irradiance=1.0),
    ]  # each about 1 W/m^2 at the centre
    images = {}
    for textured in (False, True):  # Phong shading: untextured samples in runs, textured ones one by one
        texture = np.ones((1, 1, 3), np.float32) if textured else None
        material = Material("m", from_spec({"brdf": "lambert", "albedo": 0.8}), texture=texture)
        sc = scene([_tilted_square()], [material], lights, camera=ortho_camera((8, 8)), shading="phong")
        images[f"raster-textured={textured}"] = render_raster(sc).image
    material = Material("m", from_spec({"brdf": "lambert", "albedo": 0.8}))
    for integrator in ("whitted", "path"):
        sc = scene(
            [_tilted_square()], [material], lights, ortho_camera((8, 8)), integrator=integrator, max_depth=2
        )
        images[integrator] = render_trace(sc).image
    if below:
        assert {name: image.max() for name, image in images.items() if image.max() > 0.0} == {}
    else:  # the same lights just above the plane: E cos = (16 / 16 + 1) 0.8, times 0.8 / pi
        assert {name: image.min() for name, image in images.items()} == pytest.approx(
            {name: 0.8 * 0.8 * 2.0 / math.pi for name in images}, rel=0.5
        )
