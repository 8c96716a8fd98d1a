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
