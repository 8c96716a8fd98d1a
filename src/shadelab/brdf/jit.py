"""Numba settings shared by every compiled kernel.

FASTMATH allows reassociation and fused multiply-adds but keeps IEEE semantics for NaN and infinity
(a directional light's distance is +inf; the kernels must compare it correctly). ``error_model="numpy"``
makes a division by zero give inf instead of raising, which removes a branch from every division and
lets LLVM vectorise the loops. Use ``@numba.njit(**JIT)`` (``**PARALLEL_JIT`` for prange loops).
"""

FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
JIT = {"cache": True, "fastmath": FASTMATH, "error_model": "numpy"}
PARALLEL_JIT = {**JIT, "parallel": True}
