"""Numba settings shared by every compiled kernel.

FASTMATH allows reassociation and fused multiply-adds but keeps IEEE semantics for NaN and infinity
(a directional light's distance is +inf; the kernels must compare it correctly). ``error_model="numpy"``
makes a division by zero give inf instead of raising, which removes a branch from every division and
lets LLVM vectorise the loops. Use ``@numba.njit(**JIT)`` (``**PARALLEL_JIT`` for prange loops).
"""

import warnings
from collections.abc import Iterator
from contextlib import contextmanager

from numba.core.errors import NumbaPerformanceWarning

FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
JIT = {"cache": True, "fastmath": FASTMATH, "error_model": "numpy"}
PARALLEL_JIT = {**JIT, "parallel": True}

NO_PARALLEL_LOOP = "(?s).*parallel=True.*no transformation for parallel execution"  # Numba's warning
SERIAL_PARALLEL_JIT = PARALLEL_JIT
"""For a function without a parallel loop that is called from one (``trace.render.render_row``,
``brdf.batch.eval_rows``): Numba's parallel pipeline made the same code 1.45x faster in the tracer and
10-20% faster for GGX evaluation than plain ``JIT`` (measured; the cause is not pinned down). Numba
warns that it parallelised nothing; call through :func:`quiet_serial_parallel`."""


@contextmanager
def quiet_serial_parallel() -> Iterator[None]:
    """Silence Numba's "parallel=True ... no transformation for parallel execution" warning, which a
    SERIAL_PARALLEL_JIT function raises when it is compiled, for the block only."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", NO_PARALLEL_LOOP, NumbaPerformanceWarning)
        yield
