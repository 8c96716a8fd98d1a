"""Which triangles can block a light sample's shadow ray: the rest are left out of its traversal.

Next-event estimation joins a surface point p to a point q on an emissive triangle and asks whether
anything lies between them (:func:`shadelab.trace.surface.area_light_sample`). Both ends are points of
the scene's surfaces, each moved off its surface toward the other (``OFFSET_EPS``). Two kinds of
triangle can never lie strictly between such ends, and the shadow rays skip them:

- **Faces on the scene's convex hull.** A face whose plane has every vertex of the scene on one side
  (a supporting plane: the walls, floor or ceiling of a room that encloses everything else) bounds a
  convex set that holds every surface point. A segment between two points of a convex set stays in
  it, so it meets the plane only at an end, which the offsets keep off it. Found from the hull
  (Qhull, through ``scipy.spatial.ConvexHull``): a face is on it when a hull facet at one of its
  corners has its normal (to 1e-9) and its three corners lie on that facet's plane.
- **Faces behind every emitter.** For one-sided emitters (a light sample is taken only from the
  front, ``cos_l > 0``), p lies in front of the emitter's plane and q's offset end just in front of
  it, so the segment is strictly in front. A face with no corner in front of any emitter's plane (a
  ceiling above a ceiling light, the light's own triangles) cannot meet it. Applied when the emitters
  lie on at most MAX_EMITTER_PLANES planes.

"On a plane" allows PLANE_EPS x (1 + the largest coordinate), a hundredth of the offsets. Point,
spot and directional lights' shadow rays test every triangle: their light may lie outside the hull.

Dropping a face that cannot occlude changes no shadow ray's answer, so the image is the same bit for
bit (on the Cornell box 24 of 36 triangles remain: the floor stays, since the large box reaches below
it).
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from ..brdf.jit import JIT, PARALLEL_JIT
from ..scene.normals import corner_edges
from .bvh import BVH, box_pad, build_bvh, padded, tree_bounds
from .bvh_layout import COUNT, REF, ROW_SLOTS, WIDTH, _aligned_empty, pack_rows, row_children, subset_bounds
from .simd import LANES, TRIANGLE_COMPONENTS

PLANE_EPS = 1e-9  # relative: OFFSET_EPS (scene.illumination) is 1e-7
NORMAL_EPS = 1e-9  # largest difference of unit normals for a face to lie on a hull facet's plane
ANGLE_EPS = 1e-9  # radians: a vertex's corner angles add up to at most 2 pi + ANGLE_EPS on a convex mesh
MAX_EMITTER_PLANES = 8


def emitter_occluders(
    positions: np.ndarray,
    faces: np.ndarray,
    face_normals: np.ndarray,
    emit_faces: np.ndarray,
    emitters_one_sided: bool,
    on_hull=None,
) -> np.ndarray:
    """(F,) bool: the faces a shadow ray toward an emissive triangle must test (see module docstring).

    positions : (V, 3) world, metres; faces : (F, 3) int vertex indices; face_normals : (F, 3) unit
    geometric normals; emit_faces : (K,) the emissive faces; emitters_one_sided : no emissive face's
    material is two-sided; on_hull : a function returning :func:`scene_hull_faces` of the same
    geometry, when the caller keeps it (it depends on the geometry alone), else None. All True when
    no face can be left out.
    """
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    keep = np.ones(len(faces), dtype=bool)
    if len(faces) == 0 or len(emit_faces) == 0:
        return keep
    if on_hull is None:
        keep &= ~scene_hull_faces(positions, faces, face_normals)
    else:
        keep &= ~on_hull()
    if emitters_one_sided:
        used = used_vertices(faces, len(positions))
        eps = PLANE_EPS * (1.0 + float(np.abs(positions[used]).max()))
        keep &= ~behind_emitters(positions, faces, face_normals, emit_faces, eps)
    return keep


def scene_hull_faces(positions: np.ndarray, faces: np.ndarray, face_normals: np.ndarray) -> np.ndarray:
    """(F,) bool: the faces (F, 3) on a supporting plane of every vertex they use (:func:`hull_faces`
    with the tolerance of :func:`emitter_occluders`)."""
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if len(faces) == 0:
        return np.zeros(0, dtype=bool)
    used = used_vertices(faces, len(positions))
    eps = PLANE_EPS * (1.0 + float(np.abs(positions[used]).max()))
    return hull_faces(positions, faces, face_normals, used, eps)


def used_vertices(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """(U,) int64 the vertices that faces (F, 3) use, in increasing order (``np.unique(faces)``)."""
    used = np.zeros(n_vertices, dtype=bool)
    used[faces.ravel()] = True
    return np.flatnonzero(used)


def unique_rows(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unique rows of points (N, 3) in lexicographic order, (N,) the row of each point):
    ``np.unique(points, axis=0, return_inverse=True)``, through one lexicographic sort."""
    if len(points) == 0:
        return points[:0], np.zeros(0, np.int64)
    order = np.lexsort((points[:, 2], points[:, 1], points[:, 0]))
    ordered = np.take(points, order, axis=0)  # rows in another order: faster than points[order]
    new = np.ones(len(points), dtype=bool)
    new[1:] = np.any(ordered[1:] != ordered[:-1], axis=1)
    inverse = np.empty(len(points), np.int64)
    inverse[order] = np.cumsum(new) - 1
    return ordered[new], inverse


EXTREME_DIRECTIONS = np.array(
    [(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)],
    dtype=np.float64,
)  # the 26 directions to the faces, edges and corners of a cube
INSIDE_CHUNK = 1 << 16  # points per (chunk, facets) product in inside_extreme_hull


def inside_extreme_hull(points: np.ndarray, eps: float) -> np.ndarray:
    """(N,) bool: the points (N, 3) more than eps inside the convex hull of the points extreme along
    EXTREME_DIRECTIONS (Akl and Toussaint's heuristic), which is inside the hull of all: none of them is
    a vertex of it or within eps of its planes. All False when those few points span no volume."""
    extreme = np.unique([np.argmax(points @ d) for d in EXTREME_DIRECTIONS]) if len(points) else []
    inside = np.zeros(len(points), dtype=bool)
    if len(extreme) < 4:
        return inside
    from scipy.spatial import ConvexHull, QhullError

    try:
        inner = ConvexHull(points[extreme])
    except (QhullError, ValueError):
        return inside
    normals, offsets = inner.equations[:, :3].T.copy(), inner.equations[:, 3]  # n.x + offset <= 0 inside
    for start in range(0, len(points), INSIDE_CHUNK):
        chunk = points[start : start + INSIDE_CHUNK]
        inside[start : start + INSIDE_CHUNK] = (chunk @ normals + offsets).max(axis=1) < -eps
    return inside


def hull_faces(positions, faces, face_normals, used, eps) -> np.ndarray:
    """(F,) bool: faces that lie on a supporting plane of the vertices ``used`` (see module docstring);
    all False when the vertices span no volume (Qhull cannot build a hull of a flat scene)."""
    return hull_sides(positions, faces, face_normals, used, eps) != 0


def hull_sides(positions, faces, face_normals, used, eps) -> np.ndarray:
    """(F,) int8: +1 for a face on a supporting plane of the vertices ``used`` whose normal points out
    of their hull, -1 for one whose normal points in, 0 for a face on no such plane (all 0 when the
    vertices span no volume)."""
    from scipy.spatial import ConvexHull, QhullError

    # no vertex more than eps inside the hull of a few extreme points is on the hull of all, nor any
    # face with such a corner on a supporting plane: they point to a last "point" on no facet
    candidates = used[~inside_extreme_hull(positions[used], eps)]
    # meshes share corners by position, not index (each file has its own vertices): one point each
    points, point_of = unique_rows(positions[candidates])
    corner_point = np.full(len(positions), len(points), np.int64)
    corner_point[candidates] = point_of.ravel()
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return np.zeros(len(faces), dtype=np.int8)
    # the facets at each point (CSR by point index)
    facet_point = hull.simplices.ravel()
    by_point = np.argsort(facet_point, kind="stable")
    starts = np.searchsorted(facet_point[by_point], np.arange(len(points) + 2))
    return _on_facet_plane(
        np.ascontiguousarray(positions, dtype=np.float64),
        faces,
        corner_point[faces],
        np.ascontiguousarray(face_normals, dtype=np.float64),
        np.ascontiguousarray(hull.equations, dtype=np.float64),
        starts.astype(np.int64),
        (by_point // 3).astype(np.int64),
        eps,
    )


@nb.njit(**JIT)
def _on_facet_plane(positions, faces, face_points, face_normals, equations, starts, incident, eps):
    """(F,) int8: +1 (-1) where a facet at one of the face's corners has the face's normal (its
    opposite) to NORMAL_EPS per component and the three corners on its plane (to eps).
    face_points : (F, 3) the hull's point at each corner; equations : (H, 4) the facets' outward
    unit normals and offsets (n.x + offset <= 0 inside); starts, incident : the facets at point i
    are incident[starts[i]:starts[i + 1]]."""
    out = np.zeros(faces.shape[0], np.int8)
    for f in range(faces.shape[0]):
        n = face_normals[f]
        for corner in range(3):
            i = face_points[f, corner]
            for k in range(starts[i], starts[i + 1]):
                e = equations[incident[k]]
                same = max(abs(e[0] - n[0]), max(abs(e[1] - n[1]), abs(e[2] - n[2]))) <= NORMAL_EPS
                opposite = max(abs(e[0] + n[0]), max(abs(e[1] + n[1]), abs(e[2] + n[2]))) <= NORMAL_EPS
                if not (same or opposite):
                    continue
                on = True
                for c in range(3):
                    p = positions[faces[f, c]]
                    if abs(e[0] * p[0] + e[1] * p[1] + e[2] * p[2] + e[3]) > eps:
                        on = False
                if on:
                    out[f] = 1 if same else -1
                    break
            if out[f] != 0:
                break
    return out


def closed_convex_sides(positions, faces, face_normals, eps):
    """:func:`hull_sides` of one mesh's faces (F, 3), from its edges alone where they decide it.
    Returns (decided, sides (F,) int8):

    - all +1 (all -1): the mesh is closed (each directed edge once, its reverse once), connected,
      every face's neighbours' far corners lie behind (in front of) its plane or on it to eps, one
      at least strictly, and no vertex's corner angles add up to more than 2 pi: a locally convex
      closed surface, hence the boundary of a convex body, its faces on its hull;
    - all 0: a face has a neighbour's far corner more than eps in front of its plane and another's
      more than eps behind it, so no supporting plane holds it;
    - undecided (sides all 0) otherwise.
    """
    n_faces, n_vertices = faces.shape[0], positions.shape[0]
    none = np.zeros(n_faces, np.int8)
    if n_faces == 0:
        return False, none
    start, edge_to, edge_face = _directed_edges(faces, n_vertices)
    twin = np.full((n_faces, 3), -1, np.int64)
    flags = np.empty(n_faces, np.int8)
    _neighbour_flags(positions, faces, face_normals, eps, start, edge_to, edge_face, twin, flags)
    above, below = (flags & ABOVE) != 0, (flags & BELOW) != 0
    if np.any(above & below):
        return True, none
    behind, in_front = not above.any(), not below.any()
    if not np.all(flags & CLOSED) or behind == in_front or not (above | below).any():
        return False, none
    if _reached(twin) != n_faces:  # connected: every face reached from face 0 across edges
        return False, none
    angles = np.empty((n_faces, 3))
    _corner_angles(positions, faces, angles)
    angle = np.bincount(faces.reshape(-1), weights=angles.reshape(-1), minlength=n_vertices)  # in order
    if np.any(angle > 2.0 * np.pi + ANGLE_EPS):
        return False, none
    return True, np.full(n_faces, 1 if behind else -1, np.int8)


# a face's flags: its edges' twins are one each; a neighbour's far corner above / below its plane
CLOSED, ABOVE, BELOW = 1, 2, 4


@nb.njit(**JIT)
def _directed_edges(faces, n_vertices):
    """The directed edges a -> b of the faces, by a (CSR): start (V + 1,), edge_to, edge_face (3F,)."""
    n_faces = faces.shape[0]
    start = np.zeros(n_vertices + 1, np.int64)
    for f in range(n_faces):
        for c in range(3):
            start[faces[f, c] + 1] += 1
    for v in range(n_vertices):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    edge_to = np.empty(3 * n_faces, np.int64)
    edge_face = np.empty(3 * n_faces, np.int64)
    for f in range(n_faces):
        for c in range(3):
            a = faces[f, c]
            edge_to[fill[a]] = faces[f, (c + 1) % 3]
            edge_face[fill[a]] = f
            fill[a] += 1
    return start, edge_to, edge_face


@nb.njit(**JIT)
def _face_flags(f, positions, faces, face_normals, eps, start, edge_to, edge_face, twin):
    """Face f's flags (CLOSED, ABOVE, BELOW); twin[f, c] the face across its edge c or -1."""
    closed, above, below = True, False, False
    for c in range(3):
        a, b = faces[f, c], faces[f, (c + 1) % 3]
        same, reverse, g = 0, 0, -1
        for k in range(start[a], start[a + 1]):
            same += edge_to[k] == b
        for k in range(start[b], start[b + 1]):
            if edge_to[k] == a:
                reverse += 1
                g = edge_face[k]
        if same != 1 or reverse != 1:
            closed = False
        if g < 0:
            continue
        twin[f, c] = g
        w = faces[g, 0] + faces[g, 1] + faces[g, 2] - a - b  # the far corner of g
        s = 0.0
        for j in range(3):
            s += face_normals[f, j] * (positions[w, j] - positions[a, j])
        above |= s > eps
        below |= s < -eps
    return CLOSED * closed + ABOVE * above + BELOW * below


@nb.njit(**PARALLEL_JIT)
def _neighbour_flags(positions, faces, face_normals, eps, start, edge_to, edge_face, twin, flags):
    for f in nb.prange(faces.shape[0]):
        flags[f] = _face_flags(f, positions, faces, face_normals, eps, start, edge_to, edge_face, twin)


@nb.njit(**JIT)
def _reached(twin):
    """How many faces are reached from face 0 across the edges' twins (all of them: connected)."""
    n_faces = twin.shape[0]
    seen = np.zeros(n_faces, np.bool_)
    todo = np.empty(n_faces, np.int64)
    todo[0], seen[0], top, reached = 0, True, 1, 1
    while top > 0:
        top -= 1
        f = todo[top]
        for c in range(3):
            g = twin[f, c]
            if g >= 0 and not seen[g]:
                seen[g] = True
                todo[top] = g
                top += 1
                reached += 1
    return reached


@nb.njit(**JIT)
def _corner_angle(positions, a, b, d):
    """The angle (radians) at corner a of the triangle (a, b, d): atan2(|u x v|, u . v), exact to
    rounding at every angle (:func:`shadelab.scene.normals.corner_angles`' arccos of the cosine,
    enough for normal weights, is off by about 1e-8 near 0 and pi: more than ANGLE_EPS)."""
    ux, uy, uz, vx, vy, vz = corner_edges(positions, a, b, d)
    cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    return np.arctan2(np.sqrt(cx * cx + cy * cy + cz * cz), ux * vx + uy * vy + uz * vz)


@nb.njit(**PARALLEL_JIT)
def _corner_angles(positions, faces, out):
    """out (F, 3): the angle of each face at each of its corners (radians)."""
    for f in nb.prange(faces.shape[0]):
        for c in range(3):
            out[f, c] = _corner_angle(positions, faces[f, c], faces[f, (c + 1) % 3], faces[f, (c + 2) % 3])


def behind_emitters(positions, faces, face_normals, emit_faces, eps) -> np.ndarray:
    """(F,) bool: faces with no corner in front of any emitter's plane (to eps); all False when the
    emissive faces lie on more than MAX_EMITTER_PLANES planes (or on curved surfaces)."""
    normals = face_normals[emit_faces]
    offsets = np.einsum("kj,kj->k", normals, positions[faces[emit_faces, 0]])
    planes: list[tuple[np.ndarray, float]] = []
    for n, d in zip(normals, offsets, strict=True):
        if not any(np.abs(n - m).max() <= NORMAL_EPS and abs(d - e) <= eps for m, e in planes):
            if len(planes) == MAX_EMITTER_PLANES:
                return np.zeros(len(faces), dtype=bool)
            planes.append((n, float(d)))
    behind = np.ones(len(faces), dtype=bool)
    for n, d in planes:
        distance = positions[:, 0] * n[0] + positions[:, 1] * n[1] + positions[:, 2] * n[2] - d  # (V,)
        far = np.maximum(np.maximum(distance[faces[:, 0]], distance[faces[:, 1]]), distance[faces[:, 2]])
        behind &= far <= eps
    return behind


class ShadowRows(NamedTuple):
    """The traversal arrays a render reads: nodes, links (M' rows, the BVH's M rows first, so
    closest-hit traversal from row 0 sees the BVH alone) and the tree that light samples' shadow rays
    traverse (shadow_nodes, shadow_links, shadow_groups from row shadow_root), with the stack entries
    its traversal needs (stack_size, see BVH.stack_size); see :func:`shadow_rows`."""

    nodes: np.ndarray
    links: np.ndarray
    shadow_nodes: np.ndarray
    shadow_links: np.ndarray
    shadow_groups: np.ndarray
    shadow_root: int
    stack_size: int


OWN_TREE_MAX = 4096  # occluding triangles for a tree of their own: 768 KiB of groups, in a core's L2


def unpruned_rows(bvh: BVH) -> ShadowRows:
    """The shadow rows of a BVH whose every face can block a light sample: the BVH itself."""
    return ShadowRows(bvh.nodes, bvh.links, bvh.nodes, bvh.links, bvh.groups, 0, bvh.stack_size)


def shadow_rows(
    bvh: BVH,
    positions: np.ndarray,
    faces: np.ndarray,
    occluders: np.ndarray,
    slot_face: np.ndarray | None = None,
) -> ShadowRows:
    """The tree for light samples' shadow rays over the faces with ``occluders`` set ((F,) bool, see
    :func:`emitter_occluders`) of the BVH over the triangles ``positions``, ``faces`` (F, 3).
    slot_face : (F,) int32 the face in ``faces`` of each leaf-order slot, as for
    :func:`~.bvh.packed_bvh` (default ``bvh.tri_face``: the faces the BVH was built over).

    - With every face an occluder, the BVH itself (:func:`unpruned_rows`).
    - Up to OWN_TREE_MAX occluding faces get a BVH of their own.
    - More share the BVH's triangle groups and most of its rows (pruned rows): the rows with a face
      left out below them get a copy after the BVH's rows, with each box shrunk to its occluders (a
      child with none is never entered), linked to the copies of their pruned children and to the
      BVH's own rows elsewhere: a second tree over a million triangles would double the memory the
      traversals read.
    """
    occluders = np.asarray(occluders, dtype=bool)
    slot_face = bvh.tri_face if slot_face is None else slot_face
    if occluders.all():
        return unpruned_rows(bvh)
    if occluders.sum() <= OWN_TREE_MAX:
        own = build_bvh(positions, faces[occluders])
        return ShadowRows(bvh.nodes, bvh.links, own.nodes, own.links, own.groups, 0, own.stack_size)
    positions, faces = np.ascontiguousarray(positions, np.float64), np.ascontiguousarray(faces, np.int64)
    node_bounds = (
        bvh.node_bounds if bvh.node_bounds is not None else tree_bounds(bvh, positions, faces, slot_face)
    )
    slot_in = occluders[slot_face]
    bounds, inside = subset_bounds(bvh.node_first, bvh.node_count, positions, faces, slot_face, slot_in)
    padded(bounds, box_pad(node_bounds))  # the subset's boxes, padded as the whole tree's were
    child, child_row = row_children(node_bounds, bvh.node_first, bvh.node_count)
    copy_of = _pruned_rows(child, child_row, inside, bvh.node_count)
    rows = np.flatnonzero(copy_of >= 0)
    m = len(bvh.nodes)
    extra_nodes, extra_links = pack_rows(
        child[rows], np.where(child_row[rows] >= 0, m + copy_of[np.maximum(child_row[rows], 0)], -1),
        bounds, np.zeros(len(bounds), np.int64), np.zeros(len(bounds), np.int64),
    )  # fmt: skip
    for r_new, r in enumerate(rows):  # the leaves' links and the unpruned rows are the BVH's own
        for c in range(child.shape[1]):
            node, row = child[r, c], child_row[r, c]
            if node >= 0 and (row < 0 or copy_of[row] < 0):
                extra_links[r_new, REF + c] = bvh.links[r, REF + c]
                extra_links[r_new, COUNT + c] = bvh.links[r, COUNT + c] if inside[node] > 0 else 0
    nodes = _aligned_empty((m + len(rows), bvh.nodes.shape[1]), np.float32)
    nodes[:m] = bvh.nodes
    nodes[m:] = extra_nodes
    links = nodes.view(np.int32)
    root = m + int(copy_of[0])
    return ShadowRows(nodes, links, nodes, links, bvh.groups, root, bvh.stack_size)


@nb.njit(**JIT)
def _pruned_rows(child, child_row, inside, count):
    """(R,) int64: for each traversal row the index of its copy among the pruned rows, or -1 for a
    row with every face below it an occluder. A row is pruned when a leaf child has a face left out
    (inside < count) or an interior child's row is pruned; child rows come after their parents."""
    pruned = np.zeros(child.shape[0], np.bool_)
    for r in range(child.shape[0] - 1, -1, -1):
        for c in range(child.shape[1]):
            node, row = child[r, c], child_row[r, c]
            if node < 0:
                continue
            if (row < 0 and inside[node] < count[node]) or (row >= 0 and pruned[row]):
                pruned[r] = True
    copy_of = np.full(child.shape[0], -1, np.int64)
    k = 0
    for r in range(child.shape[0]):
        if pruned[r]:
            copy_of[r] = k
            k += 1
    return copy_of


CONVEX_MIN = OWN_TREE_MAX  # faces of a mesh worth trees without it, when it is convex
MAX_CONVEX_PARTS = 8


class ConvexKernel(NamedTuple):
    """Large convex meshes (parts), and for each the trees of everything else (Aggregate.convex).

    A ray that leaves a face of a convex mesh outward stays in the open half-space beyond that face's
    supporting plane, so it cannot meet the mesh again: it traverses its part's trees, which leave the
    mesh out (in a scene of a large convex mesh in a small room: the room's few triangles).

    face_part : (F,) int32 each face's part, -1 for none; face_outward : (F,) int8 +1 where the face's
    normal points out of its mesh, -1 where it points in, 0 off the parts; face_normals : (F, 3)
    float64 the faces' unit geometric normals (which side of its face a ray leaves by).
    nodes, links, roots, groups : the closest-hit trees, part k's from row roots[k], and their leaves'
        triangle groups; lane_face : the face of each lane of those groups (-1 for padding);
    shadow_nodes, shadow_links, shadow_groups, shadow_roots : the light samples' shadow trees without
        each part (over the light samples' occluders, :func:`emitter_occluders`).
    """

    face_part: np.ndarray
    face_outward: np.ndarray
    face_normals: np.ndarray
    nodes: np.ndarray
    links: np.ndarray
    roots: np.ndarray
    groups: np.ndarray
    lane_face: np.ndarray
    shadow_nodes: np.ndarray
    shadow_links: np.ndarray
    shadow_groups: np.ndarray
    shadow_roots: np.ndarray


def no_convex_parts() -> ConvexKernel:
    """The ConvexKernel of a scene without large convex meshes: empty arrays of the same dtypes, so
    that one compiled tracer serves scenes with and without parts (the queries test the length of
    ``face_part``)."""
    rows = _aligned_empty((0, ROW_SLOTS), np.float32)
    groups = _aligned_empty((0, TRIANGLE_COMPONENTS, LANES), np.float64)
    return ConvexKernel(
        np.zeros(0, np.int32), np.zeros(0, np.int8), np.zeros((0, 3)), rows, rows.view(np.int32),
        np.zeros(0, np.int64), groups, np.zeros(0, np.int32), rows, rows.view(np.int32), groups,
        np.zeros(0, np.int64),
    )  # fmt: skip


class ConvexMesh(NamedTuple):
    """A large convex mesh of the scene (:func:`convex_meshes`): faces (P,) int64 its faces, sides
    (P,) int8 their :func:`hull_sides`, others (F - P,) int64 every other face, tree the BVH over the
    others."""

    faces: np.ndarray
    sides: np.ndarray
    others: np.ndarray
    tree: BVH


def convex_meshes(positions, faces, face_normals, face_mesh) -> list[ConvexMesh]:
    """The meshes (face_mesh (F,) each face's mesh) of at least CONVEX_MIN faces whose faces all lie on
    their own convex hull, up to MAX_CONVEX_PARTS, with everything else at most OWN_TREE_MAX faces,
    each with the closest-hit tree of the rest of the scene; positions, faces (F, 3), face_normals :
    the scene as the kernels number it. Depends on the geometry alone.

    With both bounds at 4096 a scene has one part at most (two only when each mesh has exactly
    4096 faces and nothing else is there); the trees are kept per part all the same, so that the
    bounds can change. A closed mesh is decided from its edges (:func:`closed_convex_sides`, linear
    in its faces); Qhull (:func:`hull_sides`) runs only where they do not decide (an open mesh,
    corners shared by position but not by index), and takes far more than linear time on a mesh
    whose every vertex is on its hull.
    """
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    found = []
    counts = np.bincount(face_mesh) if len(face_mesh) else np.zeros(0, np.int64)
    for mesh in np.flatnonzero(counts >= CONVEX_MIN):
        own = face_mesh == mesh
        if not 0 < (~own).sum() <= OWN_TREE_MAX or len(found) == MAX_CONVEX_PARTS:
            continue  # (alone in the scene, its rays trace the BVH)
        own_rows = np.flatnonzero(own)  # np.take of these rows: several times faster than faces[own]
        own_faces, own_normals = np.take(faces, own_rows, axis=0), np.take(face_normals, own_rows, axis=0)
        used = used_vertices(own_faces, len(positions))
        eps = PLANE_EPS * (1.0 + float(np.abs(positions[used]).max()))
        decided, sides = closed_convex_sides(positions, own_faces, own_normals, eps)
        if not decided:
            sides = hull_sides(positions, own_faces, own_normals, used, eps)
        if not np.all(sides != 0):
            continue
        others = np.flatnonzero(~own)
        found.append(ConvexMesh(own_rows, sides, others, build_bvh(positions, faces[others])))
    return found


class ConvexRows(NamedTuple):
    """What the large convex meshes' closest-hit trees add to the scene, from its geometry alone
    (:func:`convex_closest_rows`): face_part (F,) int32 each face's part or -1, face_outward (F,) int8
    its :func:`hull_sides`, nodes and links the trees' traversal rows one after the other, roots (K,)
    int64 each tree's root row, groups their leaves' triangle groups, lane_face ((G LANES,) int32) the
    face of each of those groups' lanes, stack_size the stack entries the deepest tree needs."""

    face_part: np.ndarray
    face_outward: np.ndarray
    nodes: np.ndarray
    links: np.ndarray
    roots: np.ndarray
    groups: np.ndarray
    lane_face: np.ndarray
    stack_size: int


def convex_closest_rows(meshes, n_faces: int) -> ConvexRows | None:
    """The closest-hit trees of the large convex meshes (:func:`convex_meshes`) of a scene of
    ``n_faces`` faces, in arrays of their own. Returns :class:`ConvexRows`, or None without such
    meshes."""
    if not meshes:
        return None
    face_part = np.full(n_faces, -1, np.int32)
    face_outward = np.zeros(n_faces, np.int8)
    for k, part in enumerate(meshes):
        face_part[part.faces] = k
        face_outward[part.faces] = part.sides
    trees = [part.tree for part in meshes]
    nodes, links, groups, roots = _concatenated(trees)
    # the trees number their faces among the others: back to the scene's numbering
    lane_face = np.concatenate(
        [
            np.where(t.lane_face >= 0, part.others[t.lane_face], -1)
            for part, t in zip(meshes, trees, strict=True)
        ]
    ).astype(np.int32)
    stack_size = max(t.stack_size for t in trees)
    return ConvexRows(face_part, face_outward, nodes, links, roots, groups, lane_face, stack_size)


def convex_parts(positions, faces, face_normals, occluders, meshes, rows: ConvexRows | None):
    """The scene's large convex meshes as the kernels read them: meshes and rows the geometry's
    :func:`convex_meshes` and :func:`convex_closest_rows`, occluders (F,) bool the light samples'
    occluders (:func:`emitter_occluders`), positions, faces (F, 3), face_normals in the kernels'
    numbering. Returns (the ConvexKernel, :func:`no_convex_parts` when there is no such mesh, and the
    stack entries the deepest of its trees needs)."""
    if not meshes:
        return no_convex_parts(), 0
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    shadows = [build_bvh(positions, faces[part.others[occluders[part.others]]]) for part in meshes]
    s_nodes, s_links, s_groups, s_roots = _concatenated(shadows)
    kernel = ConvexKernel(
        rows.face_part, rows.face_outward, face_normals, rows.nodes, rows.links, rows.roots, rows.groups,
        rows.lane_face, s_nodes, s_links, s_groups, s_roots,
    )  # fmt: skip
    return kernel, max(rows.stack_size, *(t.stack_size for t in shadows))


def _concatenated(trees):
    """The traversal rows and triangle groups of several BVHs in one set of arrays: each tree's row
    links shifted by the rows before it, its leaves' group links by the groups before it. Returns
    (nodes, links, groups, roots (K,) int64 the row of each tree's root)."""
    n_rows = sum(len(t.nodes) for t in trees)
    n_groups = sum(len(t.groups) for t in trees)
    nodes = _aligned_empty((n_rows, ROW_SLOTS), np.float32)
    links = nodes.view(np.int32)
    groups = _aligned_empty((n_groups, TRIANGLE_COMPONENTS, LANES), np.float64)
    roots = np.zeros(len(trees), np.int64)
    row, group = 0, 0
    for k, t in enumerate(trees):
        m, g = len(t.nodes), len(t.groups)
        nodes[row : row + m] = t.nodes
        refs = t.links[:, REF : REF + WIDTH]
        links[row : row + m, REF : REF + WIDTH] = np.where(refs >= 0, refs + row, refs - group)
        groups[group : group + g] = t.groups
        roots[k] = row
        row, group = row + m, group + g
    return nodes, links, groups, roots
