"""Numba settings shared by every compiled kernel.

FASTMATH allows reassociation and fused multiply-adds but keeps IEEE semantics for NaN and infinity
(a directional light's distance is +inf; the kernels must compare it correctly). ``error_model="numpy"``
makes a division by zero give inf instead of raising, which removes a branch from every division and
lets LLVM vectorise the loops. Use ``@numba.njit(**JIT)`` (``**PARALLEL_JIT`` for prange loops).
"""

import warnings
from collections.abc import Iterator
from contextlib import contextmanager

import llvmlite.binding as llvm
import numba
from numba.core.errors import NumbaPerformanceWarning
from numba.core.registry import cpu_target

from .. import kernel_cache

FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
JIT = {"cache": True, "fastmath": FASTMATH, "error_model": "numpy"}
PARALLEL_JIT = {**JIT, "parallel": True}
UNCOUNTED_JIT = {**JIT, "_nrt": False}
"""For a kernel that allocates nothing and is called in a hot loop: Numba's runtime off, so that the
arrays it takes and passes on are not reference-counted (two atomic updates per array and call, which
LLVM cannot remove once the callees are inlined: 2/3 of a generic BRDF evaluation's time, 14% of the
path tracer's). Its callees are compiled the same way where it compiles them first; it may not create
arrays (Numba says so when it is compiled)."""


def prefer_512_bit_vectors() -> bool:
    """Let LLVM's loop vectoriser use 512-bit registers on a CPU with AVX-512 (16 float32 lanes).

    LLVM's tuning for these CPUs prefers 256-bit vectors; the float32 BRDF loops run 1.15x faster
    per thread with 512 (measured; the scalar rasterizer and tracer kernels are unchanged). Numba reads
    the feature string when it creates its code generator, so this acts only before the first
    compilation of the process, and not at all when NUMBA_CPU_FEATURES is set (then that is used).
    Returns whether it took effect. The features are part of the key of Numba's cache."""
    if numba.config.CPU_FEATURES is not None or "_toplevel_target_context" in vars(cpu_target):
        return False
    llvm.initialize_native_target()
    features = llvm.get_host_cpu_features()
    if not features.get("avx512f"):
        return False
    numba.config.CPU_FEATURES = features.flatten() + ",-prefer-256-bit"
    return True


kernel_cache.install()  # before the first kernel of the package is defined: see shadelab.kernel_cache
WIDE_VECTORS = prefer_512_bit_vectors()

NO_PARALLEL_LOOP = "(?s).*parallel=True.*no transformation for parallel execution"  # Numba's warning
SERIAL_PARALLEL_JIT = PARALLEL_JIT
"""For a function without a parallel loop that is called from one (``trace.render.path_row``): Numba's
parallel pipeline made the same code 1.45x faster in the tracer than plain ``JIT`` (measured; the cause
is not pinned down). Numba warns that it parallelised nothing; call through
:func:`quiet_serial_parallel`."""
UNCOUNTED_SERIAL_PARALLEL_JIT = {**SERIAL_PARALLEL_JIT, "_nrt": False}
"""SERIAL_PARALLEL_JIT without reference counting (see UNCOUNTED_JIT): the tracer's row functions."""


@contextmanager
def quiet_serial_parallel() -> Iterator[None]:
    """Silence Numba's "parallel=True ... no transformation for parallel execution" warning, which a
    SERIAL_PARALLEL_JIT function raises when it is compiled, for the block only."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", NO_PARALLEL_LOOP, NumbaPerformanceWarning)
        yield


def compile_for(kernel, *args) -> None:
    """Compile (or load from the disk cache) ``kernel``'s specialisation for the types of ``args``
    without running it, so that a progress bar created afterwards times only the work."""
    kernel.compile(tuple(numba.typeof(a) for a in args))
