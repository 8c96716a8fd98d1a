"""The rasterizer: local illumination (flat, Gouraud and Phong shading) with a depth buffer.

Entry point :func:`render_raster`; the stages live in their own modules (transform, clipping, viewport,
culling, binning, rasterize, shading, resolve) and :mod:`shadelab.raster.reference` is a slow NumPy
rasterizer the fast one is tested against.
"""

from .pipeline import render_raster
from .types import Fragments, RasterResult

__all__ = ["render_raster", "RasterResult", "Fragments"]
