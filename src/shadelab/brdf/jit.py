"""Numba settings shared by every compiled kernel.

FASTMATH allows reassociation and fused multiply-adds but keeps IEEE semantics for NaN and infinity
(a directional light's distance is +inf; the kernels must compare it correctly).
"""

FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
