"""Reading and writing images. Files are written atomically: into a temporary file in the target
folder, then moved over the target with ``os.replace``; if anything fails, no file is left behind.

By extension:

* ``.png``: tone mapped (clamp | reinhard | aces), sRGB-encoded, 8 bits (``bit_depth=16`` for 16).
* ``.exr``: linear float32 RGB (OpenEXR, ZIP compression), values unchanged.
* ``.npy``: linear float32 (H, W, 3), values unchanged.

``load_image`` also reads JPEG and other formats Pillow knows (assumed sRGB-encoded).
"""

from __future__ import annotations

import io
import os
import warnings

import numpy as np

from ..atomic import write_atomically, write_bytes_atomically
from ..errors import ShadelabError
from . import png16
from .srgb import srgb_decode, srgb_encode, srgb_encode_8bit
from .tonemap import tonemap as apply_tonemap

WRITE_EXTENSIONS = (".png", ".exr", ".npy")
PNG_COMPRESS_LEVEL = 6  # zlib's level for PNG files (Pillow's default)


def _extension(path) -> str:
    return os.path.splitext(os.fspath(path))[1].lower()


def _as_rgb(image, path) -> np.ndarray:
    """(H, W, 3) float32 from (H, W, 3), (H, W, 1) or (H, W) input."""
    a = np.asarray(image)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in (1, 3) or a.shape[0] == 0 or a.shape[1] == 0:
        raise ShadelabError(f"{os.fspath(path)}: image of shape {a.shape}: expected (H, W, 3) or (H, W)")
    if not np.issubdtype(a.dtype, np.number):
        raise ShadelabError(f"{os.fspath(path)}: image of dtype {a.dtype}: expected numbers")
    return np.ascontiguousarray(np.broadcast_to(a, a.shape[:2] + (3,)), dtype=np.float32)


def _finite(image, stacklevel: int) -> np.ndarray:
    """``image`` as float32 (when it is float32) or float64, with non-finite pixels (NaN, inf) set to 0,
    reported by one warning; a copy where any is set."""
    a = np.asarray(image)
    if a.dtype != np.float32:
        a = a.astype(np.float64, copy=False)
    finite = np.isfinite(a)
    if finite.all():
        return a
    bad_pixels = int((~finite).any(axis=-1).sum())
    warnings.warn(f"image has {bad_pixels} non-finite pixels; written as 0", stacklevel=stacklevel)
    return np.where(finite, a, 0.0)


def to_display(image, tonemap: str = "clamp", exposure: float = 1.0) -> np.ndarray:
    """Linear (H, W, 3) -> sRGB-encoded display values (H, W, 3) float64 in [0, 1].

    Non-finite pixels (NaN, inf) are written as 0 and reported by one warning."""
    return srgb_encode(apply_tonemap(_finite(image, 4), tonemap, exposure))


def to_display8(image, tonemap: str = "clamp", exposure: float = 1.0) -> np.ndarray:
    """Linear (H, W, 3) -> 8-bit sRGB codes (H, W, 3) uint8: exactly ``round(255 to_display(...))``,
    the pixels of an 8-bit PNG (:func:`~shadelab.image.srgb.srgb_encode_8bit`)."""
    return srgb_encode_8bit(apply_tonemap(_finite(image, 4), tonemap, exposure))


def encode_image(
    image,
    extension: str,
    tonemap: str = "clamp",
    exposure: float = 1.0,
    bit_depth: int = 8,
    compress_level: int = PNG_COMPRESS_LEVEL,
) -> bytes:
    """The bytes of the file :func:`save_image` writes for ``extension`` (".png", ".exr" or ".npy").

    image : (H, W, 3) or (H, W) linear RGB radiance, row 0 = top. ``tonemap``, ``exposure``,
    ``bit_depth`` (8 or 16) and ``compress_level`` (zlib's, 0-9: 1 is about a third of 6's time for
    a file about half again as large) apply to PNG only. Raises ShadelabError for an unknown
    extension, shape or level.
    """
    if isinstance(compress_level, bool) or compress_level not in range(10):
        raise ShadelabError(f"compress_level = {compress_level!r}: expected an integer from 0 to 9")
    label = f"{extension} image"
    return _encoded(image, extension.lower(), tonemap, exposure, bit_depth, label, compress_level)


def _encoded(image, ext: str, tonemap: str, exposure: float, bit_depth: int, label: str, level: int) -> bytes:
    if ext not in WRITE_EXTENSIONS:
        raise ShadelabError(
            f"cannot write {label!r}: unknown image extension {ext!r}; "
            f"expected one of {', '.join(WRITE_EXTENSIONS)}"
        )
    rgb = _as_rgb(image, label)
    buffer = io.BytesIO()
    if ext == ".png":
        if bit_depth not in (8, 16):
            raise ShadelabError(f"bit_depth = {bit_depth!r}: expected 8 or 16")
        if bit_depth == 8:
            from PIL import Image

            pixels = Image.fromarray(to_display8(rgb, tonemap, exposure), "RGB")
            pixels.save(buffer, format="PNG", compress_level=level)
        else:
            display = to_display(rgb, tonemap, exposure)
            buffer.write(png16.encode_png16(np.round(display * 65535.0).astype(np.uint16), level))
    elif ext == ".exr":
        _write_exr(buffer, {"RGB": rgb})
    else:
        np.save(buffer, rgb)
    return buffer.getvalue()


def save_image(path, image, tonemap: str = "clamp", exposure: float = 1.0, bit_depth: int = 8) -> None:
    """Write ``image`` ((H, W, 3) or (H, W) linear RGB radiance, row 0 = top) to ``path``.

    The extension picks the format (.png, .exr, .npy); ``tonemap``, ``exposure`` and ``bit_depth``
    (8 or 16) apply to PNG only. The file holds :func:`encode_image`'s bytes, written atomically.
    Raises ShadelabError naming the path for an unknown extension, a missing folder or an unwritable
    file.
    """
    data = _encoded(
        image, _extension(path), tonemap, exposure, bit_depth, os.fspath(path), PNG_COMPRESS_LEVEL
    )
    write_bytes_atomically(path, data)


def save_channels(path, channels: dict) -> None:
    """Write an EXR with several layers, atomically.

    channels : name -> (H, W) or (H, W, 3) array, written as float32 (linear, unchanged). "RGB" (or
    "rgb") is the main image; other three-channel arrays become layers NAME.R, NAME.G, NAME.B and
    (H, W) arrays one channel NAME (e.g. {"RGB": image, "depth": z, "normal": n}).
    """
    if _extension(path) != ".exr":
        raise ShadelabError(f"cannot write {os.fspath(path)!r}: save_channels writes .exr files only")
    if not channels:
        raise ShadelabError(f"cannot write {os.fspath(path)!r}: no channels given")
    layers, shape = {}, None
    for name, array in channels.items():
        a = np.asarray(array, dtype=np.float32)
        if a.ndim == 3 and a.shape[2] == 1:
            a = a[:, :, 0]
        if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3)):
            raise ShadelabError(
                f"{os.fspath(path)}: channel {name!r} of shape {a.shape}: expected (H, W[, 3])"
            )
        if shape is not None and a.shape[:2] != shape:
            raise ShadelabError(
                f"{os.fspath(path)}: channel {name!r} is {a.shape[:2]}, the others {shape}: sizes must match"
            )
        shape = a.shape[:2]
        layers["RGB" if name.lower() == "rgb" else name] = np.ascontiguousarray(a)
    write_atomically(path, lambda temp: _write_exr(temp, layers))


def _write_exr(target, layers: dict) -> None:
    """Write ``layers`` as a ZIP-compressed scanline EXR to a path or a binary stream."""
    import OpenEXR

    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    try:
        OpenEXR.File(header, layers).write(target)
    except OSError:
        raise
    except Exception as e:  # OpenEXR reports I/O problems as RuntimeError
        raise OSError(str(e)) from None


def load_image(path) -> np.ndarray:
    """Read an image as linear float32 (H, W, 3), row 0 = top.

    PNG / JPEG / other Pillow formats are decoded from sRGB (alpha dropped, grey broadcast to RGB; 8-
    and 16-bit); EXR gives its RGB (or Y) channels; NPY the stored array. Raises ShadelabError naming
    the path when the file is missing or unreadable.
    """
    path = os.fspath(path)
    ext = _extension(path)
    if not os.path.isfile(path):
        raise ShadelabError(f"cannot read image {path!r}: no such file")
    try:
        if ext == ".npy":
            image = np.load(path, allow_pickle=False)
        elif ext == ".exr":
            image = _read_exr(path)
        else:
            image = _read_encoded(path)
    except ShadelabError:
        raise
    except Exception as e:
        raise ShadelabError(
            f"cannot read image {path!r}: {str(e).splitlines()[0] if str(e) else e!r}"
        ) from None
    return _as_rgb(image, path)


def _read_exr(path: str) -> np.ndarray:
    import OpenEXR

    with OpenEXR.File(path) as f:
        channels = f.channels()
        for name in ("RGB", "RGBA"):
            if name in channels:
                return np.asarray(channels[name].pixels, dtype=np.float32)[:, :, :3]
        if "Y" in channels:
            return np.asarray(channels["Y"].pixels, dtype=np.float32)
    raise ValueError(f"no RGB or Y channels (has {', '.join(sorted(channels))})")


def _read_encoded(path: str) -> np.ndarray:
    with open(path, "rb") as f:
        data = f.read()
    if png16.png_bit_depth(data) == 16:
        samples = png16.decode_png16(data)
        scale = 65535.0
    else:
        from PIL import Image

        with Image.open(io.BytesIO(data)) as im:
            im = im.convert("RGB") if im.mode not in ("L", "RGB") else im
            samples = np.asarray(im)
        scale = 255.0
    if samples.ndim == 3 and samples.shape[2] in (2, 4):
        samples = samples[:, :, :-1]  # drop alpha
    return srgb_decode(samples / scale).astype(np.float32)
