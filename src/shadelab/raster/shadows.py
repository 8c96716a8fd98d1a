"""Shadow rays for the local model: is anything between a surface point and a light?

The occluder is a BVH of the frame's triangles (:class:`shadelab.trace.bvh.BVH`), and a shadow ray is
the occlusion query of its aggregate (:func:`shadelab.trace.aggregate.occluded` on
:func:`~shadelab.trace.aggregate.aggregate_of_bvh`; every segment tests every triangle): both
renderers ask the scene about shadow rays the same way, with the same ray-triangle test.
"""

from __future__ import annotations

import functools

import numpy as np

from ..trace.bvh import BVH, build_bvh


@functools.cache
def empty_occluder() -> BVH:
    """An occluder that blocks nothing (used when shadows are off)."""
    return build_occluder(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))


def build_occluder(positions: np.ndarray, faces: np.ndarray) -> BVH:
    """The occluder of the triangles ``positions[faces]``: positions (V, 3) metres, faces (F, 3)."""
    return build_bvh(positions, faces)
