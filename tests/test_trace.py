"""Whitted and path tracing against closed forms (furnaces, Snell's law, mirrors) and against a
high-sample reference of the Cornell box; determinism across thread counts.

Tolerances are statistical: the integrator's own per-pixel variance (TraceResult.variance) gives
the standard error of every mean compared, and estimates must fall within a few of them.
"""

import dataclasses
import math
from pathlib import Path

import numba
import numpy as np
import pytest
import trimesh

from shadelab.api import render_outputs, with_overrides
from shadelab.brdf import from_spec
from shadelab.errors import ShadelabError
from shadelab.scene import load_scene
from shadelab.scene.types import Camera, Light, Material, Mesh, RenderSettings, Scene
from shadelab.trace import render_trace

HERE = Path(__file__).resolve().parent
CORNELL = HERE / "data" / "trace" / "cornell-box" / "scene.toml"
CORNELL_REFERENCE = HERE / "data" / "trace" / "cornell-32x32-8192spp.npy"


def standard_error_of_mean(result) -> float:
    """Standard error of the image mean (all pixels, all channels) from the per-pixel variances.

    The three channels of a pixel come from the same paths (in a grey scene they are the same numbers),
    so they are taken as fully correlated: a pixel's channel mean has the mean of the three standard
    errors (counting them as independent understated the error by sqrt(3) in grey scenes)."""
    per_pixel = np.sqrt(result.variance.astype(np.float64)).mean(axis=-1)
    return float(math.sqrt((per_pixel**2).sum()) / per_pixel.size)


def inside_sphere(rho, emission, max_depth, spp=8, resolution=16, lights=(), subdivisions=3, **render_kw):
    """A camera at the centre of a unit icosphere whose faces (and normals) point inward."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    positions = np.asarray(sphere.vertices, float)
    faces = np.asarray(sphere.faces)[:, ::-1].copy()  # counter-clockwise seen from inside
    mesh = Mesh("sphere", positions, -positions, faces, np.zeros(len(faces), np.int32))
    material = Material("wall", from_spec({"brdf": "lambert", "albedo": rho}), emission=np.full(3, emission))
    camera = Camera(
        np.zeros(3),
        np.array([1.0, 0.2, 0.1]),
        np.array([0.0, 0.0, 1.0]),
        fov_y=70.0,
        resolution=(resolution, resolution),
    )
    render = RenderSettings(integrator="path", spp=spp, max_depth=max_depth, **render_kw)
    return Scene(camera, (material,), (mesh,), lights=tuple(lights), render=render)


def cornell(resolution=32, spp=16, **render_kw):
    scene = load_scene(str(CORNELL))
    return with_overrides(scene, resolution=(resolution, resolution), spp=spp, **render_kw)


@pytest.mark.parametrize("max_depth", [1, 2, 3, 6, -1])
def test_emitting_furnace_converges_to_geometric_series(max_depth):
    rho, le = 0.5, 1.0
    result = render_trace(inside_sphere(rho, le, max_depth, spp=16), aux=True)
    if max_depth > 0:
        expected = le * (1 - rho**max_depth) / (1 - rho)
    else:
        expected = le / (1 - rho)
    sigma = standard_error_of_mean(result)
    assert result.spp == 16
    assert abs(result.image.mean() - expected) < 5 * sigma + 1e-6
    if max_depth == 1:
        np.testing.assert_allclose(result.image, le, rtol=1e-6)


def test_point_light_at_the_centre_of_a_sphere_gives_radiance_one():
    # E = I / r^2 = pi on the wall, L = rho / pi (E + pi L) => L = rho / (1 - rho) = 1 for rho = 1/2
    light = Light("point", np.full(3, math.pi), position=np.zeros(3))
    result = render_trace(inside_sphere(0.5, 0.0, -1, spp=32, lights=[light], subdivisions=4), aux=True)
    sigma = standard_error_of_mean(result)
    assert abs(result.image.mean() - 1.0) < 5 * sigma + 0.01  # 0.01: the polygonal sphere is not round


def test_back_faces_are_black_unless_two_sided():
    # the same sphere seen from inside with its faces pointing outward: nothing emits or reflects
    scene = inside_sphere(0.5, 1.0, 3, spp=2)
    mesh = scene.meshes[0]
    flipped = dataclasses.replace(mesh, faces=mesh.faces[:, ::-1].copy(), normals=-mesh.normals)
    outward = dataclasses.replace(scene, meshes=(flipped,))
    assert render_trace(outward).image.max() == 0.0
    two_sided = dataclasses.replace(
        outward, materials=(dataclasses.replace(scene.materials[0], two_sided=True),)
    )
    result = render_trace(two_sided, aux=True)
    assert abs(result.image.mean() - 1.75) < 5 * standard_error_of_mean(result)


@pytest.fixture(scope="module")
def cornell_reference():
    if not CORNELL_REFERENCE.exists():
        pytest.skip(f"{CORNELL_REFERENCE} missing (make it with benchmarks/path.py --make-test-reference)")
    return np.load(CORNELL_REFERENCE)


def test_cornell_box_is_unbiased_and_noise_falls_as_one_over_sqrt_spp(cornell_reference):
    ref = cornell_reference.astype(np.float64)
    # the few pixels on the light's edge (0 or 18 W/(sr m^2) by coverage) would dominate the RMSE;
    # the other ~1000 pixels measure the noise of the light transport itself
    transport = ref.max(axis=-1) < 1.0
    rmse = {}
    for spp in (4, 64):  # independent samples: the Monte Carlo rate (stratified ones converge faster)
        result = render_trace(cornell(spp=spp, seed=11, sampler="independent"), aux=True)
        sigma = standard_error_of_mean(result)
        assert abs(result.image.mean() - ref.mean()) < 5 * sigma
        rmse[spp] = float(np.sqrt(np.mean(((result.image - ref) ** 2)[transport])))
    # RMSE^2 = sigma^2 / spp (+ the reference's own sigma^2 / 8192)
    expected_ratio = math.sqrt((1 / 4 + 1 / 8192) / (1 / 64 + 1 / 8192))
    assert 0.85 * expected_ratio < rmse[4] / rmse[64] < 1.15 * expected_ratio


def test_stratified_sampler_is_unbiased_and_less_noisy_than_independent(cornell_reference):
    ref = cornell_reference.astype(np.float64)
    transport = ref.max(axis=-1) < 1.0
    rmse = {}
    for sampler in ("independent", "stratified"):
        result = render_trace(cornell(spp=64, seed=11, sampler=sampler), aux=True)
        # the per-pixel sample variance overstates a stratified mean's error: a conservative bound
        assert abs(result.image.mean() - ref.mean()) < 5 * standard_error_of_mean(result)
        assert np.abs(block_z_scores(result, ref, 2)).max() < 5
        rmse[sampler] = float(np.sqrt(np.mean(((result.image - ref) ** 2)[transport])))
    # 0.80 here; at 256 x 256 (benchmarks/path.py) 0.42
    assert rmse["stratified"] < 0.9 * rmse["independent"]


def test_bad_sampler_is_a_shadelab_error():
    message = r"\[render\] sampler = 'sobol': expected one of stratified, independent"
    with pytest.raises(ShadelabError, match=message):
        cornell(spp=1, sampler="sobol")  # shadelab.render's overrides
    scene = cornell(spp=1)
    with pytest.raises(ShadelabError, match=message):
        render_trace(dataclasses.replace(scene, render=dataclasses.replace(scene.render, sampler="sobol")))


def test_sample_counts_the_sampler_cannot_index_are_refused():
    scene = cornell(spp=1)
    for spp in (0, 2**32 + 1):
        bad = dataclasses.replace(scene, render=dataclasses.replace(scene.render, spp=spp))
        with pytest.raises(
            ShadelabError, match=rf"\[render\] spp = {spp}: expected an integer from 1 to 4294967296"
        ):
            render_trace(bad)


def block_z_scores(result, ref, blocks):
    """z-scores (blocks, blocks, 3) of block means of ``result`` against the reference image."""
    h = result.image.shape[0] // blocks
    mean = result.image.astype(np.float64).reshape(blocks, h, blocks, h, 3).mean(axis=(1, 3))
    var = result.variance.astype(np.float64).reshape(blocks, h, blocks, h, 3).sum(axis=(1, 3)) / h**4
    ref_mean = ref.reshape(blocks, h, blocks, h, 3).mean(axis=(1, 3))
    var *= 1 + result.spp / 8192  # the reference's own noise
    return (mean - ref_mean) / np.sqrt(var + 1e-300)


@pytest.mark.parametrize("strategy", ["light", "brdf", "mis"])
def test_light_brdf_and_mis_sampling_converge_to_the_same_image(strategy, cornell_reference):
    ref = cornell_reference.astype(np.float64)
    result = render_trace(cornell(spp=128, seed=5), strategy=strategy, aux=True)
    assert abs(result.image.mean() - ref.mean()) < 5 * standard_error_of_mean(result)
    assert np.abs(block_z_scores(result, ref, 2)).max() < 5  # image quadrants
    if strategy != "brdf":
        # BRDF sampling alone finds the small light too rarely for 4 x 4 pixel blocks to be Gaussian
        assert np.abs(block_z_scores(result, ref, 8)).max() < 5.5


def test_mis_is_as_good_as_the_better_strategy():
    # on diffuse walls light sampling is nearly optimal and MIS must not lose to it; BRDF sampling
    # alone rarely finds the small light
    noise = {
        s: float(render_trace(cornell(spp=8, seed=2), strategy=s, aux=True).variance.mean())
        for s in ("light", "brdf", "mis")
    }
    assert noise["mis"] < 1.05 * noise["light"]
    assert noise["mis"] < 0.5 * noise["brdf"]


def test_same_seed_gives_identical_bits_with_one_and_two_threads():
    scene = cornell(resolution=16, spp=3, seed=7)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = render_trace(scene, aux=True)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = render_trace(scene, aux=True)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(one.image, two.image)
    np.testing.assert_array_equal(one.variance, two.variance)
    other_seed = render_trace(dataclasses.replace(scene, render=dataclasses.replace(scene.render, seed=8)))
    assert not np.array_equal(one.image, other_seed.image)


def test_auxiliary_buffers_only_on_request_and_the_image_is_the_same_either_way():
    scene = cornell(resolution=16, spp=4, seed=3)
    plain = render_trace(scene)
    assert plain.variance is None and plain.albedo is None and plain.normal is None
    full = render_trace(scene, aux=True)
    np.testing.assert_array_equal(plain.image, full.image)
    assert full.variance.shape == full.albedo.shape == full.normal.shape == (16, 16, 3)
    # every pixel sees a diffuse wall, box or the light: albedos are reflectances; a pixel inside one
    # face has its unit normal, one across an edge the mean of two or more (shorter)
    assert 0.0 < full.albedo.min() and full.albedo.max() < 1.0
    length = np.linalg.norm(full.normal, axis=-1)
    assert length.max() < 1.0 + 1e-6 and np.mean(np.abs(length - 1.0) < 1e-6) > 0.4
    assert render_outputs(scene, aux=True).albedo is not None
    assert render_outputs(scene).albedo is None


def test_keyboard_interrupt_returns_the_samples_so_far(monkeypatch):
    from shadelab.trace import render as render_module

    calls = {"n": 0}
    original = render_module.render_pass

    def interrupted_after_one_pass(*args):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return original(*args)

    monkeypatch.setattr(render_module, "render_pass", interrupted_after_one_pass)
    result = render_trace(cornell(resolution=8, spp=1000))
    assert result.interrupted and result.spp == 1
    assert result.image.shape == (8, 8, 3) and result.image.mean() > 0


def test_pass_sizes_fill_half_a_second_and_leave_no_small_last_pass():
    from shadelab.trace.render import MAX_PASS_SPP, next_pass_size

    assert next_pass_size(1, 0.02, 63) == 25  # 0.5 s at 20 ms per sample
    assert next_pass_size(25, 0.5, 36) == 36  # 25 more would leave 11 < 25 / 2: take all
    assert next_pass_size(25, 0.5, 38) == 25  # leaves 13 for a last pass
    assert next_pass_size(1, 1e-9, 10_000) == MAX_PASS_SPP
    assert next_pass_size(1, 5.0, 100) == 1  # slow scenes: one sample per pass
    assert next_pass_size(4, 0.1, 3) == 3  # never past the end


def test_threads_take_every_row_once_from_the_shared_counter():
    from shadelab.brdf.jit import PARALLEL_JIT
    from shadelab.trace.rows import fetch_add, take_row

    @numba.njit(**{**PARALLEL_JIT, "cache": False})
    def take_all(threads, count, counters):
        seen = np.zeros(count, np.int64)
        for _ in numba.prange(threads):
            k = take_row(counters, 1, count)
            while k >= 0:
                seen[k] += 1
                k = take_row(counters, 1, count)
        return seen

    for threads in (1, 2, 4):
        counters = np.array([7, 0, 9], np.int64)
        np.testing.assert_array_equal(take_all(threads, 1000, counters), np.ones(1000, np.int64))
        # every thread's last call also counts: 1000 rows taken, then one refusal per thread
        assert counters.tolist() == [7, 1000 + threads, 9]

    @numba.njit(cache=False)
    def add_twice(counters):
        return fetch_add(counters, 0, 5), fetch_add(counters, 0, -2)

    counters = np.array([10], np.int64)
    assert add_twice(counters) == (10, 15) and counters[0] == 13


def plane(name, corners, material):
    """A quad from 4 corners (counter-clockwise seen from the front) with flat normals."""
    p = np.asarray(corners, float)
    n = np.cross(p[1] - p[0], p[2] - p[0])
    n = np.tile(n / np.linalg.norm(n), (4, 1))
    return Mesh(name, p, n, np.array([[0, 1, 2], [0, 2, 3]]), np.full(2, material, np.int32))


def test_whitted_mirror_shows_the_lit_plane():
    # camera looks down -z at a 45 degree mirror that sends its view to +x, onto a diffuse wall at x = 2
    rho, intensity = 0.6, 3.0
    mirror = plane("mirror", [[-0.5, -0.5, -0.5], [0.5, -0.5, -1.5], [0.5, 0.5, -1.5], [-0.5, 0.5, -0.5]], 0)
    wall = plane("wall", [[2, -3, 2], [2, 3, 2], [2, 3, -4], [2, -3, -4]], 1)
    materials = (
        Material("mirror", from_spec({"brdf": "mirror"})),
        Material("wall", from_spec({"brdf": "lambert", "albedo": rho})),
    )
    light = Light("point", np.full(3, intensity), position=np.array([1.0, 0.0, -1.0]))
    camera = Camera(
        np.zeros(3), np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]), fov_y=10.0, resolution=(9, 9)
    )
    scene = Scene(
        camera,
        materials,
        (mirror, wall),
        lights=(light,),
        render=RenderSettings(integrator="whitted", spp=4, max_depth=4),
    )
    image = render_trace(scene).image
    # the centre pixel sees the wall point (2, 0, -1), 1 m straight in front of the light
    expected = rho / math.pi * intensity
    np.testing.assert_allclose(image[4, 4], expected, rtol=0.02)
    without_mirror = dataclasses.replace(scene, meshes=(wall,))
    assert render_trace(without_mirror).image.max() == 0.0


def test_whitted_glass_slab_shifts_a_background_edge_as_snell_says():
    eta, thickness, tilt = 1.5, 1.0, math.radians(40.0)
    slab = trimesh.creation.box(extents=(10.0, 10.0, thickness))
    slab.apply_transform(trimesh.transformations.rotation_matrix(tilt, [0, 1, 0]))
    slab.apply_translation([0.0, 0.0, -2.0])
    glass = Mesh(
        "slab",
        np.asarray(slab.vertices),
        np.asarray(slab.vertex_normals),
        np.asarray(slab.faces),
        np.zeros(len(slab.faces), np.int32),
    )
    # glass: use face normals (a box's vertex normals are averaged across the edges)
    glass = dataclasses.replace(glass, normals=np.zeros_like(glass.positions))
    light_half = plane("emitter", [[-10, -10, -5], [0, -10, -5], [0, 10, -5], [-10, 10, -5]], 1)
    materials = (
        Material("glass", from_spec({"brdf": "dielectric", "eta": eta})),
        Material("emitter", from_spec({"brdf": "lambert", "albedo": 0.0}), emission=np.ones(3)),
    )
    width_m, width_px = 2.0, 128
    camera = Camera(
        np.array([0.0, 0.0, 1.0]),
        np.zeros(3),
        np.array([0.0, 1.0, 0.0]),
        projection="orthographic",
        ortho_height=width_m / 8,
        resolution=(width_px, 16),
    )
    render = RenderSettings(integrator="whitted", spp=64, max_depth=8)

    def edge_x(meshes):
        image = render_trace(Scene(camera, materials, meshes, render=render)).image[..., 0].astype(float)
        level = image[:, :8].mean()  # radiance well left of the edge
        bright = image.mean() / level  # fraction of the width left of the edge
        return -width_m / 2 + bright * width_m, level

    x_plain, level_plain = edge_x((light_half,))
    x_glass, level_glass = edge_x((glass, light_half))
    pixel = width_m / width_px
    assert abs(x_plain) < 0.5 * pixel and level_plain == pytest.approx(1.0)
    # the slab passes (1 - F)^2 ~ 0.92 of the light straight through
    assert 0.85 < level_glass < 0.97
    t_inside = _refracted(np.array([0.0, 0.0, -1.0]), np.array([math.sin(tilt), 0.0, math.cos(tilt)]), eta)
    shift = _slab_shift(t_inside, np.array([math.sin(tilt), 0.0, math.cos(tilt)]), thickness)
    assert abs(shift) > 10 * pixel
    assert abs((x_glass - x_plain) - (-shift)) < 1.0 * pixel


def _refracted(d, n, eta):
    """Direction of d (unit) refracted into a medium of index eta through a surface of normal n."""
    cos_i = -d @ n
    r = 1.0 / eta
    return r * d + (r * cos_i - math.sqrt(1 - r * r * (1 - cos_i * cos_i))) * n


def _slab_shift(t, n, thickness):
    """x offset, at the exit, of the refracted ray relative to the straight one (both from one entry)."""
    length = thickness / (-t @ n)
    exit_point = t * length
    straight = np.array([0.0, 0.0, -1.0]) * (exit_point[2] / -1.0)
    return exit_point[0] - straight[0]


def test_bad_strategy_and_integrator_raise_shadelab_errors():
    with pytest.raises(ShadelabError, match="strategy"):
        render_trace(cornell(resolution=4, spp=1), strategy="fast")
    with pytest.raises(ShadelabError, match="integrator"):
        render_trace(
            dataclasses.replace(cornell(resolution=4, spp=1), render=RenderSettings(integrator="raster"))
        )


WHITE_GGX = {
    "brdf": "microfacet",
    "distribution": "ggx",
    "alpha": 1.0,
    "fresnel": {"type": "schlick", "f0": [1, 1, 1]},
}


@pytest.mark.parametrize("multiscatter", [True, False])
def test_white_rough_conductor_furnace_loses_no_energy_with_multiscatter(multiscatter):
    depth, le = 4, 1.0
    scene = inside_sphere(0.5, le, depth, spp=16)
    brdf = from_spec({**WHITE_GGX, "multiscatter": multiscatter})
    scene = dataclasses.replace(scene, materials=(dataclasses.replace(scene.materials[0], brdf=brdf),))
    result = render_trace(scene, aux=True)
    sigma = standard_error_of_mean(result)
    if multiscatter:
        assert abs(result.image.mean() - depth * le) < 5 * sigma + 0.01 * depth * le
    else:
        assert result.image.mean() < 0.9 * depth * le  # single scattering loses energy at alpha = 1


def test_cornell_box_matches_mitsuba():
    # Mitsuba 3.9 (llvm_ad_rgb, path, max_depth 8, box filter, 8192 spp) rendered mi.cornell_box() at 32 x 32
    mitsuba = np.load(HERE / "data" / "trace" / "cornell-32x32-mitsuba-8192spp.npy").astype(np.float64)
    result = render_trace(cornell(spp=128, seed=21), aux=True)
    assert (
        abs(result.image.mean() - mitsuba.mean()) < 5 * standard_error_of_mean(result) + 1e-3 * mitsuba.mean()
    )
    assert np.abs(block_z_scores(result, mitsuba, 8)).max() < 5.5


def lit_floor(lights, texture=None, integrator="path", max_depth=2):
    """A 4 m x 4 m diffuse floor (z = 0, facing +z, uv over [0, 1]^2) seen from 3 m above."""
    floor = plane("floor", [[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], 0)
    floor = dataclasses.replace(floor, uvs=np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]))
    material = Material("floor", from_spec({"brdf": "lambert", "albedo": 0.5}), texture=texture)
    camera = Camera(
        np.array([0.0, 0.0, 3.0]), np.zeros(3), np.array([0.0, 1.0, 0.0]), fov_y=30.0, resolution=(8, 8)
    )
    render = RenderSettings(integrator=integrator, spp=2, max_depth=max_depth)
    return Scene(camera, (material,), (floor,), lights=tuple(lights), render=render)


@pytest.mark.parametrize("integrator", ["path", "whitted"])
def test_directional_and_spot_lights_follow_the_cosine_law(integrator):
    tilt = math.radians(60.0)
    sun = Light("directional", np.full(3, 2.0), direction=np.array([math.sin(tilt), 0.0, -math.cos(tilt)]))
    image = render_trace(lit_floor([sun], integrator=integrator)).image
    np.testing.assert_allclose(image, 0.5 / math.pi * 2.0 * math.cos(tilt), rtol=1e-6)
    # a spot 1 m above the floor's centre, pointing down, 30 degree cone: only the centre is lit
    spot = Light(
        "spot",
        np.full(3, 4.0),
        position=np.array([0.0, 0.0, 1.0]),
        direction=np.array([0.0, 0.0, -1.0]),
        inner_angle=20.0,
        outer_angle=30.0,
    )
    image = render_trace(lit_floor([spot], integrator=integrator)).image
    assert image[0, 0].max() == 0.0  # the corner pixel lies far outside the cone
    assert image[3:5, 3:5].min() > 0.85 * 0.5 / math.pi * 4.0  # cos(theta) / d^2 >= 0.89 there


def test_texture_multiplies_the_base_colour():
    texture = np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]], dtype=np.float32)  # left red, right green
    sun = Light("directional", np.full(3, math.pi), direction=np.array([0.0, 0.0, -1.0]))
    image = render_trace(lit_floor([sun], texture=texture)).image
    # bilinear, as the rasterizer filters: red at the texel centre u = 0.25, green at u = 0.75 and a
    # linear blend between them, over the whole view (u in 0.30 .. 0.70, linear in the image's x)
    x = (2.0 * (np.arange(8) + 0.5) / 8 - 1.0) * 3.0 * math.tan(math.radians(15.0))
    u = (x + 2.0) / 4.0
    expected = 0.5 * np.stack([(0.75 - u) / 0.5, (u - 0.25) / 0.5, 0.0 * u], axis=-1)
    np.testing.assert_allclose(image, np.broadcast_to(expected, (8, 8, 3)), atol=0.03)  # 2 jittered spp
    np.testing.assert_allclose(image[..., 0] + image[..., 1], 0.5, atol=1e-6)  # the weights sum to 1
    assert (image[..., 2] == 0).all()


def test_shadelab_render_dispatches_to_the_tracer():
    import shadelab

    image = shadelab.render(load_scene(str(CORNELL)), resolution=(8, 8), spp=2)
    assert image.shape == (8, 8, 3) and image.dtype == np.float32 and image.mean() > 0


def test_the_one_pass_preparation_steps_equal_their_references():
    """first_use_order against the sort it replaces, flat_faces_of against flat_faces, on a mesh
    with unused vertices, flat, flipped and smooth faces."""
    from shadelab.trace.prepare import (
        first_use_order,
        first_use_order_by_sorting,
        flat_faces,
        flat_faces_of,
    )

    rng = np.random.default_rng(5)
    faces = rng.integers(0, 900, (2000, 3))  # vertices 900..999 unused
    for a, b in zip(first_use_order(faces, 1000), first_use_order_by_sorting(faces, 1000), strict=True):
        np.testing.assert_array_equal(a, b)
    shuffled = rng.permutation(len(faces))
    taken, reference = (
        first_use_order(faces, 1000, shuffled),
        first_use_order_by_sorting(faces[shuffled], 1000),
    )
    for a, b in zip(taken, reference, strict=True):
        np.testing.assert_array_equal(a, b)
    face_normals = rng.normal(size=(2000, 3))
    face_normals /= np.linalg.norm(face_normals, axis=1, keepdims=True)
    normals = rng.normal(size=(1000, 3))
    normals[faces[:500].ravel()] = np.repeat(face_normals[:500], 3, axis=0)  # some faces flat
    normals[faces[500:700].ravel()] = -np.repeat(face_normals[500:700], 3, axis=0)  # flat, flipped
    expected = flat_faces(normals[faces], face_normals)
    assert expected.any() and not expected.all()
    np.testing.assert_array_equal(flat_faces_of(normals, faces, face_normals), expected)


def test_flat_faces_take_the_face_normal_and_smooth_ones_interpolate():
    from shadelab.trace.prepare import prepare_scene
    from shadelab.trace.surface import hit_point

    box = prepare_scene(cornell()).kernel
    assert box.face_flat.all()  # the box's corners carry their faces' normals
    sphere = prepare_scene(inside_sphere(0.5, 1.0, 2)).kernel
    assert not sphere.face_flat.any()  # a smooth icosphere: every corner normal is radial
    for ks in (box, sphere):
        for face in ks.aggregate.lane_face[ks.aggregate.lane_face >= 0][:40]:
            f, p, ng, ns = hit_point(ks, face, 0.3, 0.2)
            assert f == face
            corners = ks.normals[ks.faces[f]]
            interpolated = 0.5 * corners[0] + 0.3 * corners[1] + 0.2 * corners[2]
            interpolated /= np.linalg.norm(interpolated)
            np.testing.assert_allclose(ns, interpolated * np.sign(interpolated @ ng), atol=1e-9)
            assert (np.asarray(ns) == ng).all() == bool(ks.face_flat[f])


def test_prepared_scene_holds_the_merged_triangles_in_leaf_order():
    from shadelab.scene.geometry import merge_meshes
    from shadelab.trace.prepare import prepare_scene

    scene = cornell()
    merged = merge_meshes(scene)
    prepared = prepare_scene(scene)
    ks, bvh = prepared.kernel, prepared.bvh
    order = bvh.tri_face  # leaf slot -> merged face
    # a triangle lane's face is its leaf slot (padding lanes: -1), each face in exactly one lane
    np.testing.assert_array_equal(ks.aggregate.lane_face, bvh.lane_slot)
    np.testing.assert_array_equal(
        np.sort(ks.aggregate.lane_face[ks.aggregate.lane_face >= 0]), np.arange(len(order))
    )
    # face k of the kernel scene is merged face order[k]: the same corners, normal and material
    np.testing.assert_array_equal(ks.positions[ks.faces], merged.positions[merged.faces[order]])
    np.testing.assert_array_equal(ks.normals[ks.faces], merged.normals[merged.faces[order]])
    np.testing.assert_array_equal(ks.face_normals, merged.face_normals[order])
    np.testing.assert_array_equal(ks.face_material, merged.face_material[order])
    # vertices are numbered in their order of first use
    first_use = np.unique(ks.faces.ravel(), return_index=True)[1]
    assert np.all(np.diff(first_use) > 0)
    # the same emitters, in the same order (so light samples pick the same triangles)
    emissive = np.flatnonzero(np.asarray(merged.emission)[merged.face_material].sum(axis=1) > 0)
    assert len(emissive) > 0
    np.testing.assert_array_equal(order[ks.emit_faces], emissive)
    assert np.all(ks.face_light_pdf[ks.emit_faces] > 0) and ks.face_light_pdf.sum() > 0
