"""Numba settings shared by every compiled kernel.

FASTMATH allows reassociation and fused multiply-adds but keeps IEEE semantics for NaN and infinity
(a directional light's distance is +inf; the kernels must compare it correctly). ``error_model="numpy"``
makes a division by zero give inf instead of raising, which removes a branch from every division and
lets LLVM vectorise the loops. Use ``@numba.njit(**JIT)`` (``**PARALLEL_JIT`` for prange loops; keep
their bodies short and call a plain function for the work, as ``trace.render.path_pass`` does: Numba's
parallel passes over a large inlined body triple its compilation).
"""

import llvmlite.binding as llvm
import numba
from numba.core.registry import cpu_target

from .. import kernel_cache

FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
JIT = {"cache": True, "fastmath": FASTMATH, "error_model": "numpy"}
PARALLEL_JIT = {**JIT, "parallel": True}
EXACT_JIT = {"cache": True, "fastmath": False}
"""For a function whose arithmetic must be exactly what it spells out (a reference that a SIMD
sequence equals bit for bit): no math flags. The option is set, not left out, because an option left
unset is inherited from the fast-math kernel that compiles the function first, for good."""
UNCOUNTED_JIT = {**JIT, "_nrt": False}
"""For a kernel that allocates nothing and is called in a hot loop: Numba's runtime off, so that the
arrays it takes and passes on are not reference-counted (two atomic updates per array and call, which
LLVM cannot remove once the callees are inlined, and which would cost more than a generic BRDF
evaluation itself). Its callees are compiled the same way where it compiles them first; it may not create
arrays (Numba says so when it is compiled)."""


def prefer_512_bit_vectors() -> bool:
    """Let LLVM's loop vectoriser use 512-bit registers on a CPU with AVX-512 (16 float32 lanes).

    LLVM's tuning for these CPUs prefers 256-bit vectors; the float32 BRDF loops run faster per thread
    with 512 (the scalar rasterizer and tracer kernels compile the same either way). Numba reads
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


def compile_for(kernel, *args) -> None:
    """Compile (or load from the disk cache) ``kernel``'s specialisation for the types of ``args``
    without running it, so that a progress bar created afterwards times only the work."""
    kernel.compile(tuple(numba.typeof(a) for a in args))
