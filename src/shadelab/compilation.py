"""What a user sees while Numba compiles: one line when the first kernel starts compiling, one when the
last one is done, and nothing that counts compile time as work (the progress bars start after it).

Numba announces each real compilation (not a load from the disk cache) as a ``numba:compile`` event;
:func:`compile_notice` listens to them for the length of a block.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TextIO

from numba.core import event

FIRST_RUN_MESSAGE = "compiling kernels, first run only (`shadelab warmup` compiles them all ahead)"


class CompileListener(event.Listener):
    """Counts the seconds spent in outermost compilations (nested ones, a kernel's callees, are inside
    them) and calls ``on_first`` once, when the first one starts."""

    def __init__(self, on_first=None):
        self.seconds = 0.0
        self.kernels = 0
        self._depth = 0
        self._started = 0.0
        self._on_first = on_first
        self._lock = threading.Lock()

    def on_start(self, event_) -> None:
        with self._lock:
            self._depth += 1
            if self._depth > 1:
                return
            self._started = time.perf_counter()
            first, self._on_first = self._on_first, None
        if first is not None:
            first()

    def on_end(self, event_) -> None:
        with self._lock:
            self._depth -= 1
            if self._depth == 0:
                self.seconds += time.perf_counter() - self._started
                self.kernels += 1


@contextmanager
def compile_notice(enabled: bool = True, stream: TextIO | None = None) -> Iterator[CompileListener]:
    """Within the block, say on ``stream`` (stderr) when kernels start compiling and, at the end, how
    long they took. Yields the listener (``seconds``: compile time in the block). ``enabled=False``
    still counts, silently."""
    out = stream if stream is not None else sys.stderr

    def announce() -> None:
        if enabled:
            print(f"shadelab: {FIRST_RUN_MESSAGE} ...", file=out, flush=True)

    listener = CompileListener(announce)
    with event.install_listener("numba:compile", listener):
        yield listener
    if enabled and listener.kernels:
        message = f"shadelab: compiled {listener.kernels} kernels in {listener.seconds:.1f} s"
        print(message, file=out, flush=True)


_prefer_ready = False
_pending: dict[tuple, object] = {}  # variant key -> the process compiling it


def prefer_ready_kernels(enabled: bool = True) -> None:
    """For interactive front ends: where a frame would wait for a specialised kernel that is neither
    compiled in this process nor in the disk cache, shade it with the generic kernel now (the same
    image to within the test tolerances) and compile the specialised one in a background process,
    used from the first frame after it is in the cache. Off by default: a batch render waits and
    its image never depends on timing."""
    global _prefer_ready
    _prefer_ready = bool(enabled)


def runnable(kernel, args: tuple) -> bool:
    """Whether ``kernel`` (a variant from :func:`shadelab.brdf.specialize.variant`) can run on ``args``
    without compiling, or this process prefers to wait (the default). When it cannot, a background
    process is started (once) that compiles it into the disk cache, and False is returned."""
    from numba import typeof

    from .brdf import specialize

    if not _prefer_ready:
        return True
    signature = tuple(typeof(a) for a in args)
    if signature in kernel.overloads or _in_disk_cache(kernel, signature):
        return True
    variants = specialize._variants.items()
    base, precision, constants, _ = next(key for key, value in variants if value is kernel)
    key = (base.py_func.__module__, base.py_func.__qualname__, np_name(precision), constants, signature)
    process = _pending.get(key)
    if process is None or process.poll() not in (None, 0):
        _pending[key] = _compile_elsewhere(key[:4], signature)
    return False


def np_name(precision) -> str:
    import numpy as np

    return np.dtype(precision).name


def _in_disk_cache(kernel, signature) -> bool:
    cache = kernel._cache
    try:
        index = cache._cache_file._load_index()
        return cache._index_key(signature, kernel.targetctx.codegen()) in index
    except (AttributeError, OSError, EOFError):
        return False


def _compile_elsewhere(key: tuple, signature: tuple):
    import pickle
    import subprocess
    import tempfile

    with tempfile.NamedTemporaryFile("wb", suffix=".job", delete=False) as job:
        pickle.dump((key, signature), job)
    return subprocess.Popen(
        [sys.executable, "-m", "shadelab.compilation", job.name],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def _compile_job(path: str) -> None:
    """Compile the variant a pickled job names (see :func:`_compile_elsewhere`), then delete the job."""
    import importlib
    import os
    import pickle

    import numpy as np

    from .brdf.specialize import variant

    try:
        with open(path, "rb") as job:
            (module, qualname, precision, constants), signature = pickle.load(job)
    finally:
        os.unlink(path)
    base = getattr(importlib.import_module(module), qualname)
    variant(base, np.dtype(precision).type, dict(constants)).compile(signature)


if __name__ == "__main__":
    _compile_job(sys.argv[1])
