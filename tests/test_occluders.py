"""Light samples' shadow rays test only the triangles that can block them: same answers, same image."""

import dataclasses
from pathlib import Path

import numba as nb
import numpy as np
import pytest

from shadelab.api import with_overrides
from shadelab.brdf import from_spec
from shadelab.scene import load_scene
from shadelab.scene.geometry import merge_meshes
from shadelab.scene.types import Camera, Light, Material, Mesh, RenderSettings, Scene
from shadelab.trace import occluders as occluders_module
from shadelab.trace import prepare as prepare_module
from shadelab.trace import render_trace
from shadelab.trace.aggregate import closest_hit, occluded
from shadelab.trace.bvh_traversal import BIG, any_hit, any_hit_from
from shadelab.trace.bvh_traversal import closest_hit as bvh_closest_hit
from shadelab.trace.occluders import emitter_occluders
from shadelab.trace.prepare import prepare_scene
from shadelab.trace.surface import GRAZING_COS, offset_origin

HERE = Path(__file__).resolve().parent
CORNELL = HERE / "data" / "trace" / "cornell-box" / "scene.toml"


def cornell_mask():
    scene = load_scene(str(CORNELL))
    g = merge_meshes(scene)
    emit = g.emissive_faces
    mask = emitter_occluders(g.positions, g.faces, g.face_normals, emit, True)
    names = np.array([scene.meshes[i].name for i in g.face_mesh])
    return mask, names, g, emit


def test_the_cornell_box_walls_and_light_cannot_block_a_light_sample():
    mask, names, g, _ = cornell_mask()
    assert mask.sum() == 24 and len(mask) == 36
    left_out = sorted(set(names[~mask]))
    # four walls on the hull, the ceiling behind the light, the light in its own plane; the floor stays,
    # since the large box reaches 1 cm below it (vertices at y = -1.01)
    assert all(any(w in n for n in left_out) for w in ("back", "ceiling", "red", "green", "light"))
    assert mask[np.char.find(names, "floor") >= 0].all()
    bottom = (np.char.find(names, "large") >= 0) & (g.face_normals[:, 1] < -0.99)
    assert bottom.any() and not mask[bottom].any()  # the large box's base is the hull's bottom
    sides = (np.char.find(names, "box") >= 0) & ~bottom
    assert mask[sides].all()


def test_two_sided_emitters_keep_what_lies_behind_them():
    _, _, g, emit = cornell_mask()
    one = emitter_occluders(g.positions, g.faces, g.face_normals, emit, True)
    two = emitter_occluders(g.positions, g.faces, g.face_normals, emit, False)
    # light seen from both sides: its own triangles could lie between its back and a point above it,
    # and so could the ceiling; the hull's faces still cannot
    assert two.sum() == one.sum() + 2  # the light's two triangles; the ceiling is on the hull anyway


def test_a_flat_scene_has_no_hull_and_nothing_in_front_of_its_emitter():
    positions = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0]])
    faces = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 5]])
    normals = np.tile([0.0, 0.0, 1.0], (3, 1))
    # Qhull cannot build a hull of a flat scene: the hull rule leaves nothing out
    assert emitter_occluders(positions, faces, normals, np.array([2]), False).all()
    # a one-sided emitter in the scene's own plane lights nothing (cos_l = 0 everywhere): nothing to test
    assert not emitter_occluders(positions, faces, normals, np.array([2]), True).any()


@nb.njit(cache=False)
def shadow_answers(ks, stack, p, q, n_p, n_q):
    """any_hit through the whole BVH and through the shadow tree for segments p[i] -> q[i], both ends
    offset off their surfaces (normals n_p, n_q) as area_light_sample does."""
    agg = ks.aggregate
    full = np.empty(p.shape[0], np.bool_)
    pruned = np.empty(p.shape[0], np.bool_)
    for i in range(p.shape[0]):
        a = (p[i, 0], p[i, 1], p[i, 2])
        b = (q[i, 0], q[i, 1], q[i, 2])
        d = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
        o = offset_origin(a, (n_p[i, 0], n_p[i, 1], n_p[i, 2]), d)
        e = offset_origin(b, (n_q[i, 0], n_q[i, 1], n_q[i, 2]), (-d[0], -d[1], -d[2]))
        s = (e[0] - o[0], e[1] - o[1], e[2] - o[2])
        full[i] = any_hit(agg.nodes, agg.links, agg.groups, stack, o[0], o[1], o[2], s[0], s[1], s[2], 1.0)
        pruned[i] = any_hit_from(
            agg.shadow_nodes, agg.shadow_links, agg.shadow_groups, agg.shadow_root, stack,
            o[0], o[1], o[2], s[0], s[1], s[2], 1.0,
        )  # fmt: skip
    return full, pruned


def random_light_samples(ks, rng, n):
    """n surface points (uniform over faces, then barycentrics) joined to points on the emitters that
    face them, as next-event estimation draws them."""
    faces, positions = ks.faces, ks.positions

    def points(f):
        r1, r2 = rng.random(len(f)), rng.random(len(f))
        s = np.sqrt(r1)
        b = np.stack([1 - s, r2 * s, s * (1 - r2)], axis=1)
        return np.einsum("fk,fkj->fj", b, positions[faces[f]])

    f_p = rng.integers(0, len(faces), n)
    f_q = ks.emit_faces[rng.integers(0, len(ks.emit_faces), n)]
    p, q = points(f_p), points(f_q)
    n_p, n_q = ks.face_normals[f_p], ks.face_normals[f_q]
    d = p - q
    cos_l = np.einsum("ij,ij->i", n_q, d) / np.linalg.norm(d, axis=1)
    front = cos_l > GRAZING_COS  # the samples area_light_sample keeps
    return p[front], q[front], n_p[front], n_q[front]


@pytest.mark.parametrize("own_tree_max", [occluders_module.OWN_TREE_MAX, 0])
def test_shadow_rays_get_the_same_answer_on_the_cornell_box(monkeypatch, own_tree_max):
    monkeypatch.setattr(occluders_module, "OWN_TREE_MAX", own_tree_max)
    ts = prepare_scene(load_scene(str(CORNELL)), culling=True)
    ks = ts.kernel
    kind = "own tree" if own_tree_max else "pruned rows"
    agg = ks.aggregate
    assert (agg.shadow_nodes is agg.nodes) == (kind == "pruned rows")
    if kind == "pruned rows":  # the BVH's own rows first, untouched, then the copies
        m = len(ts.bvh.nodes)
        np.testing.assert_array_equal(agg.nodes[:m], ts.bvh.nodes)
        assert agg.shadow_root >= m
    p, q, n_p, n_q = random_light_samples(ks, np.random.default_rng(4), 20000)
    full, pruned = shadow_answers(ks, np.empty(ts.stack_size), p, q, n_p, n_q)
    assert 0.05 < full.mean() < 0.6  # the boxes cast shadows
    np.testing.assert_array_equal(full, pruned)


def closed_room_with_clutter(rng, n_clutter=300):
    """A closed cube room (12 inward-facing triangles), a one-sided ceiling light and random small
    triangles inside, more than OWN_TREE_MAX of them when asked."""
    corners = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    # each wall its own four corners, wound to face inward, with its own flat normal
    positions = np.concatenate([corners[list(q)] for q in quads])
    faces = np.array(
        [[4 * k, 4 * k + 2, 4 * k + 1] for k in range(6)] + [[4 * k, 4 * k + 3, 4 * k + 2] for k in range(6)]
    )
    e1, e2 = (
        positions[faces[:6, 1]] - positions[faces[:6, 0]],
        positions[faces[:6, 2]] - positions[faces[:6, 0]],
    )
    wall_normals = np.cross(e1, e2) / np.linalg.norm(np.cross(e1, e2), axis=1, keepdims=True)
    room = Mesh("room", positions, np.repeat(wall_normals, 4, axis=0), faces, np.zeros(len(faces), np.int32))
    light_p = np.array([[-0.3, 0.95, -0.3], [0.3, 0.95, -0.3], [0.3, 0.95, 0.3], [-0.3, 0.95, 0.3]])
    light = Mesh(
        "light",
        light_p,
        np.tile([0.0, -1.0, 0.0], (4, 1)),
        np.array([[0, 1, 2], [0, 2, 3]]),
        np.ones(2, np.int32),
    )
    centres = rng.uniform(-0.8, 0.8, (n_clutter, 3))
    centres[: n_clutter // 10, 1] = 0.97  # some above the light's plane, behind it
    size = 0.08 * min(1.0, np.sqrt(300 / n_clutter))
    tri = np.clip(
        centres[:, None, :] + rng.normal(scale=size, size=(n_clutter, 3, 3)), -0.95, [0.95, 0.99, 0.95]
    )
    tri = tri.reshape(-1, 3)
    clutter = Mesh(
        "clutter", tri, np.tile([0.0, 1.0, 0.0], (len(tri), 1)), np.arange(len(tri)).reshape(-1, 3),
        np.zeros(n_clutter, np.int32),
    )  # fmt: skip
    materials = (
        Material("white", from_spec({"brdf": "lambert", "albedo": 0.7})),
        Material("light", from_spec({"brdf": "lambert", "albedo": 0.0}), emission=np.full(3, 5.0)),
    )
    camera = Camera(np.array([0.0, 0.0, 0.9]), np.zeros(3), np.array([0.0, 1.0, 0.0]), resolution=(16, 16))
    return Scene(camera, materials, (room, light, clutter), render=RenderSettings(integrator="path", spp=4))


@pytest.mark.parametrize("n_clutter", [300, occluders_module.OWN_TREE_MAX + 500])
def test_shadow_rays_get_the_same_answer_in_a_cluttered_room(n_clutter):
    rng = np.random.default_rng(11)
    ts = prepare_scene(closed_room_with_clutter(rng, n_clutter), culling=True)
    ks = ts.kernel
    assert (ks.aggregate.shadow_nodes is ks.aggregate.nodes) == (n_clutter > occluders_module.OWN_TREE_MAX)
    p, q, n_p, n_q = random_light_samples(ks, rng, 20000)
    full, pruned = shadow_answers(ks, np.empty(ts.stack_size), p, q, n_p, n_q)
    assert 0.05 < full.mean() < 0.95
    np.testing.assert_array_equal(full, pruned)


def test_a_directional_light_outside_a_closed_room_stays_blocked():
    scene = closed_room_with_clutter(np.random.default_rng(2), 20)
    scene = dataclasses.replace(scene, render=dataclasses.replace(scene.render, integrator="whitted", seed=5))
    sun = Light(
        "directional",
        np.full(3, 50.0),
        direction=np.array([0.3, -1.0, 0.2]) / np.linalg.norm([0.3, -1.0, 0.2]),
    )
    lit = render_trace(dataclasses.replace(scene, lights=(sun,))).image
    unlit = render_trace(scene).image
    assert unlit.mean() > 0.0
    g = merge_meshes(scene)
    mask = emitter_occluders(g.positions, g.faces, g.face_normals, g.emissive_faces, True)
    assert not mask[g.face_mesh == 0].any()  # the walls are left out of light samples' shadow rays
    corners_y = g.positions[g.faces[g.face_mesh == 2]][:, :, 1]
    np.testing.assert_array_equal(
        mask[g.face_mesh == 2], corners_y.min(axis=1) < 0.95
    )  # above the light: out
    np.testing.assert_array_equal(lit, unlit)  # the hull's walls left out of light samples only


@pytest.mark.parametrize("integrator", ["path", "whitted"])
def test_the_image_is_the_same_with_every_triangle_tested(monkeypatch, integrator):
    scene = with_overrides(load_scene(str(CORNELL)), resolution=(24, 24), spp=8, seed=4)
    scene = dataclasses.replace(scene, render=dataclasses.replace(scene.render, integrator=integrator))
    pruned = render_trace(scene).image
    monkeypatch.setattr(
        prepare_module, "emitter_occluders", lambda positions, faces, *rest: np.ones(len(faces), bool)
    )
    every = render_trace(scene).image
    np.testing.assert_array_equal(pruned, every)


def cornell_with_sphere(subdivisions=4, noise=0.0):
    """The Cornell box with an icosphere of 20 4^s faces (5120 for s = 4: a large convex mesh) on the
    floor; noise > 0 moves its vertices radially at random, so that it is no longer convex."""
    import trimesh

    scene = with_overrides(load_scene(str(CORNELL)), resolution=(24, 24), spp=8, seed=6)
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.3)
    v = np.asarray(sphere.vertices, float)
    if noise:
        v *= 1.0 + noise * np.random.default_rng(3).uniform(-1.0, 1.0, (len(v), 1))
    v += [0.3, -0.69, 0.3]
    mesh = Mesh(
        "sphere",
        v,
        v / np.linalg.norm(v, axis=1, keepdims=True),
        np.asarray(sphere.faces, np.int64),
        np.zeros(len(sphere.faces), np.int32),
    )
    return dataclasses.replace(
        scene,
        meshes=scene.meshes
        + (dataclasses.replace(mesh, face_material=np.zeros(len(sphere.faces), np.int32)),),
    )


@nb.njit(cache=False)
def hits_leaving(ks, stack, faces, o, d, p, q, n_q):
    """For rays o[i] + t d[i] leaving faces[i]: closest_hit's face, t, u, v and the whole BVH's; for the
    segments p[i] -> q[i] from the same faces (offset as area_light_sample does), occluded's answer
    toward an emitter and the whole BVH's."""
    agg = ks.aggregate
    n = o.shape[0]
    ours = np.empty((n, 4))
    bvh = np.empty((n, 4))
    free = np.empty(n, np.bool_)
    full = np.empty(n, np.bool_)
    for i in range(n):
        f = faces[i]
        a = (o[i, 0], o[i, 1], o[i, 2])
        w = (d[i, 0], d[i, 1], d[i, 2])
        ours[i, 0], ours[i, 1], ours[i, 2], ours[i, 3] = closest_hit(agg, stack, f, a, w)
        lane, t, u, v = bvh_closest_hit(
            agg.nodes, agg.links, agg.groups, stack, a[0], a[1], a[2], w[0], w[1], w[2], BIG
        )
        bvh[i, 0] = agg.lane_face[lane] if lane >= 0 else -1
        bvh[i, 1], bvh[i, 2], bvh[i, 3] = t, u, v
        s = (q[i, 0] - p[i, 0], q[i, 1] - p[i, 1], q[i, 2] - p[i, 2])
        start = offset_origin(
            (p[i, 0], p[i, 1], p[i, 2]),
            (ks.face_normals[f, 0], ks.face_normals[f, 1], ks.face_normals[f, 2]),
            s,
        )
        end = offset_origin(
            (q[i, 0], q[i, 1], q[i, 2]), (n_q[i, 0], n_q[i, 1], n_q[i, 2]), (-s[0], -s[1], -s[2])
        )
        seg = (end[0] - start[0], end[1] - start[1], end[2] - start[2])
        free[i] = not occluded(agg, stack, f, start, seg, 1.0, True)
        full[i] = not any_hit(
            agg.nodes, agg.links, agg.groups, stack, start[0], start[1], start[2], seg[0], seg[1], seg[2], 1.0
        )
    return ours, bvh, free, full


def test_rays_leaving_a_large_convex_mesh_skip_it_and_get_the_same_hits():
    ts = prepare_scene(cornell_with_sphere(), culling=True)
    ks = ts.kernel
    part = ks.aggregate.convex.face_part
    assert part.dtype == np.int32 and (part == 0).sum() == 5120 and (part == -1).sum() == 36
    assert (ks.aggregate.convex.face_outward[part == 0] == 1).all()  # trimesh winds its icosphere outward
    rng = np.random.default_rng(9)
    faces = rng.choice(np.flatnonzero(part == 0), 4000)
    corners = ks.positions[ks.faces[faces]]
    b = rng.dirichlet(np.ones(3), len(faces))
    p = np.einsum("fk,fkj->fj", b, corners)
    n = ks.face_normals[faces]
    d = rng.normal(size=(len(faces), 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = np.where(np.einsum("ij,ij->i", d, n)[:, None] > 0, d, -d)  # outward, so the part's tree is used
    o = p + 1e-6 * n
    light = ks.emit_faces[rng.integers(0, len(ks.emit_faces), len(faces))]
    q = np.einsum("fk,fkj->fj", rng.dirichlet(np.ones(3), len(faces)), ks.positions[ks.faces[light]])
    ours, bvh, free, full = hits_leaving(
        ks, np.empty(ts.stack_size), faces, o, d, p, q, ks.face_normals[light]
    )
    np.testing.assert_array_equal(ours, bvh)
    assert (bvh[:, 0] >= 0).mean() > 0.5 and not np.isin(
        bvh[:, 0], faces
    ).any()  # some leave by the open front
    np.testing.assert_array_equal(free, full)
    assert 0.05 < full.mean() < 0.95


def test_a_mesh_that_is_not_convex_is_no_part():
    ks = prepare_scene(cornell_with_sphere(noise=0.05), culling=True).kernel
    assert len(ks.aggregate.convex.face_part) == 0 and ks.aggregate.convex.face_part.dtype == np.int32


def test_the_image_is_the_same_without_the_convex_part(monkeypatch):
    scene = cornell_with_sphere()
    with_part = render_trace(scene, prepared=prepare_scene(scene, culling=True)).image
    monkeypatch.setattr(
        prepare_module,
        "convex_parts",
        lambda *args: (occluders_module.no_convex_parts(), 0),
    )
    prepare_module.preparation_cache.clear()
    without = render_trace(scene, prepared=prepare_scene(scene, culling=True)).image
    np.testing.assert_array_equal(with_part, without)


@pytest.mark.parametrize("integrator", ["path", "whitted"])
def test_the_image_is_the_same_without_any_culling_structure(integrator):
    scene = with_overrides(cornell_with_sphere(), integrator=integrator)
    culled = prepare_scene(scene, culling=True)
    assert len(culled.kernel.aggregate.convex.face_part) > 0
    plain = prepare_scene(scene, culling=False)
    agg = plain.kernel.aggregate
    assert not _culled(agg) and len(agg.convex.face_part) == 0 and _culled(culled.kernel.aggregate)
    np.testing.assert_array_equal(
        render_trace(scene, prepared=culled).image, render_trace(scene, prepared=plain).image
    )


def _culled(agg):
    """Whether the aggregate has a shadow tree of its own (pruned rows or a tree of the occluders)."""
    return agg.shadow_root > 0 or agg.shadow_nodes is not agg.nodes


def test_the_culling_structures_are_built_once_the_renders_pay_them_back():
    prepare_module.preparation_cache.clear()
    scene = cornell_with_sphere()  # 5156 faces
    n_faces = sum(len(m.faces) for m in scene.meshes)
    threshold = prepare_module.CULLING_SAMPLES_PER_FACE * n_faces
    small = prepare_scene(scene, samples=threshold - 2)
    agg = small.kernel.aggregate
    assert not _culled(agg) and agg.nodes is small.bvh.nodes and len(agg.convex.face_part) == 0
    assert not _culled(prepare_scene(scene, samples=1).kernel.aggregate)  # one sample short, in all
    crossed = prepare_scene(scene, samples=1).kernel.aggregate  # the renders' samples reach it
    assert _culled(crossed) and len(crossed.convex.face_part) == n_faces
    again = prepare_scene(scene, samples=1).kernel.aggregate  # kept: used whatever the render's size
    assert again.convex.face_part is crossed.convex.face_part and _culled(again)
    forced_off = prepare_scene(scene, samples=10**9, culling=False).kernel.aggregate
    assert not _culled(forced_off) and len(forced_off.convex.face_part) == 0
    prepare_module.preparation_cache.clear()
    assert _culled(prepare_scene(scene, samples=threshold).kernel.aggregate)  # one render enough
    # the whole image's samples by default: 24 x 24 x 8 here, too few for 5156 faces
    prepare_module.preparation_cache.clear()
    assert not _culled(prepare_scene(scene).kernel.aggregate)


def test_the_convex_parts_trees_have_groups_of_their_own_and_name_their_faces():
    """The convex part's closest-hit tree reads groups of its own (the BVH's are not copied), and each
    of their lanes names the face whose corner it holds; the light samples' shadow tree reads the BVH's
    groups."""
    ts = prepare_scene(cornell_with_sphere(), culling=True)
    agg = ts.kernel.aggregate
    assert agg.shadow_groups is agg.groups and agg.convex.groups.ctypes.data % 64 == 0
    ks, lanes = ts.kernel, occluders_module.LANES
    for groups, lane_face in ((agg.groups, agg.lane_face), (agg.convex.groups, agg.convex.lane_face)):
        assert len(lane_face) == len(groups) * lanes
        used = np.flatnonzero(lane_face >= 0)
        corner = groups[used // lanes, :3, used % lanes]  # v0 of each used lane
        np.testing.assert_array_equal(corner, ks.positions[ks.faces[lane_face[used], 0]])
    part_faces = agg.convex.lane_face[agg.convex.lane_face >= 0]
    assert np.array_equal(np.sort(part_faces), np.flatnonzero(agg.convex.face_part < 0))
    assert np.array_equal(np.sort(agg.lane_face[agg.lane_face >= 0]), np.arange(len(ks.faces)))


def _icosphere(subdivisions=3, radius=0.5):
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(sphere.vertices, float) + [0.2, -0.1, 0.3], np.asarray(sphere.faces, np.int64)


def _sides_both_ways(positions, faces):
    from shadelab.scene.normals import face_geometry

    normals, _ = face_geometry(positions, faces)
    used = np.unique(faces)
    eps = occluders_module.PLANE_EPS * (1.0 + np.abs(positions[used]).max())
    fast = occluders_module.closed_convex_sides(positions, faces, normals, eps)
    return fast, occluders_module.hull_sides(positions, faces, normals, used, eps)


@pytest.mark.parametrize("flip", [False, True])
def test_a_closed_convex_mesh_is_decided_from_its_edges_as_its_hull_decides(flip):
    positions, faces = _icosphere()
    if flip:
        faces = faces[:, [0, 2, 1]]
    (decided, sides), hull = _sides_both_ways(positions, faces)
    assert decided and (sides == (-1 if flip else 1)).all()
    np.testing.assert_array_equal(sides, hull)
    corners = np.array([[x, y, z] for x in (0.0, 1) for y in (0.0, 1) for z in (0.0, 1)])
    import trimesh

    cube = trimesh.convex.convex_hull(corners)  # 12 faces, two on each side: coplanar neighbours
    (decided, sides), hull = _sides_both_ways(np.asarray(cube.vertices), np.asarray(cube.faces, np.int64))
    assert decided and (sides == 1).all()
    np.testing.assert_array_equal(sides, hull)


def test_meshes_the_edges_cannot_decide_are_left_to_the_hull():
    positions, faces = _icosphere()
    rng = np.random.default_rng(5)
    bumpy = positions + 0.05 * rng.uniform(-1.0, 1.0, (len(positions), 1)) * (positions - positions.mean(0))
    (decided, sides), hull = _sides_both_ways(bumpy, faces)
    assert decided and not sides.any() and not hull.all()  # a face between a ridge and a valley
    two = np.concatenate([positions, positions + [2.0, 0.0, 0.0]])
    (decided, _), _ = _sides_both_ways(two, np.concatenate([faces, faces + len(positions)]))
    assert not decided  # two spheres: every edge convex, but not one convex body
    open_cap = faces[positions[faces].mean(axis=1)[:, 1] > -0.1]
    (decided, _), hull = _sides_both_ways(positions, open_cap)
    assert not decided and hull.all()  # open: the hull finds its faces on it
    pillow = np.concatenate([faces[:1], faces[:1, [0, 2, 1]]])
    (decided, _), _ = _sides_both_ways(positions, pillow)
    assert not decided  # two faces back to back: closed, nothing strictly convex


def _cluttered_scenes():
    """(positions, faces) of scenes whose hulls have points inside, on and off their facets: the
    Cornell box, the box with an icosphere, random triangles in a cube with the cube's own faces, and
    a bumpy icosphere (every vertex near the hull, few inside the extreme points' hull)."""
    from shadelab.scene.geometry import merge_mesh_geometry

    scenes = []
    for scene in (load_scene(str(CORNELL)), cornell_with_sphere()):
        g = merge_mesh_geometry(scene.meshes)
        scenes.append((g.positions, g.faces))
    rng = np.random.default_rng(11)
    corners = np.array([[x, y, z] for x in (-1.0, 1) for y in (-1.0, 1) for z in (-1.0, 1)])
    import trimesh

    cube = trimesh.convex.convex_hull(corners)
    inner = rng.uniform(-0.9, 0.9, (300, 3))
    scenes.append(
        (
            np.concatenate([cube.vertices, inner]),
            np.concatenate([cube.faces, 8 + np.arange(300).reshape(-1, 3)]),
        )
    )
    positions, faces = _icosphere()
    scenes.append((positions + 0.02 * rng.uniform(-1.0, 1.0, positions.shape), faces))
    return scenes


def test_points_inside_the_extreme_points_hull_are_no_vertex_of_the_hull():
    from scipy.spatial import ConvexHull

    for positions, _ in _cluttered_scenes():
        eps = occluders_module.PLANE_EPS * (1.0 + np.abs(positions).max())
        inside = occluders_module.inside_extreme_hull(positions, eps)
        assert not np.isin(np.flatnonzero(inside), ConvexHull(positions).vertices).any()
    box_and_sphere = _cluttered_scenes()[1][0]
    inside = occluders_module.inside_extreme_hull(box_and_sphere, 1e-9)
    assert inside[-2562:].all()  # the icosphere's vertices, all within the box's corners
    flat = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0.5, 0.5, 0]])
    assert not occluders_module.inside_extreme_hull(flat, 1e-9).any()  # no volume: nothing is inside


def test_the_hull_sides_are_the_same_with_the_inner_points_left_out_of_qhull(monkeypatch):
    from shadelab.scene.normals import face_geometry

    sides = []
    for positions, faces in _cluttered_scenes():
        normals, _ = face_geometry(positions, faces)
        used = np.unique(faces)
        eps = occluders_module.PLANE_EPS * (1.0 + np.abs(positions[used]).max())
        sides.append(occluders_module.hull_sides(positions, faces, normals, used, eps))
    assert sides[0].any() and sides[2].any() and not sides[2][12:].any()
    monkeypatch.setattr(
        occluders_module, "inside_extreme_hull", lambda points, eps: np.zeros(len(points), bool)
    )
    for (positions, faces), fast in zip(_cluttered_scenes(), sides, strict=True):
        normals, _ = face_geometry(positions, faces)
        used = np.unique(faces)
        eps = occluders_module.PLANE_EPS * (1.0 + np.abs(positions[used]).max())
        np.testing.assert_array_equal(fast, occluders_module.hull_sides(positions, faces, normals, used, eps))


def test_faces_behind_the_emitters_are_those_with_every_corner_behind():
    from shadelab.scene.geometry import merge_mesh_geometry

    g = merge_mesh_geometry(cornell_with_sphere().meshes)
    emit = np.flatnonzero(g.positions[g.faces].mean(axis=1)[:, 1] > 0.99)[:2]  # two ceiling faces
    eps = 1e-9 * (1.0 + np.abs(g.positions).max())
    behind = occluders_module.behind_emitters(g.positions, g.faces, g.face_normals, emit, eps)
    corners = g.positions[g.faces]
    n, d = g.face_normals[emit[0]], g.face_normals[emit[0]] @ g.positions[g.faces[emit[0], 0]]
    np.testing.assert_array_equal(behind, (corners @ n - d).max(axis=1) <= eps)
    assert 0 < behind.sum() < len(behind)


def test_the_boxes_around_a_subset_of_a_tree_s_triangles_are_the_reference_s():
    from shadelab.scene.geometry import merge_mesh_geometry
    from shadelab.trace.bvh import build_bvh
    from shadelab.trace.bvh_layout import subset_bounds, subset_bounds_reference

    g = merge_mesh_geometry(cornell_with_sphere(subdivisions=2).meshes)
    bvh = build_bvh(g.positions, g.faces)
    chosen = np.random.default_rng(5).random(len(g.faces)) < 0.3
    args = (bvh.node_first, bvh.node_count, g.positions, g.faces, bvh.tri_face, chosen[bvh.tri_face])
    fast, reference = subset_bounds(*args), subset_bounds_reference(*args)
    np.testing.assert_array_equal(fast[1], reference[1])
    np.testing.assert_array_equal(fast[0], reference[0])
    assert 0 < fast[1][0] < len(g.faces) and np.isinf(fast[0][fast[1] == 0]).all()
