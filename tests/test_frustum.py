"""Camera rays through the triangles of their pixel's frustum: the BVH's hits, and the same image."""

import dataclasses
from pathlib import Path

import numba as nb
import numpy as np
import pytest

from shadelab.api import with_overrides
from shadelab.brdf import from_spec
from shadelab.scene import load_scene
from shadelab.scene.types import Camera, Material, Mesh, RenderSettings, Scene
from shadelab.trace import render as render_module
from shadelab.trace import render_trace
from shadelab.trace.bvh_traversal import BIG, closest_hit
from shadelab.trace.frustum import (
    CANDIDATE_GROUPS,
    PLANE_SIZE,
    PLANES,
    _side,
    camera_hit,
    candidate_table,
    no_candidates,
    pixel_frustum,
)
from shadelab.trace.prepare import prepare_scene
from shadelab.trace.surface import camera_ray, camera_record

HERE = Path(__file__).resolve().parent
CORNELL = HERE / "data" / "trace" / "cornell-box" / "scene.toml"


@nb.njit(cache=False)
def compare_with_the_bvh(ks, cam, table, width, height, jitters, stack):
    """Every pixel's rays at the given jitters (K, 2), through camera_hit and through closest_hit.
    Returns (rays whose hits differ, rays with the same t but another triangle, rays that used the
    table)."""
    differ = 0
    ties = 0
    used = 0
    for y in range(height):
        for x in range(width):
            for k in range(jitters.shape[0]):
                o, d = camera_ray(cam, width, height, x, y, jitters[k, 0], jitters[k, 1])
                a = camera_hit(ks, stack, table, x, y, o, d)
                lane, t, u, v = closest_hit(
                    ks.aggregate.nodes,
                    ks.aggregate.links,
                    ks.aggregate.groups,
                    stack,
                    o[0],
                    o[1],
                    o[2],
                    d[0],
                    d[1],
                    d[2],
                    BIG,
                )
                b = (ks.aggregate.lane_face[lane] if lane >= 0 else -1), t, u, v
                if table[y, x, 0] >= 0:
                    used += 1
                if a[0] == b[0] and a[1] == b[1] and a[2] == b[2] and a[3] == b[3]:
                    continue
                if a[1] == b[1] and a[0] >= 0 and b[0] >= 0:
                    ties += 1
                else:
                    differ += 1
    return differ, ties, used


def jitters(rng, n=24):
    """Random jitters plus the pixel's corners and edges (0 and the largest float below 1)."""
    below_one = np.nextafter(1.0, 0.0)
    edges = np.array([[0.0, 0.0], [below_one, 0.0], [0.0, below_one], [below_one, below_one], [0.5, 0.0]])
    return np.concatenate([edges, rng.random((n, 2))])


def check_scene(scene, rng):
    ts = prepare_scene(scene)
    cam = camera_record(scene.camera)
    width, height = scene.camera.resolution
    table = candidate_table(ts.kernel, cam, width, height, ts.stack_size)
    stack = np.empty(ts.stack_size)
    differ, ties, used = compare_with_the_bvh(ts.kernel, cam, table, width, height, jitters(rng), stack)
    return table, differ, ties, used


def triangle_soup(rng, n, projection):
    centres = rng.uniform(-1.0, 1.0, (n, 3))
    positions = (centres[:, None, :] + rng.normal(scale=0.15, size=(n, 3, 3))).reshape(-1, 3)
    faces = np.arange(3 * n).reshape(n, 3)
    normals = np.tile([0.0, 0.0, 1.0], (3 * n, 1))
    mesh = Mesh("soup", positions, normals, faces, np.zeros(n, np.int32))
    camera = Camera(
        np.array([0.3, -0.2, 4.0]),
        np.array([0.0, 0.1, 0.0]),
        np.array([0.0, 1.0, 0.0]),
        fov_y=45.0,
        resolution=(40, 30),
        projection=projection,
        ortho_height=2.5,
    )
    material = Material("grey", from_spec({"brdf": "lambert", "albedo": 0.5}))
    return Scene(camera, (material,), (mesh,), render=RenderSettings(integrator="path"))


def test_camera_rays_get_the_bvh_hit_from_their_pixel_groups_on_the_cornell_box():
    scene = with_overrides(load_scene(str(CORNELL)), resolution=(48, 40))
    table, differ, ties, used = check_scene(scene, np.random.default_rng(1))
    assert differ == 0 and ties <= 2
    counts = table[:, :, 0]
    assert counts.max() <= CANDIDATE_GROUPS and counts.min() >= -1
    # most pixels of the box see one wall or a box face: few groups, and the table is used
    assert np.mean(counts >= 0) > 0.8 and np.mean(counts == 1) > 0.4
    assert used > 0.8 * counts.size * len(jitters(np.random.default_rng(1)))


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_camera_rays_get_the_bvh_hit_among_random_triangles(projection):
    rng = np.random.default_rng(5)
    table, differ, ties, used = check_scene(triangle_soup(rng, 60, projection), rng)
    assert differ == 0 and ties == 0
    counts = table[:, :, 0]
    # pixels that see no triangle have no groups; pixels behind several go through the BVH
    assert (counts == 0).any() and (counts >= 1).any() and (counts == -1).any() and used > 0


def test_camera_rays_get_the_bvh_hit_on_the_coarse_bunny():
    import trimesh

    mesh = trimesh.load(HERE / "data" / "meshes" / "bun_zipper_res4.ply", process=False)
    positions, faces = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
    centre = positions.mean(axis=0)
    radius = np.abs(positions - centre).max()
    normals = np.tile([0.0, 0.0, 1.0], (len(positions), 1))
    bunny = Mesh("bunny", positions, normals, faces, np.zeros(len(faces), np.int32))
    camera = Camera(
        centre + np.array([0.05, 0.05, 3.0 * radius]), centre, np.array([0.0, 1.0, 0.0]), resolution=(48, 48)
    )
    material = Material("grey", from_spec({"brdf": "lambert", "albedo": 0.5}))
    scene = Scene(camera, (material,), (bunny,), render=RenderSettings(integrator="path"))
    table, differ, ties, used = check_scene(scene, np.random.default_rng(3))
    # shared edges everywhere; a pixel on the silhouette or the thin ears has few groups
    assert differ == 0 and ties <= 2 and used > 0
    assert (table[:, :, 0] >= 1).sum() > 100 and (table[:, :, 0] == -1).any()


def test_a_pixel_frustum_holds_its_own_rays_and_not_its_neighbours():
    scene = with_overrides(load_scene(str(CORNELL)), resolution=(32, 32))
    cam = camera_record(scene.camera)
    planes = np.empty((PLANES, PLANE_SIZE))
    pixel_frustum(cam, 32, 32, 10, 20, planes)

    def sides(jx, jy, t=3.0):
        o, d = camera_ray(cam, 32, 32, 10, 20, jx, jy)
        q = np.asarray(o) + t * np.asarray(d)
        return np.array([_side(planes, k, q[0], q[1], q[2]) for k in range(PLANES)])

    for jx, jy in [(0.0, 0.0), (0.999, 0.001), (0.5, 0.5), (0.0, 0.999)]:
        assert (sides(jx, jy) > 0.0).all()
    for jx, jy in [(-0.05, 0.5), (1.05, 0.5), (0.5, -0.05), (0.5, 1.05)]:
        assert (sides(jx, jy) < 0.0).sum() == 1  # just outside one side


@pytest.mark.parametrize("integrator", ["path", "whitted"])
def test_the_image_is_the_same_with_and_without_the_pixel_groups(monkeypatch, integrator):
    scene = with_overrides(load_scene(str(CORNELL)), resolution=(24, 24), spp=8, seed=2)
    scene = dataclasses.replace(scene, render=dataclasses.replace(scene.render, integrator=integrator))
    with_groups = render_trace(scene)
    monkeypatch.setattr(render_module, "candidate_table", lambda *args: no_candidates())
    without = render_trace(scene)
    np.testing.assert_array_equal(with_groups.image, without.image)
