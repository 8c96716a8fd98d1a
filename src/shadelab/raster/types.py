"""The data that flows between the rasterizer's stages, as frozen dataclasses.

Pipeline: geometry (world) -> :class:`ClipVertices` (camera transform + projection) ->
:class:`ScreenTriangles` (clipping, culling, viewport) -> :class:`Fragments` (rasterization, depth
test; the visibility buffer) -> shading -> :class:`RasterResult` (resolve).

Sample grids are ``(H * sy, W * sx)`` when ``spp = sx * sy`` samples are taken per pixel; row 0 is the
top of the image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ClipVertices:
    """Vertices after the camera transform and the projection.

    clip : (V, 4) float64 homogeneous clip coordinates (x, y, z, w); the view frustum is
        -w <= x, y, z <= w, and w = depth in front of the camera (perspective) or 1 (orthographic)
    view_depth : (V,) float64 distance in front of the camera along its view axis, metres
    """

    clip: np.ndarray
    view_depth: np.ndarray


@dataclass(frozen=True)
class ScreenTriangles:
    """Triangles in sample-grid coordinates, ready to bin and rasterize.

    Screen coordinates: x to the right, y down, in samples; sample (i, j) sits at (j + 0.5, i + 0.5).
    x, y are snapped to 1/SUBPIXEL of a sample so that edge functions are exact.
    Triangle ids 0..F-1 are the merged faces, F..F+C-1 the triangles made by clipping.

    screen : (V, 4) float64 per vertex x, y, NDC depth z in [-1, 1], 1/w
    clipped_screen : (C, 3, 4) float64 the same per corner of each clipped triangle
    clipped_weights : (C, 3, 3) float64 row k = barycentric weights of corner k w.r.t. the original
        face's corners
    clipped_face : (C,) int64 the original face of each clipped triangle
    alive : (F + C,) bool, the triangle survived clipping and culling
    bounds : (F + C, 4) int32 inclusive sample ranges (jmin, jmax, imin, imax) of its bounding box
    width, height : the sample grid size
    """

    screen: np.ndarray
    clipped_screen: np.ndarray
    clipped_weights: np.ndarray
    clipped_face: np.ndarray
    alive: np.ndarray
    bounds: np.ndarray
    width: int
    height: int


@dataclass(frozen=True)
class Fragments:
    """The visibility buffer: what the nearest surface is at every sample.

    face_id : (Hs, Ws) int64 merged face index, -1 where no triangle covers the sample
    bary : (Hs, Ws, 2) float64 perspective-correct barycentric weights (b1, b2) of corners 1 and 2 of
        the face (b0 = 1 - b1 - b2), i.e. the weights that interpolate world-space attributes;
        undefined where face_id is -1 (the rasterizer does not clear it)
    depth : (Hs, Ws) float64 NDC depth z in [-1, 1] used by the depth test (+inf for background)
    """

    face_id: np.ndarray
    bary: np.ndarray
    depth: np.ndarray


@dataclass(frozen=True)
class ShadedSamples:
    """The output of the shading stage on the sample grid.

    color : (Hs, Ws, 3) float32 linear radiance W/(sr m^2) (background where nothing was hit)
    depth : (Hs, Ws) float32 distance in front of the camera along its view axis, metres (inf: none)
    normal : (Hs, Ws, 3) float32 unit world-space shading normal, facing the viewer (0: background)
    """

    color: np.ndarray
    depth: np.ndarray
    normal: np.ndarray


@dataclass(frozen=True)
class RasterResult:
    """What :func:`shadelab.raster.render_raster` returns; all images have row 0 at the top.

    image : (H, W, 3) float32 linear radiance W/(sr m^2), box-filtered over the spp samples
    depth : (H, W) float32 view-axis distance of the first sample's surface in each pixel, metres
        (inf for background)
    normal : (H, W, 3) float32 world-space unit shading normal of the first sample (0 for background)
    face_id : (H, W) int64 merged face index of the first sample, -1 = background
    fragments : the full visibility buffer on the sample grid (for analysis and tests)
    """

    image: np.ndarray
    depth: np.ndarray
    normal: np.ndarray
    face_id: np.ndarray
    fragments: Fragments
