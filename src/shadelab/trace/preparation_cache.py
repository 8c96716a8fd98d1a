"""What the tracers' preparation computes from a scene's geometry alone, kept for the next preparation
of the same geometry in this process.

A scene's BVH, the faces on its convex hull, its large convex meshes and the kernels' numbering of
its faces and vertices depend on the meshes' positions, faces, normals and uvs only
(:func:`geometry_key`), not on their materials, the lights, the camera or the render settings; the
light samples' occluders and shadow trees depend in addition on which faces emit (and whether any of
them is two-sided). :func:`shadelab.trace.prepare.prepare_scene` keeps both here and rebuilds the
rest (material records, emission, the light distribution, the lights) each time.

The key hashes (SHA-256) the arrays' bytes, shapes and dtypes. A mesh's hash is kept while the
:class:`~shadelab.scene.types.Mesh` object lives and holds the same array objects: scenes are
immutable, so their arrays are never written after they are made (the rasterizer relies on it too,
:mod:`shadelab.raster.geometry`).

The entries are kept least recently used first, up to MAX_BYTES of arrays in all; the entry used last
is kept whatever its size (the render that asked for it holds its arrays anyway).
"""

from __future__ import annotations

import hashlib
import weakref
from collections import OrderedDict

import numpy as np

MAX_BYTES = 2 << 30
MAX_LIGHT_PARTS = 4  # occluder sets kept per geometry (one per set of emissive faces)

_entries: OrderedDict = OrderedDict()  # geometry key -> GeometryEntry, least recently used first
_mesh_keys: dict = {}  # id(mesh) -> (weakref to it, its arrays' ids, its digest)
_counts = {"hits": 0, "misses": 0, "light_hits": 0, "light_misses": 0}


def _array_bytes(digest, a: np.ndarray | None, dtype) -> None:
    if a is None:
        digest.update(b"none")
        return
    a = np.ascontiguousarray(a, dtype=dtype)
    digest.update(repr((a.shape, a.dtype.str)).encode())
    digest.update(memoryview(a).cast("B"))


def mesh_key(mesh) -> bytes:
    """SHA-256 digest of one mesh's positions, faces, normals and uvs (as the tracers read them:
    float64, int64), kept while the same mesh object holds the same arrays."""
    arrays = (mesh.positions, mesh.faces, mesh.normals, mesh.uvs)
    ids = tuple(id(a) for a in arrays)
    kept = _mesh_keys.get(id(mesh))
    if kept is not None and kept[0]() is mesh and kept[1] == ids:
        return kept[2]
    digest = hashlib.sha256()
    for a, dtype in zip(arrays, (np.float64, np.int64, np.float64, np.float64), strict=True):
        _array_bytes(digest, a, dtype)
    key = digest.digest()
    mesh_id = id(mesh)
    try:
        ref = weakref.ref(mesh, lambda _, mesh_id=mesh_id: _mesh_keys.pop(mesh_id, None))
    except TypeError:  # an object without weak references: hashed each time
        return key
    _mesh_keys[mesh_id] = (ref, ids, key)
    return key


def geometry_key(meshes) -> bytes:
    """SHA-256 digest of the geometry of ``meshes`` in order (what the geometric preparation depends
    on, mesh boundaries included)."""
    digest = hashlib.sha256()
    for mesh in meshes:
        digest.update(mesh_key(mesh))
    return digest.digest()


def light_key(emit_faces: np.ndarray, emitters_one_sided: bool) -> bytes:
    """The key of the occluders of a geometry: its emissive faces (K,) and whether all are one-sided."""
    digest = hashlib.sha256()
    _array_bytes(digest, emit_faces, np.int64)
    digest.update(b"1" if emitters_one_sided else b"2")
    return digest.digest()


def nbytes(value) -> int:
    """Bytes of the numpy arrays in ``value`` (a tuple, list, dict, NamedTuple or dataclass of them),
    each array counted once."""
    seen: set = set()
    total = 0
    todo = [value]
    while todo:
        v = todo.pop()
        if isinstance(v, np.ndarray):
            base = v if v.base is None or not isinstance(v.base, np.ndarray) else v.base
            if id(base) not in seen:
                seen.add(id(base))
                total += base.nbytes
        elif isinstance(v, dict):
            todo.extend(v.values())
        elif isinstance(v, (tuple, list)):
            todo.extend(v)
        elif hasattr(v, "__dataclass_fields__"):
            todo.extend(getattr(v, name) for name in v.__dataclass_fields__)
    return total


class GeometryEntry:
    """One geometry's kept preparation: ``geometry`` (what :func:`prepare_scene` computed from it),
    ``derived`` (name -> what was computed from it later, on first need), ``lights`` (light_key ->
    occluders and shadow trees, at most MAX_LIGHT_PARTS, least recently used first) and ``samples``
    (the camera samples of the renders prepared with it, which decide when culling structures pay)."""

    def __init__(self, geometry):
        self.geometry = geometry
        self.derived: dict = {}
        self.lights: OrderedDict = OrderedDict()
        self.samples = 0

    def nbytes(self) -> int:
        return nbytes((self.geometry, self.derived, list(self.lights.values())))

    def derive(self, name: str, compute):
        """``compute()``, kept under ``name``."""
        if name not in self.derived:
            self.derived[name] = compute()
            _trim()
        return self.derived[name]

    def kept_light_part(self, key: bytes):
        """The light part kept under ``key`` (a hit), or None (not counted)."""
        if key in self.lights:
            _counts["light_hits"] += 1
            self.lights.move_to_end(key)
            return self.lights[key]
        return None

    def light_part(self, key: bytes, compute):
        """``compute()``, kept under ``key`` (a :func:`light_key`)."""
        kept = self.kept_light_part(key)
        if kept is not None:
            return kept
        _counts["light_misses"] += 1
        part = compute()
        self.lights[key] = part
        while len(self.lights) > MAX_LIGHT_PARTS:
            self.lights.popitem(last=False)
        _trim()
        return part


def geometry_entry(key: bytes, compute) -> GeometryEntry:
    """The entry of the geometry ``key``, made from ``compute()`` when none is kept."""
    if key in _entries:
        _counts["hits"] += 1
        _entries.move_to_end(key)
        return _entries[key]
    _counts["misses"] += 1
    entry = GeometryEntry(compute())
    _entries[key] = entry
    _trim()
    return entry


def _trim() -> None:
    """Drop the least recently used entries until the rest hold at most MAX_BYTES (the last one stays)."""
    total = sum(entry.nbytes() for entry in _entries.values())
    while len(_entries) > 1 and total > MAX_BYTES:
        _, dropped = _entries.popitem(last=False)
        total -= dropped.nbytes()


def counts() -> dict:
    """How many preparations found their geometry kept (hits) or built it (misses), and the same for
    the occluders (light_hits, light_misses), since the process started or :func:`clear`."""
    return dict(_counts)


def clear() -> None:
    """Forget every kept preparation and reset :func:`counts`."""
    _entries.clear()
    _mesh_keys.clear()
    for name in _counts:
        _counts[name] = 0
