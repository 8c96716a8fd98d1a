"""Frame buffers reused from one frame to the next.

A 1024 x 1024 frame needs about 60 MB of buffers. Fresh memory costs a page fault per 4 KiB page on
first touch, which on small virtual machines takes longer than rasterizing a 20k-triangle mesh. So the
buffers of the previous frame are kept here and handed out again, but only once nobody else holds them
(their reference count shows that the caller has dropped the result that contained them, and every
view of them).
"""

from __future__ import annotations

import sys

import numpy as np

_pool: dict[str, np.ndarray] = {}
_FREE_REFCOUNT = 3  # the pool's dict entry, the local name below and getrefcount's own argument


def frame_buffer(name: str, shape: tuple[int, ...], dtype) -> np.ndarray:
    """An uninitialised array of ``shape`` and ``dtype``: last frame's ``name`` buffer if it is free."""
    buf = _pool.get(name)
    if (
        buf is not None
        and buf.shape == tuple(shape)
        and buf.dtype == dtype
        and sys.getrefcount(buf) <= _FREE_REFCOUNT
    ):
        return buf
    buf = np.empty(shape, dtype=dtype)
    _pool[name] = buf
    return buf


def growable_buffer(name: str, shape: tuple[int, ...], dtype) -> np.ndarray:
    """An uninitialised array of ``shape``: the first shape[0] rows of last frame's ``name`` buffer if
    that is free, long enough and has the same row shape (a slice holds a reference to its buffer, so
    the check above still sees whether it is in use)."""
    buf = _pool.get(name)
    if (
        buf is not None
        and buf.shape[0] >= shape[0]
        and buf.shape[1:] == tuple(shape[1:])
        and buf.dtype == dtype
        and sys.getrefcount(buf) <= _FREE_REFCOUNT
    ):
        return buf[: shape[0]]
    buf = np.empty((max(shape[0], 1), *shape[1:]), dtype=dtype)
    _pool[name] = buf
    return buf[: shape[0]]


def grow_buffer(name: str, prefix: np.ndarray, length: int) -> np.ndarray:
    """``prefix`` (from :func:`growable_buffer`) lengthened to ``length`` rows, keeping its contents."""
    base = prefix.base if prefix.base is not None else prefix
    if base is _pool.get(name) and base.shape[0] >= length:
        return base[:length]
    grown = np.empty((length, *prefix.shape[1:]), dtype=prefix.dtype)
    grown[: prefix.shape[0]] = prefix
    _pool[name] = grown
    return grown
