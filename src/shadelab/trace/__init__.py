"""Global illumination: a Numba BVH, Whitted ray tracing and unidirectional path tracing.

``render_trace(scene)`` is the entry point used by :func:`shadelab.api.render_outputs` for the
``whitted`` and ``path`` integrators; ``embree_intersect`` and ``brute_force_intersect`` are the
reference intersectors the BVH is tested against.
"""

from .bvh import BVH, build_bvh, intersect, occluded
from .reference import brute_force_intersect, embree_intersect
from .render import TraceResult, render_trace

__all__ = [
    "BVH",
    "TraceResult",
    "brute_force_intersect",
    "build_bvh",
    "embree_intersect",
    "intersect",
    "occluded",
    "render_trace",
]
