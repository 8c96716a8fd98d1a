"""The rasterizer: closed-form lighting, shading modes, interpolation, depth, clipping, fill rule."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import trimesh

from shadelab.brdf import from_spec
from shadelab.errors import ShadelabError
from shadelab.raster import render_raster
from shadelab.raster.reference import reference_fragments
from shadelab.scene.types import Light, Material
from test_raster_helpers import COS45, directional, lambert, mesh, ortho_camera, persp_camera, quad, scene

MODES = ("flat", "gouraud", "phong")


def with_render(sc, **kw):
    return dataclasses.replace(sc, render=dataclasses.replace(sc.render, **kw))


@pytest.mark.parametrize("mode", MODES)
def test_lambert_plane_lit_at_45_degrees_is_albedo_over_pi_e_cos45(mode):
    light = directional([-math.sin(math.radians(45)), 0.0, -COS45], irradiance=2.0)
    sc = scene([quad(half=0.5)], [lambert(0.6)], [light], shading=mode)
    r = render_raster(sc)
    covered = r.face_id >= 0
    assert covered.sum() == 16 * 16  # the quad covers half the 2 m wide view: 16 x 16 of 32 x 32 pixels
    expected = 0.6 / math.pi * 2.0 * COS45
    np.testing.assert_allclose(r.image[covered], expected, rtol=1e-5)
    assert np.all(r.image[~covered] == 0.0)
    np.testing.assert_allclose(r.normal[covered], [[0, 0, 1]] * int(covered.sum()), atol=1e-6)
    np.testing.assert_allclose(r.depth[covered], 5.0, rtol=1e-6)


def test_ambient_and_background():
    sc = scene([quad(half=0.5)], [lambert(0.5)], [Light("ambient", np.array([0.2, 0.4, 0.6]))])
    sc = dataclasses.replace(sc, background=np.array([0.1, 0.2, 0.3]))
    r = render_raster(sc)
    covered = r.face_id >= 0
    np.testing.assert_allclose(r.image[covered], [[0.1, 0.2, 0.3]] * int(covered.sum()), rtol=1e-5)
    np.testing.assert_allclose(r.image[~covered], [[0.1, 0.2, 0.3]] * int((~covered).sum()), rtol=1e-6)


def _sphere(subdivisions=2, radius=1.0):
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return mesh(s.vertices, s.faces, normals=s.vertex_normals)


def test_flat_shading_is_constant_per_face_and_phong_is_not():
    light = Light("point", np.full(3, 20.0), position=np.array([2.0, 3.0, 4.0]))
    sc = scene([_sphere(1)], [lambert(0.7)], [light], camera=persp_camera((48, 48)), shading="flat")
    r = render_raster(sc)
    spreads = []
    for f in np.unique(r.face_id[r.face_id >= 0]):
        pixels = r.image[r.face_id == f]
        assert np.all(pixels == pixels[0])
    phong = render_raster(with_render(sc, shading="phong"))
    for f in np.unique(phong.face_id[phong.face_id >= 0]):
        pixels = phong.image[phong.face_id == f]
        spreads.append(np.ptp(pixels[:, 0]))
    assert max(spreads) > 1e-3


def test_gouraud_on_one_triangle_is_the_barycentric_blend_of_its_vertex_colours():
    p = np.array([[-1.0, -1.0, 0.0], [1.2, -0.8, 0.0], [0.0, 1.1, 0.0]])
    n = np.array([[-0.5, -0.3, 1.0], [0.6, -0.2, 1.0], [0.1, 0.7, 1.0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    light_pos = np.array([0.5, 0.8, 2.0])
    light = Light("point", np.full(3, 3.0), position=light_pos)
    cam = persp_camera((40, 40), position=(0.3, 0.2, 4.0), look_at=(0, 0, 0))
    sc = scene([mesh(p, [[0, 1, 2]], normals=n)], [lambert(0.8)], [light], camera=cam, shading="gouraud")
    r = render_raster(sc)
    to_light = light_pos - p
    d2 = (to_light**2).sum(axis=1)
    cos = (n * to_light).sum(axis=1) / np.sqrt(d2)
    vertex_colour = 0.8 / math.pi * 3.0 / d2 * np.maximum(cos, 0.0)
    covered = r.face_id == 0
    assert covered.sum() > 200
    b = r.fragments.bary[covered]
    weights = np.c_[1.0 - b.sum(axis=1), b]
    np.testing.assert_allclose(r.image[covered][:, 1], weights @ vertex_colour, rtol=1e-5)


def _ray_plane_uv(cam, width, height, plane_point, plane_u, plane_v):
    """Analytic (u, v) and hit mask of the pinhole rays through the pixel centres on a parallelogram."""
    right, up, back = cam.basis()
    t = math.tan(math.radians(cam.fov_y) / 2)
    j, i = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    x = (2 * j / width - 1) * t * width / height
    y = (1 - 2 * i / height) * t
    d = x[..., None] * right + y[..., None] * up - back
    normal = np.cross(plane_u, plane_v)
    s = ((plane_point - cam.position) @ normal) / (d @ normal)
    hit = cam.position + s[..., None] * d - plane_point
    basis = np.stack([plane_u, plane_v], axis=1)  # (3, 2)
    uv = hit @ np.linalg.pinv(basis).T
    return uv


def test_perspective_correct_texture_on_a_tilted_plane_matches_analytic_reference():
    checks = 4
    texels = 16
    idx = np.arange(texels) * checks // texels
    checker = ((idx[:, None] + idx[None, :]) % 2).astype(np.float32)
    texture = np.repeat(0.2 + 0.6 * checker[..., None], 3, axis=2)
    origin, pu, pv = np.array([-1.0, -1.0, 0.0]), np.array([2.0, 0.0, 0.0]), np.array([0.0, 1.2, -2.5])
    p = np.array([origin, origin + pu, origin + pu + pv, origin + pv])
    uvs = [[0, 0], [1, 0], [1, 1], [0, 1]]
    plane = mesh(p, [[0, 1, 2], [0, 2, 3]], uvs=uvs)
    material = Material("tex", from_spec({"brdf": "lambert", "albedo": 1.0}), texture=texture)
    normal = np.cross(pu, pv) / np.linalg.norm(np.cross(pu, pv))
    light = directional(-normal, irradiance=math.pi)
    cam = persp_camera((64, 64), position=(0.0, 0.3, 2.5), look_at=(0.0, -0.3, -0.8), fov_y=60)
    r = render_raster(scene([plane], [material], [light], camera=cam, shading="phong"))
    uv = _ray_plane_uv(cam, 64, 64, origin, pu, pv)
    covered = r.face_id >= 0
    inside = np.all((uv > 0.02) & (uv < 0.98), axis=-1)
    assert np.array_equal(covered & inside, inside) and inside.sum() > 600
    # interpolated uv == analytic uv (bary is undefined where no face covers the sample)
    b = np.where(covered[..., None], r.fragments.bary, 0.0)
    f = r.face_id
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    uv_rendered = np.zeros((64, 64, 2))
    uvs = np.asarray(uvs, float)
    for k, w in enumerate((1 - b[..., 0] - b[..., 1], b[..., 0], b[..., 1])):
        uv_rendered += w[..., None] * uvs[faces[np.maximum(f, 0), k]]
    np.testing.assert_allclose(uv_rendered[inside], uv[inside], atol=3e-4)  # vertices snap to 1/256 px
    # and the checker colour, away from the check borders (bilinear filtering blurs them)
    cell = uv[inside] * checks
    away = np.all(np.abs(cell - np.round(cell)) > 0.15, axis=-1)
    expected = 0.2 + 0.6 * ((np.floor(cell[:, 0]) + np.floor(checks - cell[:, 1])) % 2)
    got = r.image[inside][:, 0]
    np.testing.assert_allclose(got[away], expected[away], atol=1e-4)
    assert away.sum() > 200
    # the lighting is uniform here, so flat and Gouraud shading (lighting at the centroid / the vertices)
    # must show the same per-sample texture as Phong shading
    for mode in ("flat", "gouraud"):
        other = render_raster(scene([plane], [material], [light], camera=cam, shading=mode))
        np.testing.assert_allclose(other.image, r.image, rtol=1e-5, atol=1e-6)


def test_depth_test_with_interpenetrating_triangles():
    a = mesh([[-1, -1, -0.5], [1, -1, 0.5], [0, 1, 0.0]], [[0, 1, 2]], material=0)
    b = mesh([[-1, -1, 0.5], [1, -1, -0.5], [0, 1, 0.0]], [[0, 1, 2]], material=1)
    lights = [Light("ambient", np.ones(3))]
    sc = scene([a, b], [lambert(0.2), lambert(0.9)], lights, camera=ortho_camera((32, 32), height=2.2))
    r = render_raster(sc)
    j = np.arange(32) + 0.5
    x = (j / 32 * 2 - 1) * 1.1
    cols_a = x > 0.02  # triangle a is higher (nearer) where x > 0
    cols_b = x < -0.02
    both = (r.face_id >= 0).sum(axis=0) > 0
    assert np.all(r.face_id[:, cols_a & both][r.face_id[:, cols_a & both] >= 0] == 0)
    assert np.all(r.face_id[:, cols_b & both][r.face_id[:, cols_b & both] >= 0] == 1)
    # depth is the nearer one: z = |x| / 2 above the plane z = 0, camera at z = 5
    rows = r.face_id >= 0
    expected = 5.0 - np.abs(x)[None, :].repeat(32, 0) / 2
    np.testing.assert_allclose(r.depth[rows], expected[rows], atol=1e-4)


def test_triangle_crossing_the_near_plane_is_clipped_and_partly_visible():
    floor = mesh([[-3, -1, 3.0], [3, -1, 3.0], [0, -1, -20.0]], [[0, 1, 2]], normals=[[0, 1, 0]] * 3)
    cam = persp_camera((48, 32), position=(0, 0, 0), look_at=(0, -0.3, -1), fov_y=70, near=0.5)
    sc = scene([floor], [lambert(0.5)], [Light("ambient", np.ones(3))], camera=cam)
    r = render_raster(sc)
    covered = r.face_id == 0
    assert 0.2 * covered.size < covered.sum() < 0.9 * covered.size
    ref = reference_fragments(sc)
    assert np.array_equal(ref.face_id, r.fragments.face_id)
    np.testing.assert_allclose(r.fragments.bary[covered], ref.bary[covered], atol=1e-9)
    # every visible point lies on the floor y = -1, in front of the near plane
    right, up, back = cam.basis()
    assert np.all(r.depth[covered] >= 0.5 - 1e-9)


def test_fill_rule_two_triangles_sharing_edges_cover_each_sample_exactly_once():
    # a fan of 8 triangles whose edges pass exactly through pixel centres (horizontal, vertical, diagonal)
    centre = np.array([0.0, 0.0, 0.0])
    ring = [np.array([math.cos(a), math.sin(a), 0.0]) * 0.75 for a in np.arange(8) * math.pi / 4]
    ring = [np.round(p * 16) / 16 for p in ring]
    positions = np.array([centre] + ring)
    faces = [[0, 1 + k, 1 + (k + 1) % 8] for k in range(8)]
    counts = np.zeros((32, 32), dtype=int)
    for face in faces:
        sc = scene([mesh(positions, [face])], [lambert()], camera=ortho_camera((32, 32), height=2.0))
        counts += render_raster(sc).face_id >= 0
    together = render_raster(scene([mesh(positions, faces)], [lambert()], camera=ortho_camera((32, 32))))
    assert counts.max() == 1
    assert np.array_equal(counts == 1, together.face_id >= 0)
    # the same with a quad split along its diagonal, both windings seen
    for winding in ([[0, 1, 2], [0, 2, 3]], [[0, 2, 1], [0, 3, 2]]):
        p = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]])
        cover = sum(
            render_raster(scene([mesh(p, [f])], [lambert(0.5, two_sided=True)])).face_id >= 0 for f in winding
        )
        assert cover.max() == 1 and cover.sum() == 16 * 16


def _test_scene(spp=1, cull=False):
    s = trimesh.creation.icosphere(subdivisions=2, radius=0.8)
    sphere = mesh(s.vertices + [0.2, 0.1, 0.0], s.faces, normals=s.vertex_normals)
    floor = mesh([[-4, -0.8, 4.5], [4, -0.8, 4.5], [0, -0.8, -8.0]], [[0, 1, 2]], normals=[[0, 1, 0]] * 3)
    cam = persp_camera((24, 20), position=(0.0, 0.4, 4.0), look_at=(0, 0, 0), fov_y=50, near=0.3)
    lights = [Light("point", np.full(3, 10.0), position=np.array([1.0, 3.0, 3.0]))]
    return scene([sphere, floor], [lambert(0.6)], lights, camera=cam, spp=spp, cull_backfaces=cull)


@pytest.mark.parametrize("spp, cull", [(1, False), (4, True), (2, False)])
def test_fast_rasterizer_matches_the_numpy_reference(spp, cull):
    sc = _test_scene(spp, cull)
    fast = render_raster(sc).fragments
    ref = reference_fragments(sc)
    assert fast.face_id.shape == ref.face_id.shape
    agree = fast.face_id == ref.face_id
    assert agree.mean() == 1.0
    hit = ref.face_id >= 0
    np.testing.assert_allclose(fast.bary[hit], ref.bary[hit], atol=1e-9)
    np.testing.assert_allclose(fast.depth[hit], ref.depth[hit], atol=1e-12)


def test_backface_culling_changes_nothing_on_a_closed_mesh_and_removes_a_back_facing_triangle():
    light = Light("point", np.full(3, 20.0), position=np.array([2.0, 3.0, 4.0]))
    sc = scene([_sphere(2)], [lambert(0.7)], [light], camera=persp_camera((32, 32)))
    np.testing.assert_array_equal(
        render_raster(sc).image, render_raster(with_render(sc, cull_backfaces=True)).image
    )
    back = mesh([[-1, -1, 0], [0, 1, 0], [1, -1, 0]], [[0, 1, 2]])  # clockwise seen from +z
    assert (render_raster(scene([back], [lambert()])).face_id >= 0).any()
    assert not (render_raster(scene([back], [lambert()], cull_backfaces=True)).face_id >= 0).any()


def test_one_sided_back_faces_are_black_two_sided_ones_are_lit_like_the_front():
    light_front = directional([0, 0, -1.0], irradiance=math.pi)
    light_back = directional([0, 0, 1.0], irradiance=math.pi)
    back_quad = mesh([[-0.5, -0.5, 0], [-0.5, 0.5, 0], [0.5, 0.5, 0], [0.5, -0.5, 0]], [[0, 1, 2], [0, 2, 3]])
    one = render_raster(scene([back_quad], [lambert(0.5)], [light_front, light_back]))
    assert (one.face_id >= 0).sum() == 256 and one.image.max() == 0.0
    two = render_raster(scene([back_quad], [lambert(0.5, two_sided=True)], [light_front]))
    np.testing.assert_allclose(two.image[two.face_id >= 0], 0.5, rtol=1e-5)
    np.testing.assert_allclose(two.normal[two.face_id >= 0][:, 2], 1.0, rtol=1e-6)


def test_emissive_surfaces_are_seen_but_light_nothing():
    lamp = quad(z=0.5, half=0.25, material=1)
    floor = quad(z=0.0, half=1.0, material=0)
    mats = [
        lambert(0.8),
        Material("lamp", from_spec({"brdf": "lambert", "albedo": 0.0}), emission=np.full(3, 7.0)),
    ]
    r = render_raster(scene([floor, lamp], mats))
    lamp_pixels = r.face_id >= 2
    assert lamp_pixels.sum() == 8 * 8
    np.testing.assert_allclose(r.image[lamp_pixels], 7.0)
    assert np.all(r.image[(r.face_id >= 0) & ~lamp_pixels] == 0.0)


def test_shadows_block_a_directional_light():
    floor = quad(z=0.0, half=1.0)
    blocker = quad(z=0.5, half=0.25)
    light = directional([0, 0, -1.0], irradiance=math.pi)
    lights = [light, Light("ambient", np.full(3, 0.1))]
    sc = scene(
        [floor, blocker],
        [lambert(0.5)],
        lights,
        shadows=True,
        camera=ortho_camera((32, 32), 2.0, position=(0.0, 3.0, 5.0)),
    )
    r = render_raster(sc)
    lit = render_raster(with_render(sc, shadows=False))
    floor_px = r.face_id < 2
    floor_px &= r.face_id >= 0
    shadowed = floor_px & (r.image[..., 0] < 0.2)
    assert shadowed.sum() > 20
    np.testing.assert_allclose(r.image[shadowed], 0.05, rtol=1e-5)  # ambient only: albedo * La
    assert np.all(lit.image[shadowed] > 0.5)
    unshadowed = floor_px & ~shadowed
    np.testing.assert_allclose(r.image[unshadowed], lit.image[unshadowed])


def test_supersampling_box_filters_partial_coverage():
    # a square edge through the middle of pixel column 20: x = 20.5 px -> (20.5 / 32) * 2 - 1 in metres
    edge = (20.5 / 32) * 2 - 1
    p = [[-1.5, -1.5, 0], [edge, -1.5, 0], [edge, 1.5, 0], [-1.5, 1.5, 0]]
    sq = mesh(p, [[0, 1, 2], [0, 2, 3]])
    sc = scene([sq], [lambert(0.5)], [directional([0, 0, -1.0], irradiance=math.pi)], spp=4)
    r = render_raster(sc)
    np.testing.assert_allclose(r.image[:, 20, 0], 0.25, rtol=1e-5)
    np.testing.assert_allclose(r.image[:, 19, 0], 0.5, rtol=1e-5)
    assert np.all(r.image[:, 21, 0] == 0)


def test_orthographic_projection_places_a_triangle_where_expected_with_the_fill_rule():
    tri = mesh([[0.25, 0.25, 0], [0.75, 0.25, 0], [0.25, 0.75, 0]], [[0, 1, 2]])
    r = render_raster(scene([tri], [lambert()], camera=ortho_camera((40, 20), height=2.0)))
    rows, cols = np.nonzero(r.face_id >= 0)
    # x in [0.25, 0.75] m of a 4 m wide view -> columns 22.5..27.5; y in [0.25, 0.75] of 2 m -> rows 2.5..7.5.
    # Row 7's centres lie on the bottom edge (not a top edge: excluded); column 22's on the left edge (kept).
    assert (cols.min(), rows.min(), rows.max()) == (22, 3, 6)
    assert np.array_equal(cols[rows == 6], [22, 23, 24, 25])  # column 26: on the hypotenuse


def test_perspective_projection_maps_the_field_of_view_to_the_image_height():
    # a quad at distance 4 exactly as tall as the vertical field of view fills all rows
    half = 4.0 * math.tan(math.radians(20.0))
    sc = scene([quad(half=half)], [lambert()], camera=persp_camera((16, 16), position=(0, 0, 4.0), fov_y=40))
    assert np.all(render_raster(sc).face_id >= 0)
    sc = scene(
        [quad(half=0.9 * half)], [lambert()], camera=persp_camera((16, 16), position=(0, 0, 4.0), fov_y=40)
    )
    covered = render_raster(sc).face_id >= 0
    assert covered[1:-1, 1:-1].all() and not covered[0].any() and not covered[:, 0].any()


def test_memory_is_checked_before_allocating():
    sc = scene([quad()], [lambert()], camera=ortho_camera((200000, 200000)), spp=16)
    with pytest.raises(ShadelabError, match=r"200000x200000 with spp=16 needs \d+ bytes"):
        render_raster(sc)


@pytest.mark.parametrize("bad, match", [({"shading": "smooth"}, "shading"), ({"spp": 0}, "spp")])
def test_bad_settings_are_refused(bad, match):
    with pytest.raises(ShadelabError, match=match):
        render_raster(scene([quad()], [lambert()], **bad))


@pytest.mark.parametrize("mode", MODES)
def test_fast_shading_matches_the_plain_reference(mode):
    s = trimesh.creation.icosphere(subdivisions=1, radius=0.9)
    sphere = mesh(s.vertices, s.faces, normals=s.vertex_normals, material=0)
    card = mesh(
        [[-1.2, -1, -0.5], [-0.2, -1, -0.5], [-0.7, 0.2, 0.3]], [[0, 2, 1]], material=1
    )  # seen from behind
    mats = [
        Material(
            "plastic", from_spec({"brdf": "blinn-phong", "kd": [0.5, 0.3, 0.2], "ks": 0.4, "exponent": 30.0})
        ),
        Material(
            "card",
            from_spec({"brdf": "phong", "kd": 0.6, "ks": 0.2, "exponent": 10.0}),
            two_sided=True,
            emission=np.array([0.1, 0.0, 0.0]),
        ),
    ]
    lights = [
        Light("point", np.full(3, 8.0), position=np.array([1.5, 2.0, 3.0])),
        directional([0.3, -1.0, -0.6], irradiance=0.7),
        Light("ambient", np.array([0.05, 0.06, 0.07])),
    ]
    sc = scene(
        [sphere, card], mats, lights, camera=persp_camera((20, 20), position=(0.3, 0.2, 3.5)), shading=mode
    )
    from shadelab.raster.reference import reference_shade

    r = render_raster(sc)
    expected = reference_shade(sc, r.fragments)
    assert (r.face_id == 80).any()  # the card (face 80, after the sphere's 80) is visible
    np.testing.assert_allclose(r.image, expected, rtol=1e-4, atol=1e-6)


def _lighting(sc):
    from shadelab.raster.geometry import raster_inputs
    from shadelab.raster.pipeline import lighting_inputs, lighting_stage, surface_arrays
    from shadelab.raster.shadows import empty_occluder

    r = render_raster(sc)
    inputs = raster_inputs(sc)
    surf, env = surface_arrays(inputs.merged), lighting_inputs(inputs, sc, empty_occluder())
    return r, lighting_stage(inputs, r.fragments, sc, surf, env)


def test_gouraud_lights_each_vertex_material_pair_once_and_blends_those_colours():
    # two triangles of different materials share the edge 1-2: 4 vertices, 6 (vertex, material) points
    p = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [-1.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    n = np.array([[-0.4, -0.3, 1.0], [0.5, -0.2, 1.0], [-0.1, 0.6, 1.0], [0.3, 0.3, 1.0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    faces = np.array([[0, 1, 2], [2, 1, 3]])
    m = mesh(p, faces, normals=n)
    m = dataclasses.replace(m, face_material=np.array([0, 1], dtype=np.int32))
    light_pos = np.array([0.4, 0.7, 2.0])
    light = Light("point", np.full(3, 3.0), position=light_pos)
    cam = persp_camera((40, 40), position=(0.2, 0.1, 4.0), look_at=(0, 0, 0))
    sc = scene([m], [lambert(0.8), lambert(0.3)], [light], camera=cam, shading="gouraud")
    r, lighting = _lighting(sc)
    assert lighting.evaluations == 6
    to_light = light_pos - p
    d2 = (to_light**2).sum(axis=1)
    irradiance = 3.0 / d2 * np.maximum((n * to_light).sum(axis=1) / np.sqrt(d2), 0.0)
    for f, albedo in ((0, 0.8), (1, 0.3)):
        covered = r.face_id == f
        assert covered.sum() > 100
        colours = lighting.front_light[lighting.corner_point[f], 1]
        np.testing.assert_allclose(colours, albedo / math.pi * irradiance[faces[f]], rtol=1e-6)
        b = r.fragments.bary[covered]
        weights = np.c_[1.0 - b.sum(axis=1), b]
        np.testing.assert_allclose(r.image[covered][:, 1], weights @ colours, rtol=1e-5)


def test_flat_shading_lights_each_visible_face_once():
    light = Light("point", np.full(3, 20.0), position=np.array([2.0, 3.0, 4.0]))
    sc = scene([_sphere(1)], [lambert(0.7)], [light], camera=persp_camera((48, 48)), shading="flat")
    r, lighting = _lighting(sc)
    visible = np.unique(r.face_id[r.face_id >= 0])
    assert 0 < lighting.evaluations == len(visible) < 80
    for f in visible:
        np.testing.assert_allclose(r.image[r.face_id == f][:, 0], lighting.face_light[f, 0], rtol=1e-6)


@pytest.mark.parametrize("cull_backfaces", [False, True])
def test_fused_triangle_setup_matches_the_stepwise_stages(cull_backfaces):
    from shadelab.raster.geometry import merged_geometry
    from shadelab.raster.pipeline import screen_stage, screen_stage_stepwise

    # a floor reaching behind the camera (near-plane clipping), far off screen (guard band) and a sphere
    floor = mesh([[-9e4, -1, 10], [9e4, -1, 10], [9e4, -1, -30], [-9e4, -1, -30]], [[0, 1, 2], [0, 2, 3]])
    s = trimesh.creation.icosphere(subdivisions=2)
    sphere = mesh(s.vertices, s.faces, normals=s.vertex_normals)
    sc = scene([floor, sphere], [lambert(0.5)], camera=persp_camera((48, 40), near=0.1))
    sc = with_render(sc, cull_backfaces=cull_backfaces)
    geom = merged_geometry(sc)
    fused, stepwise = screen_stage(geom, sc, 48, 40), screen_stage_stepwise(geom, sc, 48, 40)
    assert len(fused.clipped_face) > 0 and fused.alive.sum() > 100
    for name in ("screen", "clipped_screen", "clipped_weights", "clipped_face", "alive", "bounds"):
        np.testing.assert_array_equal(getattr(fused, name), getattr(stepwise, name), err_msg=name)


def test_span_start_agrees_with_testing_every_sample():
    from shadelab.raster.rasterize import EDGE_STEP, span_start

    rng = np.random.default_rng(7)
    for _ in range(3000):
        # exact edge values: multiples of EDGE_STEP, as the snapped screen coordinates give
        e = float(rng.integers(-(2**24), 2**20)) * EDGE_STEP
        step = float(rng.integers(-(2**18), 2**18)) / 256.0
        bias = float(rng.choice([0.0, EDGE_STEP]))
        n_max = int(rng.integers(0, 64))
        passing = [n for n in range(n_max + 1) if e + n * step >= bias]
        expected = passing[0] if passing else n_max + 1
        assert span_start(e, step, bias, n_max) == expected, (e, step, bias, n_max)


@pytest.mark.parametrize("mode", ["gouraud", "phong"])
def test_normals_facing_away_from_the_viewer_are_still_lit(mode):
    """Near a silhouette an interpolated normal can face away from the viewer while its face faces it.
    The local model L = kd E cos still lights it from a light on the face's side (a BRDF alone would
    give 0: black notches)."""
    n = np.array([0.0, 0.6, -0.8])  # tilted away from the camera on +z, toward the light
    q = quad(uvs=False)
    q = dataclasses.replace(q, normals=np.tile(n, (4, 1)))
    toward_light = np.array([0.0, 0.96, 0.28])  # in front of the face (z > 0), n . wi = 0.352
    sc = scene([q], [lambert(0.5)], [directional(-toward_light, irradiance=2.0)], shading=mode)
    image = render_raster(sc).image
    np.testing.assert_allclose(image[16, 16], 0.5 / np.pi * 2.0 * 0.352, rtol=1e-5)


@pytest.mark.parametrize(
    "spec",
    [
        {"brdf": "blinn-phong", "kd": [0.5, 0.3, 0.2], "ks": 0.4, "exponent": 30.0},
        {"brdf": "microfacet", "distribution": "ggx", "alpha": 0.3},  # the deepest chain of inlined callees
    ],
    ids=["blinn-phong", "ggx"],
)
def test_the_shading_kernel_compiled_for_the_model_matches_the_generic_one(monkeypatch, spec):
    """One material in PHONG shading: the variant of shade_samples compiled for the model (whose BRDF
    loop LLVM vectorises) compiles and gives the generic kernel's image to rounding. shade_kernel picks a
    variant only for frames of FIXED_MIN_SAMPLES samples or more, of one material, in PHONG shading."""
    from shadelab.brdf import specialize
    from shadelab.brdf.batch import fixed_ids
    from shadelab.raster import shading

    s = trimesh.creation.icosphere(subdivisions=2, radius=0.9)
    sphere = mesh(s.vertices, s.faces, normals=s.vertex_normals, material=0)
    lights = [
        Light("point", np.full(3, 8.0), position=np.array([1.5, 2.0, 3.0])),
        Light("ambient", np.array([0.05, 0.06, 0.07])),
    ]
    camera = persp_camera((48, 40), position=(0.3, 0.2, 3.5))
    sc = scene([sphere], [Material("plastic", from_spec(spec))], lights, camera=camera, shading="phong")
    records = np.asarray([from_spec(spec).record])
    assert shading.shade_kernel(shading.PHONG, records, 48 * 40) is shading.shade_samples
    generic = render_raster(sc).image
    monkeypatch.setattr(shading, "FIXED_MIN_SAMPLES", 0)
    kernel = shading.shade_kernel(shading.PHONG, records, 48 * 40)
    assert kernel is specialize.variant(shading.shade_samples, np.float64, fixed_ids(records[0]))
    assert shading.shade_kernel(shading.GOURAUD, records, 48 * 40) is shading.shade_samples
    two = np.concatenate([records, records])
    assert shading.shade_kernel(shading.PHONG, two, 48 * 40) is shading.shade_samples
    fixed = render_raster(sc).image
    assert (generic > 0.01).mean() > 0.3
    np.testing.assert_allclose(fixed, generic, rtol=1e-6, atol=1e-9)


def test_phong_runs_light_as_the_per_sample_path_does():
    """PHONG lights untextured samples in runs (shading.light_run) and textured ones one by one
    (local_illumination). A 1 x 1 white texture changes nothing else, so the two paths must agree, here
    with shadows, a one-sided material seen from inside (black), a two-sided one seen from behind (normal
    flipped) and smooth glass (normal kept)."""
    s = trimesh.creation.icosphere(subdivisions=2, radius=0.9)
    uv = np.zeros((len(s.vertices), 2))
    sphere = mesh(s.vertices, s.faces[: len(s.faces) // 2], normals=s.vertex_normals, uvs=uv, material=0)
    card = mesh(
        [[-1.2, -1, -0.5], [-0.2, -1, -0.5], [-0.7, 0.2, 0.3]], [[0, 2, 1]], uvs=np.zeros((3, 2)), material=1
    )
    glass = mesh(
        [[0.3, -1, 0.8], [1.3, -1, 0.8], [0.8, 0.2, 0.2]], [[0, 2, 1]], uvs=np.zeros((3, 2)), material=2
    )
    specs = [
        ({"brdf": "blinn-phong", "kd": [0.5, 0.3, 0.2], "ks": 0.4, "exponent": 30.0}, False),
        ({"brdf": "phong", "kd": 0.6, "ks": 0.2, "exponent": 10.0}, True),
        ({"brdf": "dielectric", "eta": 1.5}, True),
    ]
    lights = [
        Light("point", np.full(3, 8.0), position=np.array([1.5, 2.0, 3.0])),
        directional([0.3, -1.0, -0.6], irradiance=0.7),
        Light("ambient", np.array([0.05, 0.06, 0.07])),
    ]
    camera = persp_camera((40, 32), position=(0.3, 0.2, 3.5))
    images = []
    for texture in (None, np.ones((1, 1, 3), np.float32)):
        mats = [
            Material(f"m{k}", from_spec(spec), two_sided=two, texture=texture)
            for k, (spec, two) in enumerate(specs)
        ]
        sc = scene([sphere, card, glass], mats, lights, camera=camera, shading="phong", shadows=True)
        images.append(render_raster(sc).image)
    assert (images[0] > 0.01).mean() > 0.2
    np.testing.assert_allclose(images[0], images[1], rtol=1e-6, atol=1e-9)


def test_a_camera_inside_the_cornell_box_sees_the_walls(tmp_path):
    import shutil
    from pathlib import Path

    from shadelab.scene import load_scene

    box = tmp_path / "box"
    shutil.copytree(Path(__file__).resolve().parents[1] / "examples" / "scenes" / "cornell-box", box)
    text = (
        (box / "scene.toml").read_text().replace("position = [0.0, 0.0, 3.9]", "position = [0.3, -0.2, 0.2]")
    )
    text = text.replace("fov_y = 39.3077", "fov_y = 90").replace(
        "resolution = [256, 256]", "resolution = [32, 32]"
    )
    text = text.replace(
        "[render]", '[[lights]]\ntype = "point"\nposition = [0.0, 0.5, 0.0]\nintensity = 2.0\n\n[render]'
    )
    (box / "inside.toml").write_text(text)
    image = render_raster(with_render(load_scene(box / "inside.toml"), integrator="raster", spp=1)).image
    assert (image.max(axis=2) > 0).mean() > 0.9  # every direction from inside the box meets a lit wall


def test_shadow_occluder_is_built_once_per_geometry(monkeypatch):
    """A second frame of the same meshes (another camera) reuses the shadow rays' BVH; new meshes get
    their own."""
    from pathlib import Path

    import shadelab
    from shadelab.api import with_overrides
    from shadelab.raster import pipeline

    spheres = Path(__file__).resolve().parents[1] / "examples" / "scenes" / "shading-modes" / "scene.toml"
    built = []
    real = pipeline.build_occluder
    monkeypatch.setattr(pipeline, "build_occluder", lambda p, f: built.append(len(f)) or real(p, f))
    scene = with_overrides(shadelab.load_scene(spheres), width=32, height=32, shadows=True)
    first = shadelab.render(scene)
    moved = dataclasses.replace(
        scene, camera=dataclasses.replace(scene.camera, fov_y=scene.camera.fov_y * 0.8)
    )
    shadelab.render(moved)
    assert len(built) == 1
    assert np.array_equal(shadelab.render(scene), first)
    other = dataclasses.replace(scene, meshes=tuple(dataclasses.replace(m) for m in scene.meshes))
    shadelab.render(other)
    assert len(built) == 2
