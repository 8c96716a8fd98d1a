"""What the rasterizer reads from a scene: the merged meshes and materials (from the scene layer's
:func:`shadelab.scene.geometry.merge_meshes`) plus the packed light records.

Merging a million-triangle scene takes longer than rasterizing it, so the last merge is kept and reused
while the scene's meshes and materials are the very same objects (scenes are immutable; overrides of
camera or render settings keep them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scene.geometry import MergedGeometry, merge_meshes
from ..scene.lights import ambient_radiance, pack_lights
from ..scene.types import Scene

_last_merge: list = []  # [(meshes, materials, MergedGeometry)], at most one entry
_last_derived: list = []  # [MergedGeometry, {name: what per_geometry computed from it}]


@dataclass(frozen=True)
class RasterInputs:
    """merged : the scene's triangles and materials, world space (see MergedGeometry)
    lights : (N, LIGHT_RECORD_SIZE) float64 point/directional/spot light records
    ambient : (3,) float64 ambient radiance La, W/(sr m^2)
    """

    merged: MergedGeometry
    lights: np.ndarray
    ambient: np.ndarray


def merged_geometry(scene: Scene) -> MergedGeometry:
    """merge_meshes(scene), reusing the previous result for the same meshes and materials."""
    if _last_merge and _last_merge[0][0] is scene.meshes and _last_merge[0][1] is scene.materials:
        return _last_merge[0][2]
    merged = merge_meshes(scene)
    _last_merge[:] = [(scene.meshes, scene.materials, merged)]
    return merged


def raster_inputs(scene: Scene) -> RasterInputs:
    """Merge the scene's meshes (already in world space) and pack its lights."""
    return RasterInputs(
        merged=merged_geometry(scene),
        lights=np.ascontiguousarray(pack_lights(scene.lights), dtype=np.float64),
        ambient=np.asarray(ambient_radiance(scene.lights), dtype=np.float64),
    )


def per_geometry(geom: MergedGeometry, name: str, compute):
    """``compute()``, reused while ``geom`` is the same object as last time (name tells results apart)."""
    if not (_last_derived and _last_derived[0] is geom):
        _last_derived[:] = [geom, {}]
    derived = _last_derived[1]
    if name not in derived:
        derived[name] = compute()
    return derived[name]
