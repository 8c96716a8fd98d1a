"""The scene's two ray queries, as pbrt's aggregate answers them: the nearest hit along a ray
(:func:`closest_hit`) and whether anything lies on a segment (:func:`occluded`).

An :class:`Aggregate` holds the BVH's traversal arrays and the culling structures that make the
queries cheaper without changing their answers:

- the light samples' shadow tree (:func:`~.occluders.shadow_rows`): only the triangles that can block
  a segment ending on an emitter (faces on the scene's convex hull, and those behind every emitter,
  cannot: :func:`~.occluders.emitter_occluders`);
- the convex parts (:class:`~.occluders.ConvexKernel`): a ray leaving a large convex mesh outward stays
  beyond that face's plane and cannot meet the mesh again, so it traverses a tree of everything else.

A scene without large convex meshes carries empty convex parts, and the queries skip the test after one
length check, so that one compiled tracer serves every scene. Camera rays have a culling structure of
their own, the candidate groups of each pixel's frustum (:mod:`.frustum`); it depends on the camera, so
it lives with the render, not the scene.

Directions are world-space 3-tuples of float64, positions metres; ``stack`` is the caller's float64
work space of at least the scene's stack size (so that a loop of queries allocates nothing).
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from ..brdf.jit import JIT
from .bvh import BVH
from .bvh_traversal import BIG, any_hit_from, closest_hit_from
from .occluders import ConvexKernel


class Aggregate(NamedTuple):
    """What the ray queries traverse (F faces; every array C-contiguous with a fixed dtype).

    nodes, links : (M', ROW_SLOTS) float32 / int32 traversal rows (see :class:`~.bvh.BVH`): the BVH's M
        rows from row 0, then the shadow tree's pruned rows when it has them
    groups : (G, TRIANGLE_COMPONENTS, LANES) float64 the BVH's triangle groups
    lane_face : (G LANES,) int32 the face of each triangle lane of ``groups`` (-1 for padding): the face
        a hit's lane names
    shadow_nodes, shadow_links, shadow_groups, shadow_root : the light samples' shadow tree, traversed
        from row shadow_root (the BVH's own arrays and row 0 when every triangle can block them)
    convex : the large convex meshes and the trees without each (:class:`~.occluders.ConvexKernel`;
        its arrays empty in a scene without them, :func:`~.occluders.no_convex_parts`)
    """

    nodes: np.ndarray
    links: np.ndarray
    groups: np.ndarray
    lane_face: np.ndarray
    shadow_nodes: np.ndarray
    shadow_links: np.ndarray
    shadow_groups: np.ndarray
    shadow_root: int
    convex: object


def plain_aggregate(bvh: BVH) -> Aggregate:
    """The aggregate of a BVH alone: every segment tests every triangle, no convex parts. Its faces
    are those the BVH was built over (``lane_face`` names them)."""
    return aggregate_of_bvh(*bvh.arrays(), bvh.lane_face)


@nb.njit(**JIT, inline="always")
def aggregate_of_bvh(nodes, links, groups, lane_face):
    """:func:`plain_aggregate` of a BVH's traversal arrays and lane faces, also inside a kernel (a
    parallel loop's body receives tuples one level deep, so a kernel may take these four arrays and
    build the aggregate where it queries it; the convex parts are empty views of them, no copy)."""
    none = lane_face[:0]
    convex = ConvexKernel(
        none, none, groups[0, :0, :3], nodes[:0], links[:0], none, groups[:0], none, nodes[:0], links[:0],
        groups[:0], none,
    )  # fmt: skip
    return Aggregate(nodes, links, groups, lane_face, nodes, links, groups, 0, convex)


@nb.njit(**JIT, inline="always")
def _leaves_outward(aggregate, face, d):
    """The convex part of face ``face`` when direction d leaves the face outward, else -1 (also for
    face -1 and in a scene without parts)."""
    convex = aggregate.convex
    if face < 0 or convex.face_part.shape[0] == 0:
        return -1
    part = convex.face_part[face]
    if part >= 0:
        n = convex.face_normals[face]
        if convex.face_outward[face] * (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]) > 0.0:
            return part
    return -1


@nb.njit(**JIT, inline="always")
def _closest_in_tree(nodes, links, groups, root, stack, o, d):
    return closest_hit_from(nodes, links, groups, root, stack, o[0], o[1], o[2], d[0], d[1], d[2], BIG)


@nb.njit(**JIT, inline="always")
def _any_in_tree(nodes, links, groups, root, stack, o, d, t_max):
    return any_hit_from(nodes, links, groups, root, stack, o[0], o[1], o[2], d[0], d[1], d[2], t_max)


@nb.njit(**JIT, inline="always")
def closest_hit(aggregate, stack, face, o, d):
    """(hit face, t, u, v) of the nearest hit along o + t d, t > 0, (u, v) the barycentrics of the hit
    face's second and third corners; hit face -1 on a miss. ``face`` is the face the ray leaves (-1 for
    none, as a camera ray): leaving a convex part outward, the ray traces the tree without it."""
    part = _leaves_outward(aggregate, face, d)
    if part < 0:
        lane, t, u, v = _closest_in_tree(aggregate.nodes, aggregate.links, aggregate.groups, 0, stack, o, d)
        return (aggregate.lane_face[lane] if lane >= 0 else -1), t, u, v
    c = aggregate.convex
    lane, t, u, v = _closest_in_tree(c.nodes, c.links, c.groups, c.roots[part], stack, o, d)
    return (c.lane_face[lane] if lane >= 0 else -1), t, u, v


@nb.njit(**JIT, inline="always")
def occluded(aggregate, stack, face, o, d, t_max, to_emitter):
    """True when a triangle lies on o + t d for 0 < t < t_max (inf: to infinity, as toward a
    directional light). ``to_emitter``: the segment ends on an emissive triangle (a light sample),
    so only the triangles that can block such a segment are tested, and, when it leaves face
    ``face``'s convex part outward, not that part. Other segments test every triangle."""
    if not to_emitter:
        nodes, links, groups = aggregate.nodes, aggregate.links, aggregate.groups
        return _any_in_tree(nodes, links, groups, 0, stack, o, d, min(t_max, BIG))
    part = _leaves_outward(aggregate, face, d)
    if part < 0:
        nodes, links, groups = aggregate.shadow_nodes, aggregate.shadow_links, aggregate.shadow_groups
        return _any_in_tree(nodes, links, groups, aggregate.shadow_root, stack, o, d, t_max)
    convex = aggregate.convex
    nodes, links, groups = convex.shadow_nodes, convex.shadow_links, convex.shadow_groups
    return _any_in_tree(nodes, links, groups, convex.shadow_roots[part], stack, o, d, t_max)
