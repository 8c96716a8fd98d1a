"""Shadow rays for the local model: is anything between a surface point and a light?

The occluder is the tracers' bounding-volume hierarchy (:func:`shadelab.trace.bvh.build_bvh`) and a
shadow ray is its occlusion query (:func:`shadelab.trace.bvh.any_hit`): both renderers ask the scene
about shadow rays the same way, with the same ray-triangle test.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba as nb
import numpy as np

from ..brdf.jit import JIT
from ..trace.bvh import BIG, any_hit, build_bvh


@dataclass(frozen=True)
class Occluder:
    """The traversal arrays of a BVH over world-space triangles (metres), as
    :class:`shadelab.trace.bvh.BVH` holds them.

    nodes (M, ROW_SLOTS) float32, links (M, ROW_SLOTS) int32 : the 4-wide traversal rows
    groups (G, TRIANGLE_COMPONENTS, LANES) float64 : the leaves' triangles
    stack_size : entries of the float64 stack a traversal needs
    """

    nodes: np.ndarray
    links: np.ndarray
    groups: np.ndarray
    stack_size: int


@functools.cache
def empty_occluder() -> Occluder:
    """An occluder that blocks nothing (used when shadows are off)."""
    return build_occluder(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))


def build_occluder(positions: np.ndarray, faces: np.ndarray) -> Occluder:
    """BVH over the triangles ``positions[faces]``: positions (V, 3) metres, faces (F, 3)."""
    bvh = build_bvh(positions, faces)
    return Occluder(*bvh.arrays(), bvh.stack_size)


@nb.njit(inline="always", **JIT)
def occluded(nodes, links, groups, stack, ox, oy, oz, dx, dy, dz, tmax):
    """True when a triangle blocks the ray o + t d, 0 < t < tmax (world space, d unit, metres; tmax
    inf: to infinity). stack : (Occluder.stack_size,) float64, the caller's work space (so that a loop
    of shadow rays allocates nothing)."""
    return any_hit(nodes, links, groups, stack, ox, oy, oz, dx, dy, dz, min(tmax, BIG))
