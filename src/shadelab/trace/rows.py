"""Rows handed to threads one at a time, from a shared counter.

Numba's parallel loops split their range into one contiguous block per thread, even with
``numba.set_parallel_chunksize`` (with the OpenMP and the workqueue layers alike), so a loop whose
work is uneven waits for the thread with the most of it. A thread on a
core that another process slows down then holds up the whole pass. In a render pass each thread
instead takes the next row from a counter with an atomic add (:func:`fetch_add`) until none is
left, so a slowed thread just renders fewer rows. Which thread renders a row never changes the image.
"""

from __future__ import annotations

import numba as nb
from numba import types
from numba.extending import intrinsic

from ..brdf.jit import JIT


@intrinsic
def fetch_add(typingctx, counters, index, value):
    """Add ``value`` to counters[index] (a C-contiguous int64 array) as one atomic operation; returns
    the value it had before."""

    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        slot = context.cast(builder, args[1], sig.args[1], types.intp)
        amount = context.cast(builder, args[2], sig.args[2], types.int64)
        return builder.atomic_rmw("add", builder.gep(ary.data, [slot]), amount, "monotonic")

    if not (isinstance(counters, types.Array) and counters.dtype == types.int64 and counters.layout == "C"):
        raise TypeError("fetch_add needs a C-contiguous int64 counter array")
    return types.int64(counters, index, value), codegen


@nb.njit(**JIT, inline="always")
def take_row(counters, index, count):
    """The next of ``count`` tasks (0 .. count - 1) from the shared counter counters[index] (set to 0
    before the threads start), or -1 when all are taken."""
    k = fetch_add(counters, index, 1)
    return k if k < count else -1
