"""How many threads a stage's parallel loops use, and how they share the work.

Starting a parallel region costs microseconds on an idle machine but milliseconds on a busy one (the
region waits for every worker thread to be scheduled), more than a small stage's whole work. So small
stages run on the calling thread alone, and the heavy ones hand out their loop iterations (interleaved
groups of rows or tiles) dynamically, one at a time, so that a running thread takes over the share of a
descheduled one instead of waiting for it.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numba as nb

SERIAL_BELOW = 200_000  # vertices or faces below which a per-vertex / per-face stage runs on one thread


@contextmanager
def threads_for(items: int, serial_below: int = SERIAL_BELOW) -> Iterator[None]:
    """Run the block's parallel kernels on one thread when ``items`` < ``serial_below``, else on all."""
    if items >= serial_below:
        yield
        return
    previous = nb.get_num_threads()
    nb.set_num_threads(1)
    try:
        yield
    finally:
        nb.set_num_threads(previous)


@contextmanager
def dynamic_schedule(chunk: int = 1) -> Iterator[None]:
    """Hand out the block's prange iterations ``chunk`` at a time to whichever thread is free."""
    with nb.parallel_chunksize(chunk):
        yield
