"""Textures: images that multiply a material's base colour, stored linear.

Colour textures in files (PNG, JPEG; glTF base colour; OBJ map_Kd) are sRGB-encoded; they are decoded
to linear float32 (H, W, 3), row 0 = top of the image (v = 1 in OBJ / OpenGL texture coordinates).
"""

from __future__ import annotations

import numpy as np

from ..image.srgb import srgb_decode
from .schema import Where


def texture_from_pil(image, linear: bool = False) -> np.ndarray:
    """(H, W, 3) float32 linear RGB from a Pillow image (alpha dropped): sRGB-decoded, or with
    ``linear`` the stored values / 255 (data textures: glTF metallic-roughness, normals, occlusion)."""
    if image.mode not in ("RGB", "L"):
        image = image.convert("RGBA" if "A" in image.mode or image.mode == "P" else "RGB")
    a = np.asarray(image)
    if a.ndim == 2:
        a = a[:, :, None]
    a = np.broadcast_to(a[:, :, :3], a.shape[:2] + (3,))
    scale = 65535.0 if a.dtype == np.uint16 else 255.0
    return (a / scale if linear else srgb_decode(a / scale)).astype(np.float32)


def load_texture(path: str, where: Where, key: str) -> np.ndarray:
    """Read the colour texture at ``path``; ShadelabError naming ``where`` / ``key`` if unreadable."""
    from ..errors import ShadelabError
    from ..image import load_image
    from ..validate import input_file

    input_file(path, f"{where.label(key)}: texture file")
    try:
        image = load_image(path)
    except ShadelabError as e:
        raise where.error(f"cannot read texture {path!r}: {str(e).split(': ', 1)[-1]}", key) from None
    return np.ascontiguousarray(image, dtype=np.float32)
