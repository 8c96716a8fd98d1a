"""Images: tone mapping, the sRGB transfer function, atomic PNG / EXR / NPY files, comparison grids."""

from .grid import labelled_grid
from .io import encode_image, load_image, save_channels, save_image, to_display, to_display8
from .srgb import srgb_decode, srgb_encode, srgb_encode_8bit
from .tonemap import TONEMAPS, aces, clamp, reinhard, tonemap

__all__ = [
    "TONEMAPS",
    "aces",
    "clamp",
    "encode_image",
    "labelled_grid",
    "load_image",
    "reinhard",
    "save_channels",
    "save_image",
    "srgb_decode",
    "srgb_encode",
    "srgb_encode_8bit",
    "to_display",
    "to_display8",
    "tonemap",
]
