"""What a large scene's preparation computes, kept on disk for the next process that needs it.

:mod:`shadelab.trace.preparation_cache` keeps a geometry's preparation (BVH, hull faces, occluders,
convex parts) for the rest of a process; this store keeps it across processes, so that a second
render of a large mesh in a new process (the CLI run again, a sweep's worker, the lab reopened)
reads the arrays instead of building them. It keeps two kinds of entries, each in a folder named
after the module that computes them and the stamp of that module's sources
(:func:`shadelab.kernel_cache.module_stamp`, which covers every module it imports), so an edit of
the code that computes them never reads an old result:

    ROOT/preparations/prepare-<stamp>/<geometry key>[-<light key>].prep   (shadelab.trace.prepare)
    ROOT/preparations/meshfile-<stamp>/<file key>.prep                    (shadelab.scene.meshfile)

(ROOT: :func:`shadelab.kernel_cache.cache_root`): the tracers' preparation of a geometry, one file
named after the geometry's SHA-256 key (and the light set's, for occluders); and a mesh file's
triangles as its reader (trimesh, or plyfile for a binary triangle PLY) gave them, named after the
SHA-256 of the file's bytes.

A file holds a header (magic, length, JSON) and the arrays, each on a 64-byte boundary. The JSON
describes the value: NamedTuples and dataclasses of the kinds the caller names, lists, tuples,
numbers, strings, None, and arrays (dtype, shape, offset); an array whose memory lies within one
stored before it (the same object, a reinterpretation ``links = nodes.view(np.int32)``, a run of its
rows ``groups[:n]``) is stored once and read back as a view of it, so the read value shares memory
as the computed one did; an occluders file refers to the arrays of its geometry's file that it shares
(the triangle groups) instead of holding copies. Reading maps each array's pages of the file
copy-on-write and returns C-contiguous, writeable arrays, each on a 64-byte boundary (the
traversal's rows and triangle groups need that alignment): nothing is copied, processes reading the
same file share its pages, and an array let go of leaves memory whatever else of the file is kept.

Files are written atomically (:func:`shadelab.atomic.write_atomically`), in a background thread so
that the render does not wait for them (the interpreter waits for it before it exits; :func:`wait`
waits for it at once), after the block of :func:`writes_after` that asked for them (a preparation, a
scene's load) so that they do not share the cores with its work; a file that cannot be read
(truncated, another format) counts as absent. Beyond MAX_BYTES in all, the least recently read or
written files are removed once a thread's files are written. ``SHADELAB_PREPARATION_STORE`` set to 0
(off, no) turns the store off; set to a folder's path, it puts ROOT/preparations there instead.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import mmap
import os
import threading
import time
from pathlib import Path

import numpy as np

from .atomic import write_atomically
from .errors import ShadelabError

MAGIC = b"shadelab-prep-1\n"
ALIGNMENT = 64
MAX_BYTES = 8 << 30
MIN_FACES = 1 << 15  # a smaller geometry is prepared in less time than its file takes to read
SUFFIX = ".prep"
STALE_SECONDS = 3600.0  # a temporary file older than this was left by a process that died writing it

_writing: list[threading.Thread] = []  # the files being written in the background
_held = threading.local()  # .writes: this thread's writes waiting for the end of a writes_after block


def _setting() -> str:
    return os.environ.get("SHADELAB_PREPARATION_STORE", "").strip()


def enabled() -> bool:
    """Whether the store is used (``SHADELAB_PREPARATION_STORE`` is not 0, off or no)."""
    return _setting().lower() not in ("0", "off", "no")


def store_root() -> Path:
    """``ROOT/preparations``: the folders of every source stamp (ROOT the folder
    ``SHADELAB_PREPARATION_STORE`` names, else :func:`~shadelab.kernel_cache.cache_root`)."""
    from .kernel_cache import cache_root

    setting = _setting()
    root = Path(setting) if setting and setting.lower() not in ("1", "on", "yes") else cache_root()
    return root / "preparations"


def store_folder(module: str) -> Path:
    """The folder of the entries that module ``module`` (dotted name) computes with its current
    sources: ``<last name part>-<stamp>``."""
    from .kernel_cache import STAMP_LENGTH, module_stamp

    return store_root() / f"{module.rsplit('.', 1)[-1]}-{module_stamp(module)[:STAMP_LENGTH]}"


def _padded(n: int) -> int:
    return -(-n // ALIGNMENT) * ALIGNMENT


def _flatten(value, arrays: list, by_id: dict, by_memory: dict):
    """The JSON description of ``value``; its arrays appended to ``arrays`` (each once)."""
    if isinstance(value, np.ndarray):
        if id(value) in by_id:
            return {"array": by_id[id(value)]}
        if not value.flags.c_contiguous:
            raise ValueError("the store keeps C-contiguous arrays only")
        start = value.__array_interface__["data"][0]
        for (base_start, base_end), index in by_memory.items() if value.nbytes else ():
            if base_start <= start and start + value.nbytes <= base_end:
                view = {"view": index, "dtype": value.dtype.str, "shape": list(value.shape)}
                return {**view, "offset": start - base_start} if start > base_start else view
        index = len(arrays)
        arrays.append(value)
        by_id[id(value)] = index
        by_memory[(start, start + value.nbytes)] = index
        return {"array": index}
    if isinstance(value, tuple) and hasattr(value, "_fields"):
        return {"kind": type(value).__name__, "items": [_flatten(v, arrays, by_id, by_memory) for v in value]}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = {
            f.name: _flatten(getattr(value, f.name), arrays, by_id, by_memory)
            for f in dataclasses.fields(value)
        }
        return {"kind": type(value).__name__, "fields": fields}
    if isinstance(value, (list, tuple)):
        items = [_flatten(v, arrays, by_id, by_memory) for v in value]
        return {"list" if isinstance(value, list) else "tuple": items}
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        value = value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return {"value": value}
    raise ValueError(f"the store cannot keep a {type(value).__name__}")


def _unflatten(node, arrays: list, kinds: dict):
    if "array" in node:
        return arrays[node["array"]]
    if "view" in node:
        dtype = np.dtype(node["dtype"])
        n = int(np.prod(node["shape"], dtype=np.int64)) * dtype.itemsize
        offset = node.get("offset", 0)
        whole = arrays[node["view"]].reshape(-1).view(np.uint8)
        return whole[offset : offset + n].view(dtype).reshape(node["shape"])
    if "kind" in node:
        cls = kinds[node["kind"]]
        if "items" in node:
            return cls(*(_unflatten(v, arrays, kinds) for v in node["items"]))
        return cls(**{k: _unflatten(v, arrays, kinds) for k, v in node["fields"].items()})
    if "list" in node:
        return [_unflatten(v, arrays, kinds) for v in node["list"]]
    if "tuple" in node:
        return tuple(_unflatten(v, arrays, kinds) for v in node["tuple"])
    return node["value"]


def _arrays_of(value) -> list:
    """The arrays of ``value`` in the order :func:`write` numbers them."""
    arrays: list = []
    _flatten(value, arrays, {}, {})
    return arrays


def write(path, value, base=None) -> None:
    """Write ``value`` (see the module docstring for what it may hold) to the file at ``path``,
    atomically. Arrays of ``value`` that are arrays of ``base`` (a value kept in another file) are
    written as references to it: :func:`read` then takes the same ``base``."""
    arrays: list = []
    by_id: dict = {}
    by_memory: dict = {}
    if base is not None:
        _flatten(base, arrays, by_id, by_memory)
    shared = len(arrays)
    tree = _flatten(value, arrays, by_id, by_memory)
    offsets, at = [], 0
    for a in arrays[shared:]:
        offsets.append(at)
        at += _padded(a.nbytes)
    layout = [
        [offset, a.dtype.str, list(a.shape)] for offset, a in zip(offsets, arrays[shared:], strict=True)
    ]
    header = json.dumps({"tree": tree, "shared": shared, "arrays": layout, "bytes": at}).encode()
    start = _padded(len(MAGIC) + 8 + len(header))

    def write_file(temp: str) -> None:
        with open(temp, "wb") as f:
            f.write(MAGIC + len(header).to_bytes(8, "little") + header)
            f.write(b"\0" * (start - f.tell()))
            for offset, a in zip(offsets, arrays[shared:], strict=True):
                if a.nbytes:
                    f.seek(start + offset)
                    f.write(memoryview(a.reshape(-1)).cast("B"))
            f.truncate(start + at)

    write_atomically(path, write_file)


def read(path, kinds: dict, base=None):
    """The value written to ``path`` by :func:`write` (with the same ``base``), its NamedTuples and
    dataclasses made from ``kinds`` (class name -> class); None when the file is absent or cannot
    be read as one. Each array is a copy-on-write map of its own pages of the file: processes that
    read the same file share its memory until one writes (the preparations are never written), and
    an array the reader lets go of leaves its memory whatever else of the file it keeps."""
    try:
        with open(path, "rb") as f:
            if f.read(len(MAGIC)) != MAGIC:
                return None
            header = json.loads(f.read(int.from_bytes(f.read(8), "little")))
            start = _padded(f.tell())
            if os.fstat(f.fileno()).st_size != start + int(header["bytes"]):
                return None
            arrays = [] if base is None else _arrays_of(base)
            if len(arrays) != header["shared"]:
                return None
            for offset, dtype, shape in header["arrays"]:
                arrays.append(_mapped(f.fileno(), start + offset, np.dtype(dtype), shape))
        return _unflatten(header["tree"], arrays, kinds)
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return None


def _mapped(fileno: int, at: int, dtype: np.dtype, shape) -> np.ndarray:
    """The array of ``dtype`` and ``shape`` stored at byte ``at`` of the open file, as a map of its
    own (from the page that holds its first byte: ``at`` mod 64 is its address's)."""
    n = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if n == 0:
        return _aligned_zeros(shape, dtype)
    page = at - at % mmap.ALLOCATIONGRANULARITY
    mapped = mmap.mmap(fileno, at + n - page, access=mmap.ACCESS_COPY, offset=page)
    return np.frombuffer(mapped, np.uint8, count=n, offset=at - page).view(dtype).reshape(shape)


def _aligned_zeros(shape, dtype: np.dtype) -> np.ndarray:
    raw = np.zeros(ALIGNMENT, np.uint8)
    return raw[-raw.ctypes.data % ALIGNMENT :][:0].view(dtype).reshape(shape)


def find(folder: Path, name: str, kinds: dict, base=None):
    """The value stored under ``name`` in ``folder`` (written with the same ``base``, see
    :func:`write`), or None where there is none or the store is off."""
    if not enabled():
        return None
    path = folder / (name + SUFFIX)
    value = read(path, kinds, base)
    if value is not None:
        try:
            os.utime(path)  # read last: removed last
        except OSError:
            pass
    return value


def keep(folder: Path, name: str, value, base=None) -> None:
    """Store ``value`` under ``name`` in ``folder`` (see :func:`write` for ``base``), in a background
    thread (:func:`wait`), when the store is on; a folder that refuses the file leaves it unstored.
    Inside :func:`writes_after`, the thread starts when the outermost block ends."""
    if not enabled():
        return
    path = folder / (name + SUFFIX)

    def write_one() -> None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            write(path, value, base)
        except (OSError, ShadelabError, ValueError):
            pass

    held = getattr(_held, "writes", None)
    if held is not None:
        held.append(write_one)
        return
    _start([write_one])


def _start(writes: list) -> None:
    """Run ``writes`` one after another in a background thread, then :func:`trim` the store once."""

    def run() -> None:
        for write_one in writes:
            write_one()
        trim()

    thread = threading.Thread(target=run, name="shadelab-preparation-store")
    thread.start()
    _writing[:] = [t for t in _writing if t.is_alive()] + [thread]


@contextlib.contextmanager
def writes_after():
    """Hold the files :func:`keep` is asked for in this thread until the block ends, then write them in
    one background thread: a preparation's own work does not share the cores with its files' writing."""
    outermost = getattr(_held, "writes", None) is None
    if outermost:
        _held.writes = []
    try:
        yield
    finally:
        if outermost:
            writes, _held.writes = _held.writes, None
            if writes:
                _start(writes)


def kept(folder: Path, name: str, compute, kinds: dict, base=None):
    """The value stored under ``name`` in ``folder`` (:func:`find`), else ``compute()``, stored there
    (:func:`keep`)."""
    value = find(folder, name, kinds, base)
    if value is None:
        value = compute()
        keep(folder, name, value, base)
    return value


def wait() -> None:
    """Wait until the files :func:`keep` was asked for are written."""
    while _writing:
        _writing.pop().join()


def trim(max_bytes: int = MAX_BYTES) -> None:
    """Remove the least recently used entry files, of any stamp, until the rest hold at most max_bytes
    (and temporary files older than STALE_SECONDS)."""
    files = []
    for path in store_root().glob("*/*" + SUFFIX):
        try:
            stat = path.stat()
            if path.name.startswith("."):  # a file being written, or left by a process that died
                if stat.st_mtime < time.time() - STALE_SECONDS:
                    path.unlink()
                continue
        except OSError:
            continue
        files.append((stat.st_mtime, stat.st_size, path))
    total = sum(size for _, size, _ in files)
    for _, size, path in sorted(files, key=lambda f: f[0]):
        if total <= max_bytes:
            break
        try:
            path.unlink()
            total -= size
        except OSError:
            pass
