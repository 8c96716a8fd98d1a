"""Images: tone mapping, the sRGB transfer function, atomic PNG / EXR / NPY files, comparison grids."""

from .grid import labelled_grid
from .io import load_image, save_channels, save_image, to_display
from .srgb import srgb_decode, srgb_encode
from .tonemap import TONEMAPS, aces, clamp, reinhard, tonemap

__all__ = [
    "TONEMAPS",
    "aces",
    "clamp",
    "labelled_grid",
    "load_image",
    "reinhard",
    "save_channels",
    "save_image",
    "srgb_decode",
    "srgb_encode",
    "to_display",
    "tonemap",
]
