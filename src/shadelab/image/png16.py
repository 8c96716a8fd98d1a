"""A minimal 16-bit PNG codec (RGB, non-interlaced), because Pillow reads 48-bit PNGs as 8-bit.

A PNG is a signature followed by chunks (length, type, data, CRC-32). The pixels live in IDAT: the
rows, each prefixed by a filter-type byte, zlib-compressed. Samples are big-endian. We write filter 0
(none) and read all five filters.
"""

from __future__ import annotations

import struct
import zlib

import numba as nb
import numpy as np

from ..brdf.jit import JIT

SIGNATURE = b"\x89PNG\r\n\x1a\n"
_CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}  # colour type -> samples per pixel (grey, RGB, grey+alpha, RGBA)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return (
        struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    )


def encode_png16(rgb: np.ndarray, compress_level: int = 6) -> bytes:
    """PNG file bytes for rgb: (H, W, 3) uint16 sRGB-encoded samples, zlib at ``compress_level``."""
    h, w, _ = rgb.shape
    rows = np.ascontiguousarray(rgb.astype(">u2")).view(np.uint8).reshape(h, w * 6)
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rows], axis=1).tobytes()
    header = struct.pack(">IIBBBBB", w, h, 16, 2, 0, 0, 0)
    data = zlib.compress(raw, compress_level)
    return SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", data) + _chunk(b"IEND", b"")


def png_bit_depth(data: bytes) -> int:
    """Bit depth of a PNG from its IHDR chunk (0 when the bytes are not a PNG)."""
    if data[:8] != SIGNATURE or data[12:16] != b"IHDR":
        return 0
    return data[24]


@nb.njit(**JIT)
def _unfilter(raw, h, stride, bpp):
    """Undo the per-row PNG filters. raw: (h * (stride + 1),) uint8 -> (h, stride) uint8."""
    out = np.zeros((h, stride), np.uint8)
    for y in range(h):
        kind = raw[y * (stride + 1)]
        base = y * (stride + 1) + 1
        for x in range(stride):
            a = np.int32(out[y, x - bpp]) if x >= bpp else 0
            b = np.int32(out[y - 1, x]) if y > 0 else 0
            c = np.int32(out[y - 1, x - bpp]) if (x >= bpp and y > 0) else 0
            v = np.int32(raw[base + x])
            if kind == 1:
                v += a
            elif kind == 2:
                v += b
            elif kind == 3:
                v += (a + b) // 2
            elif kind == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                v += a if (pa <= pb and pa <= pc) else (b if pb <= pc else c)
            out[y, x] = v & 255
    return out


def decode_png16(data: bytes) -> np.ndarray:
    """(H, W, C) uint16 samples of a 16-bit non-interlaced PNG (C = 1..4, as stored)."""
    pos, header, idat = 8, None, []
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
        pos += 12 + length
    if header is None:
        raise ValueError("no IHDR chunk")
    w, h, depth, colour, _, _, interlace = header
    if depth != 16 or colour not in _CHANNELS or interlace:
        raise ValueError(f"unsupported PNG: bit depth {depth}, colour type {colour}, interlace {interlace}")
    channels = _CHANNELS[colour]
    stride = w * channels * 2
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), np.uint8)
    rows = _unfilter(raw, h, stride, channels * 2)
    return rows.view(">u2").reshape(h, w, channels).astype(np.uint16)
