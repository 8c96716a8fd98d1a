"""The BVH against brute force and Embree; shadow queries; self-intersection avoidance."""

from pathlib import Path

import numba as nb
import numpy as np
import pytest
import trimesh

from shadelab.brdf.jit import JIT
from shadelab.trace import (
    brute_force_intersect,
    build_bvh,
    bvh_build,
    bvh_layout,
    bvh_traversal,
    embree_intersect,
    intersect,
    occluded,
)
from shadelab.trace.bvh_layout import COUNT, HI, LO, REF, ROW_SLOTS, WIDTH
from shadelab.trace.simd import LANES
from shadelab.trace.surface import offset_origin

HERE = Path(__file__).resolve().parent
BUNNIES = (
    HERE.parent.parent / "shared" / "data" / "meshes" / "stanford-bunny.obj",  # 69k triangles
    HERE / "data" / "meshes" / "bun_zipper_res4.ply",  # the coarsest Stanford bunny, always present
)


def random_rays(rng, center, radius, n):
    """Rays from a shell around ``center`` toward random points near it: (origins, directions)."""
    origins = center + rng.normal(size=(n, 3)) * radius
    targets = center + rng.normal(size=(n, 3)) * radius * 0.3
    return origins, targets - origins


@pytest.fixture(scope="module")
def bunny():
    path = next(p for p in BUNNIES if p.exists())
    mesh = trimesh.load(path, process=False)
    return np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)


def test_bvh_matches_brute_force_on_random_triangles():
    rng = np.random.default_rng(0)
    centers = rng.uniform(-1, 1, size=(300, 1, 3))
    positions = (centers + rng.normal(scale=0.15, size=(300, 3, 3))).reshape(-1, 3)
    faces = np.arange(900).reshape(-1, 3)
    o, d = random_rays(rng, np.zeros(3), 1.5, 4000)
    t_ref, f_ref, uv_ref = brute_force_intersect(positions, faces, o, d)
    t, f, uv = intersect(build_bvh(positions, faces), o, d)
    assert 0.3 < (f_ref >= 0).mean() < 0.99
    np.testing.assert_array_equal(f, f_ref)
    hit = f >= 0
    np.testing.assert_allclose(t[hit], t_ref[hit], rtol=1e-12)
    np.testing.assert_allclose(uv[hit], uv_ref[hit], atol=1e-12)
    assert np.all(np.isinf(t[~hit]))


def test_triangle_groups_hold_each_leaf_slots_corner_and_edges_as_numpy_computes_them(bunny):
    """groups[g, :, j] is v0, e1, e2 (NumPy's arithmetic, bit for bit) of the face in the leaf slot of
    lane g LANES + j, and zeros in padding lanes."""
    positions, faces = bunny
    bvh = build_bvh(positions, faces)
    v0, v1, v2 = (positions[faces[bvh.tri_face, k]] for k in range(3))
    e1, e2 = v1 - v0, v2 - v0
    rows = np.concatenate([v0, e1, e2], axis=1)  # (F, 9) in leaf order
    by_lane = np.zeros((len(bvh.lane_slot), rows.shape[1]))
    used = bvh.lane_slot >= 0
    by_lane[used] = rows[bvh.lane_slot[used]]
    expected = by_lane.reshape(len(bvh.groups), LANES, -1).transpose(0, 2, 1)
    np.testing.assert_array_equal(bvh.groups, expected)
    assert (~used).any()  # padding lanes are there and zero


def test_bvh_structure_covers_every_face_once(bunny):
    positions, faces = bunny
    bvh = build_bvh(positions, faces)
    assert sorted(bvh.tri_face.tolist()) == list(range(len(faces)))
    leaves = bvh.node_count > 0
    assert bvh.node_count[leaves].sum() == len(faces)
    # every leaf box contains its triangles
    for node in np.flatnonzero(leaves)[::50]:
        first, n = bvh.node_first[node], bvh.node_count[node]
        verts = positions[faces[bvh.tri_face[first : first + n]]].reshape(-1, 3)
        assert np.all(verts >= bvh.node_bounds[node, :3]) and np.all(verts <= bvh.node_bounds[node, 3:])
    # every interior box contains its children's boxes
    inner = np.flatnonzero(~leaves)
    for child in (bvh.node_first[inner], bvh.node_first[inner] + 1):
        assert np.all(bvh.node_bounds[child, :3] >= bvh.node_bounds[inner, :3])
        assert np.all(bvh.node_bounds[child, 3:] <= bvh.node_bounds[inner, 3:])
    assert bvh.depth < 64


def test_bvh_closest_hits_agree_with_embree_on_the_bunny(bunny):
    positions, faces = bunny
    rng = np.random.default_rng(1)
    center = positions.mean(axis=0)
    radius = float(np.linalg.norm(positions.max(0) - positions.min(0)))
    o, d = random_rays(rng, center, radius * 0.5, 20000)
    t, f, _ = intersect(build_bvh(positions, faces), o, d)
    t_e, f_e, _, _ = embree_intersect(positions, faces, o, d)
    assert 0.3 < (f_e >= 0).mean() < 0.95
    # Embree is single precision: rays grazing an edge may pick a neighbour; the distance agrees.
    # A face and its duplicates (the same three vertices: 31 in the coarse bunny) are the same hit;
    # a miss (-1) maps to the appended -1.
    _, same_vertices = np.unique(np.sort(faces, axis=1), axis=0, return_inverse=True)
    same_vertices = np.append(same_vertices, -1)
    assert (same_vertices[f] == same_vertices[f_e]).mean() > 0.998
    both = (f >= 0) & (f_e >= 0)
    assert ((f >= 0) != (f_e >= 0)).mean() < 1e-3
    np.testing.assert_allclose(t[both], t_e[both], rtol=1e-4, atol=1e-6)


def test_shadow_queries(bunny):
    positions, faces = bunny
    bvh = build_bvh(positions, faces)
    rng = np.random.default_rng(2)
    center = positions.mean(axis=0)
    o, d = random_rays(rng, center, 0.1, 5000)
    t, f, _ = intersect(bvh, o, d)
    hit = f >= 0
    assert hit.any() and (~hit).any()
    assert not occluded(bvh, o[hit], d[hit], t[hit] * (1 - 1e-6)).any()
    assert occluded(bvh, o[hit], d[hit], t[hit] * (1 + 1e-6)).all()
    assert not occluded(bvh, o[~hit], d[~hit]).any()


def test_rays_leaving_a_surface_do_not_hit_it_again():
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=3.0)
    positions, faces = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    positions = positions + np.array([100.0, -50.0, 20.0])  # far from the origin: larger rounding errors
    bvh = build_bvh(positions, faces)
    rng = np.random.default_rng(3)
    n = 20000
    face = rng.integers(0, len(faces), n)
    b = rng.dirichlet(np.ones(3), n)
    p = np.einsum("nk,nkj->nj", b, positions[faces[face]])
    ng = np.asarray(sphere.face_normals)[face]
    w = rng.normal(size=(n, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    grazing = ng * 1e-4 * np.sign(np.sum(w * ng, axis=1, keepdims=True))
    w = w - ng * np.sum(w * ng, axis=1, keepdims=True) + grazing  # nearly tangent directions, both sides
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    origins = np.array([offset_origin(tuple(p[i]), tuple(ng[i]), tuple(w[i])) for i in range(n)])
    t, f, _ = intersect(bvh, origins, w)
    outward = np.sum(w * ng, axis=1) > 0
    assert not (f[outward] >= 0).any(), "a ray leaving a convex surface hit it"
    assert (f[~outward] >= 0).all() and not (f[~outward] == face[~outward]).any()


def _row_children(bvh, node):
    """The binary descendants that the traversal row of interior node ``node`` groups (reference)."""
    kids = [int(bvh.node_first[node]), int(bvh.node_first[node]) + 1]
    while len(kids) < WIDTH:
        inner = [k for k in kids if bvh.node_count[k] == 0]
        if not inner:
            break
        lo, hi = bvh.node_bounds[inner, :3], bvh.node_bounds[inner, 3:]
        e = hi - lo
        widest = inner[int(np.argmax(e[:, 0] * e[:, 1] + e[:, 1] * e[:, 2] + e[:, 2] * e[:, 0]))]
        at = kids.index(widest)
        kids[at : at + 1] = [int(bvh.node_first[widest])]
        kids.append(int(bvh.node_first[widest]) + 1)
    return kids


def test_traversal_rows_group_four_children_with_boxes_rounded_outward(bunny):
    bvh = build_bvh(*bunny)
    assert bvh.nodes.shape[1] == ROW_SLOTS and bvh.nodes.ctypes.data % 64 == 0
    assert np.shares_memory(bvh.nodes, bvh.links)
    scale = np.abs(bvh.node_bounds).max()
    row_node = {0: 0}
    seen_leaves = 0
    for row in range(bvh.nodes.shape[0]):
        kids = _row_children(bvh, row_node[row])
        for c in range(WIDTH):
            box = np.array(
                [bvh.nodes[row, LO + WIDTH * a + c] for a in range(3)]
                + [bvh.nodes[row, HI + WIDTH * a + c] for a in range(3)],
                np.float64,
            )
            ref, n = int(bvh.links[row, REF + c]), int(bvh.links[row, COUNT + c])
            if c >= len(kids):  # an empty slot: an inverted box
                assert np.all(box[:3] == np.inf) and np.all(box[3:] == -np.inf)
                continue
            k = kids[c]
            assert np.all(box[:3] <= bvh.node_bounds[k, :3]) and np.all(box[3:] >= bvh.node_bounds[k, 3:])
            assert np.abs(box - bvh.node_bounds[k]).max() < 1e-6 * scale
            if bvh.node_count[k] > 0:
                # the leaf's groups: its triangles in leaf order, then padding lanes
                first, count = int(bvh.node_first[k]), int(bvh.node_count[k])
                assert n == -(-count // LANES)
                lanes = bvh.lane_slot[(-ref - 1) * LANES : (-ref - 1 + n) * LANES]
                np.testing.assert_array_equal(lanes[:count], np.arange(first, first + count))
                assert np.all(lanes[count:] == -1)
                seen_leaves += 1
            else:
                assert n == 0 and ref not in row_node
                row_node[ref] = k
    assert len(row_node) == bvh.nodes.shape[0]  # every row is some row's child, the root's excepted
    assert seen_leaves == int((bvh.node_count > 0).sum())
    assert bvh.nodes.shape[0] < 0.55 * int((bvh.node_count == 0).sum())  # half the binary interior nodes


def test_the_one_pass_rows_are_the_numpy_reference_s_bytes(bunny):
    from shadelab.trace.bvh_layout import pack_rows, pack_rows_reference, row_children, subset_bounds

    bvh = build_bvh(*bunny)
    child, child_row = row_children(bvh.node_bounds, bvh.node_first, bvh.node_count)
    leaf_groups = -(-bvh.node_count // LANES)
    chosen = np.random.default_rng(3).random(len(bvh.tri_face)) < 0.4  # boxes of a subset, some empty
    subset, inside = subset_bounds(bvh.node_first, bvh.node_count, *bunny, bvh.tri_face, chosen)
    assert (inside == 0).any()
    for bounds in (bvh.node_bounds, subset, np.nextafter(bvh.node_bounds, 0.0)):
        fast = pack_rows(child, child_row, bounds, bvh.node_first, leaf_groups)
        reference = pack_rows_reference(child, child_row, bounds, bvh.node_first, leaf_groups)
        assert fast[0].tobytes() == reference[0].tobytes()
        assert np.shares_memory(fast[0], fast[1]) and fast[0].ctypes.data % 64 == 0


@nb.njit(**JIT)  # the traversal's flags: the scalar test's p i - o i is a fused multiply-add there
def _compare_entries(nodes, o, d, t_max):
    """Each child's entry distance from bvh.row_entries (SIMD) against the scalar bvh.child_entry (BIG for a
    miss read as +inf), over every row and ray. Returns (differing, entered, entered at t < 0) counts."""
    differing, entered, negative = 0, 0, 0
    for k in range(o.shape[0]):
        inverse = bvh_traversal.safe_inverse
        i = (inverse(d[k, 0]), inverse(d[k, 1]), inverse(d[k, 2]))
        oi = (o[k, 0] * i[0], o[k, 1] * i[1], o[k, 2] * i[2])
        near = bvh_traversal.near_planes(i[0], i[1], i[2])
        for row in range(nodes.shape[0]):
            fast = bvh_traversal.row_entries(nodes, row, near, oi, i, t_max[k])
            for c in range(bvh_layout.WIDTH):
                ref = bvh_traversal.child_entry(nodes, row, c, near, oi, i, t_max[k])
                ref = np.inf if ref >= bvh_traversal.BIG else ref
                differing += fast[c] != ref  # bit for bit
                if fast[c] < np.inf:
                    entered += 1
                    negative += fast[c] < 0.0
    return differing, entered, negative


def test_simd_row_entries_equal_the_scalar_box_test(bunny):
    bvh = build_bvh(*bunny)
    rng = np.random.default_rng(3)
    n = 300
    o = rng.normal(size=(n, 3)) * np.ptp(bunny[0], axis=0) * 0.3 + bunny[0].mean(0)
    d = rng.normal(size=(n, 3))
    d[:20, 0] = 0.0  # axis-parallel rays: 1/d clamped
    d[20:40, 1:] = 0.0
    t_max = np.where(rng.random(n) < 0.5, bvh_traversal.BIG, rng.random(n) * np.ptp(bunny[0]) * 0.5)
    differing, entered, negative = _compare_entries(bvh.nodes, o, d, t_max)
    assert differing == 0
    assert entered > 1000 and entered < 0.5 * n * bvh.nodes.shape[0] * WIDTH and negative == 0


@nb.njit(**JIT)  # the traversal's flags, under which both tests contract products into fused multiply-adds
def _compare_groups(groups, o, d, t_max):
    """bvh.group_hit (SIMD) against bvh.group_hit_reference (scalar) for every group and ray.
    Returns (differing results, hits)."""
    differing, hits = 0, 0
    for k in range(o.shape[0]):
        for g in range(groups.shape[0]):
            ox, oy, oz, dx, dy, dz = o[k, 0], o[k, 1], o[k, 2], d[k, 0], d[k, 1], d[k, 2]
            fast = bvh_traversal.group_hit(groups, g, ox, oy, oz, dx, dy, dz, t_max[k])
            ref = bvh_traversal.group_hit_reference(groups, g, ox, oy, oz, dx, dy, dz, t_max[k])
            if fast[0] < np.inf:
                hits += 1
                differing += fast != ref  # bit for bit: t, lane, u, v
            else:
                differing += ref[0] < np.inf
            differing += bvh_traversal.group_blocks(groups, g, ox, oy, oz, dx, dy, dz, t_max[k]) != (
                ref[0] < np.inf
            )
    return differing, hits


def test_simd_triangle_groups_equal_the_scalar_test(bunny):
    positions, faces = bunny
    bvh = build_bvh(positions, faces)
    assert bvh.groups.shape[1:] == (9, LANES) and bvh.groups.ctypes.data % 64 == 0
    assert 0.8 < (bvh.lane_slot >= 0).mean() <= 1.0  # the SAH fills groups (leaf cost counted in groups)
    rng = np.random.default_rng(5)
    n = 400
    centre = positions.mean(0)
    o = rng.normal(size=(n, 3)) * np.ptp(positions, axis=0) * 0.3 + centre
    d = centre + rng.normal(size=(n, 3)) * np.ptp(positions, axis=0) * 0.1 - o  # toward the bunny
    t_max = np.where(rng.random(n) < 0.5, bvh_traversal.BIG, rng.random(n) * 1.5)
    differing, hits = _compare_groups(bvh.groups, o, d, t_max)
    assert differing == 0
    assert hits > 300  # each ray meets the surface about twice
    # the lanes hold the mesh's triangles (v0, e1, e2); padding lanes have zero edges
    filled = bvh.lane_slot >= 0
    by_lane = bvh.groups.transpose(0, 2, 1).reshape(-1, 9)
    v0, v1, v2 = (positions[faces[bvh.lane_face[filled], k]] for k in range(3))
    e1, e2 = v1 - v0, v2 - v0
    np.testing.assert_array_equal(by_lane[filled], np.concatenate([v0, e1, e2], axis=1))
    assert np.all(by_lane[~filled, 3:] == 0.0)


def test_a_single_triangle_tree_is_hit_and_casts_shadows():
    positions = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    bvh = build_bvh(positions, np.array([[0, 1, 2]]))
    assert bvh.nodes.shape == (1, ROW_SLOTS)  # one row: the leaf and three empty slots
    o = np.array([[0.25, 0.25, 1.0], [2.0, 2.0, 1.0]])
    d = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    t, f, uv = intersect(bvh, o, d)
    assert f.tolist() == [0, -1]
    np.testing.assert_allclose(t[0], 1.0)
    np.testing.assert_allclose(uv[0], [0.25, 0.25])
    assert occluded(bvh, o, d).tolist() == [True, False]
    assert occluded(bvh, o, d, 0.5).tolist() == [False, False]


def room_with_fine_sphere(subdivisions: int = 5):
    """A closed 2 m cube of 12 triangles around an icosphere of radius 0.3 m (20 4^s triangles)."""
    room = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.3)
    positions = np.concatenate([room.vertices, sphere.vertices + [0.2, -0.3, 0.1]])
    faces = np.concatenate([room.faces, sphere.faces + len(room.vertices)])
    return positions, faces, len(room.faces)


def test_split_keys_are_centroids_and_log2_box_areas():
    v0 = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    v1 = np.array([[2.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    v2 = np.array([[0.0, 3.0, 0.0], [2.0, 0.0, 0.0]])  # the second one is a segment: a box of no area
    lo, hi = np.minimum(np.minimum(v0, v1), v2), np.maximum(np.maximum(v0, v1), v2)
    keys = bvh_build.split_keys((v0 + v1 + v2) / 3, lo, hi)
    np.testing.assert_allclose(keys[:, :3], [[2 / 3, 1.0, 0.0], [1.0, 0.0, 0.0]])
    assert keys[0, bvh_build.SIZE_KEY] == pytest.approx(np.log2(6.0))  # 2 x 3 box
    scene = (2.0 + 3.0) ** 2  # the scene box's edge sum, squared
    assert keys[1, bvh_build.SIZE_KEY] == pytest.approx(np.log2(scene) - 60)


def test_the_one_pass_triangle_keys_are_numpy_s_bit_for_bit(bunny):
    room, room_faces, _ = room_with_fine_sphere()
    fine_room, fine_faces, _ = room_with_fine_sphere(6)  # 81,932 faces: read in runs side by side
    assert len(fine_faces) // 4096 > 1
    rng = np.random.default_rng(4)
    soup = rng.uniform(-3.0, 3.0, (900, 3)) * rng.uniform(1e-6, 1.0, (900, 1))  # sizes 2^20 apart
    meshes = [bunny, (room, room_faces), (fine_room, fine_faces), (soup, np.arange(900).reshape(-1, 3))]
    for positions, faces in meshes:
        positions = np.ascontiguousarray(positions, np.float64)
        faces = np.ascontiguousarray(faces, np.int64)
        for fast, reference in zip(
            bvh_build.triangle_keys(positions, faces), _tree_inputs(positions, faces), strict=True
        ):
            assert fast.dtype == reference.dtype
            np.testing.assert_array_equal(fast, reference)


def test_size_splits_part_a_room_from_the_fine_mesh_inside_it():
    positions, faces, n_room = room_with_fine_sphere()
    bvh = build_bvh(positions, faces)
    # the root's two children: the room's 12 large triangles alone, and the sphere
    kids = bvh.node_first[0], bvh.node_first[0] + 1
    subtree_faces = []
    for kid in kids:
        stack, found = [kid], []
        while stack:
            node = stack.pop()
            first, count = bvh.node_first[node], bvh.node_count[node]
            if count > 0:
                found += bvh.tri_face[first : first + count].tolist()
            else:
                stack += [bvh.node_first[node], bvh.node_first[node] + 1]
        subtree_faces.append(sorted(found))
    assert sorted(subtree_faces, key=len)[0] == list(range(n_room))
    # and the tree still finds what brute force finds, walls and sphere alike
    rng = np.random.default_rng(5)
    o = rng.uniform(-0.9, 0.9, size=(3000, 3))
    d = rng.normal(size=(3000, 3))
    t_ref, f_ref, _ = brute_force_intersect(positions, faces, o, d)
    t, f, _ = intersect(bvh, o, d)
    np.testing.assert_array_equal(f, f_ref)
    assert 0.05 < (f >= n_room).mean() < 0.5


def test_the_stored_normal_test_agrees_with_textbook_moller_trumbore():
    rng = np.random.default_rng(11)
    n = 20000
    v0, e1, e2 = rng.normal(size=(3, n, 3))
    nrm = np.cross(e1, e2)
    o = rng.normal(size=(n, 3)) * 2.0
    d = v0 + 0.3 * e1 + 0.3 * e2 + rng.normal(size=(n, 3)) * 0.2 - o  # toward points in or near each
    t_max = np.where(rng.random(n) < 0.3, rng.random(n), bvh_traversal.BIG)
    stored, textbook = _both_tests(v0, e1, e2, nrm, o, d, t_max)
    hit = textbook[:, 0] < bvh_traversal.BIG
    assert 0.2 < hit.mean() < 0.8
    # the same rays hit, except within rounding of an edge or of t_max
    assert np.count_nonzero(hit != (stored[:, 0] < bvh_traversal.BIG)) <= 2
    both = hit & (stored[:, 0] < bvh_traversal.BIG)
    np.testing.assert_allclose(stored[both], textbook[both], rtol=1e-9, atol=1e-12)


@nb.njit(**JIT)
def _both_tests(v0, e1, e2, nrm, o, d, t_max):
    out = np.empty((v0.shape[0], 3))
    ref = np.empty((v0.shape[0], 3))
    for k in range(v0.shape[0]):
        a, b, c, m = v0[k], e1[k], e2[k], nrm[k]
        ox, oy, oz, dx, dy, dz, tm = o[k, 0], o[k, 1], o[k, 2], d[k, 0], d[k, 1], d[k, 2], t_max[k]
        out[k] = bvh_traversal.triangle_test(
            a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2], m[0], m[1], m[2], ox, oy, oz, dx, dy, dz, tm
        )
        ref[k] = bvh_traversal.moller_trumbore(
            a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2], ox, oy, oz, dx, dy, dz, tm
        )
    return out, ref


def _tree_inputs(positions, faces):
    v0, v1, v2 = (positions[faces[:, k]] for k in range(3))
    lo, hi = np.minimum(np.minimum(v0, v1), v2), np.maximum(np.maximum(v0, v1), v2)
    return lo, hi, bvh_build.split_keys((v0 + v1 + v2) / 3.0, lo, hi)


@pytest.mark.parametrize("grain", [1, 300, 5000, 10**9])
def test_the_parallel_build_makes_the_serial_build_s_tree_bit_for_bit(bunny, grain):
    room, room_faces, _ = room_with_fine_sphere()
    cases = [bunny, (room, room_faces), (np.zeros((3, 3)), np.array([[0, 1, 2]]))]
    rng = np.random.default_rng(2)
    corners = rng.uniform(-1.0, 1.0, (3 * 2000, 3))
    corners[:1500] = corners[0]  # a pile of coincident triangles: keys alike, halved lists
    cases.append((corners, np.arange(len(corners)).reshape(-1, 3)))
    for positions, faces in cases:
        records = bvh_build.records_of(*_tree_inputs(positions, faces))
        serial = bvh_build.build_tree(records.copy())
        parallel = bvh_build.build_tree_parallel(records.copy(), grain, 2)
        for a, b in zip(serial[:4], parallel[:4], strict=True):
            assert a.dtype == b.dtype
            np.testing.assert_array_equal(a, b)
        assert serial[4] == parallel[4]


def test_a_large_mesh_is_built_on_every_thread_into_the_same_bvh(bunny, monkeypatch):
    from shadelab.trace import bvh as bvh_module

    positions, faces = bunny
    serial = build_bvh(positions, faces)
    calls = []
    parallel_build = bvh_module.build_tree_parallel
    monkeypatch.setattr(bvh_module, "PARALLEL_MIN_FACES", 1)
    monkeypatch.setattr(
        bvh_module, "build_tree_parallel", lambda *a: calls.append(a[1]) or parallel_build(*a)
    )
    if nb.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("one Numba thread: build_bvh builds on it alone")
    previous = nb.get_num_threads()
    nb.set_num_threads(2)
    try:
        parallel = build_bvh(positions, faces)
    finally:
        nb.set_num_threads(previous)
    assert calls and calls[0] >= 1024
    for field in ("node_bounds", "node_first", "node_count", "tri_face", "nodes", "groups", "lane_slot"):
        np.testing.assert_array_equal(getattr(serial, field), getattr(parallel, field), err_msg=field)
    assert serial.depth == parallel.depth


def test_tree_bounds_give_the_builds_node_boxes_again(bunny):
    """A scene's preparation lets the binary tree's boxes go; tree_bounds computes them again from the
    triangles, bit for bit those of the build (padding included)."""
    from shadelab.trace.bvh import tree_bounds

    positions, faces = bunny
    bvh = build_bvh(positions, faces)
    again = tree_bounds(bvh, positions, faces, bvh.tri_face)
    np.testing.assert_array_equal(again, bvh.node_bounds)
    assert again.dtype == np.float64 and again.shape == bvh.node_bounds.shape


def test_a_bvh_packed_without_its_boxes_is_the_same_bvh(bunny):
    """packed_bvh(keep_bounds=False), as the preparation packs its BVH: the same rows and groups, and
    node_bounds None."""
    from shadelab.trace.bvh import build_binary_tree, packed_bvh

    positions, faces = bunny
    kept = packed_bvh(positions, faces, build_binary_tree(positions, faces))
    without = packed_bvh(positions, faces, build_binary_tree(positions, faces), keep_bounds=False)
    assert without.node_bounds is None and kept.node_bounds is not None
    for name in ("node_first", "node_count", "tri_face", "nodes", "groups", "lane_slot"):
        np.testing.assert_array_equal(getattr(without, name), getattr(kept, name))
