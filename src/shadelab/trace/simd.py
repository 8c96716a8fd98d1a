"""The four box tests of a BVH traversal row as one SIMD sequence.

LLVM does not vectorise the four slab tests of a row (:func:`shadelab.trace.bvh.child_entry`, one child
at a time) in any form they were written in, so :func:`row_entries` emits the vector instructions
itself, through a Numba intrinsic: per axis, the four near and the four far planes of the row are one
aligned load each (the row stores them plane by plane, see :func:`~shadelab.trace.bvh.pack_nodes`),
widened to float64 and met at ``p i - o i`` with one fused multiply-add for all four children. The
arithmetic is the same as the scalar test's, so the entries are bit-identical to it (which the tests
check); the scalar test stays as the reference path.
"""

from __future__ import annotations

import numba as nb
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from ..brdf.jit import JIT

WIDTH = 4  # children per row (bvh.WIDTH)
ROW_SLOTS = 8 * WIDTH  # four-byte slots per row (bvh.ROW_SLOTS)
FAR_X, FAR_Y, FAR_Z = 3 * WIDTH, 5 * WIDTH, 7 * WIDTH  # far plane base = FAR_a - near base (bvh.FAR_*)


@intrinsic
def _row_entries(typingctx, nodes, row, nx, ny, nz, fx, fy, fz, oix, oiy, oiz, ix, iy, iz, t_max):
    """Entry distances of a ray into the four child boxes of ``row`` (+inf where it misses one before
    t_max). nodes : (M, ROW_SLOTS) float32 C-contiguous; n*, f* : slot bases of the near and far planes
    per axis; oi* = o i, i* = 1 / d per axis."""

    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        args = list(args)
        for k in range(1, 8):
            args[k] = context.cast(builder, args[k], sig.args[k], types.intp)
        for k in range(8, 15):
            args[k] = context.cast(builder, args[k], sig.args[k], types.float64)
        row, slots, oi, inv, t_max = args[1], args[2:8], args[8:11], args[11:14], args[14]
        i32 = ir.IntType(32)
        f64x4 = ir.VectorType(ir.DoubleType(), WIDTH)
        f32x4_ptr = ir.VectorType(ir.FloatType(), WIDTH).as_pointer()
        start = builder.mul(row, ir.Constant(row.type, ROW_SLOTS))

        def declare(name, n_args):
            fn_type = ir.FunctionType(f64x4, [f64x4] * n_args)
            return cgutils.get_or_insert_function(builder.module, fn_type, name)

        fma = declare(f"llvm.fma.v{WIDTH}f64", 3)
        vmax = declare(f"llvm.maxnum.v{WIDTH}f64", 2)
        vmin = declare(f"llvm.minnum.v{WIDTH}f64", 2)

        def splat(x):
            one = builder.insert_element(ir.Constant(f64x4, ir.Undefined), x, ir.Constant(i32, 0))
            return builder.shuffle_vector(one, one, ir.Constant(ir.VectorType(i32, WIDTH), [0] * WIDTH))

        def plane_distances(slot, axis):
            ptr = builder.bitcast(builder.gep(ary.data, [builder.add(start, slot)]), f32x4_ptr)
            planes = builder.fpext(builder.load(ptr, align=4), f64x4)
            return builder.call(fma, [planes, splat(inv[axis]), splat(builder.fneg(oi[axis]))])

        near = [plane_distances(slots[a], a) for a in range(3)]
        far = [plane_distances(slots[3 + a], a) for a in range(3)]
        t_near = builder.call(
            vmax,
            [builder.call(vmax, near[:2]), builder.call(vmax, [near[2], ir.Constant(f64x4, [0.0] * WIDTH)])],
        )
        t_far = builder.call(vmin, [builder.call(vmin, far[:2]), builder.call(vmin, [far[2], splat(t_max)])])
        entry = builder.select(
            builder.fcmp_ordered("<=", t_near, t_far), t_near, ir.Constant(f64x4, [float("inf")] * WIDTH)
        )
        values = [builder.extract_element(entry, ir.Constant(i32, c)) for c in range(WIDTH)]
        return context.make_tuple(builder, sig.return_type, values)

    if not (isinstance(nodes, types.Array) and nodes.dtype == types.float32 and nodes.layout == "C"):
        raise TypeError("row_entries needs a C-contiguous float32 node array")
    arguments = (nodes, row, nx, ny, nz, fx, fy, fz, oix, oiy, oiz, ix, iy, iz, t_max)
    sig = types.UniTuple(types.float64, WIDTH)(*arguments)
    return sig, codegen


@nb.njit(**JIT, inline="always")
def row_entries(nodes, row, near, oi, i, t_max):
    """Entry distances (float64 4-tuple, +inf: missed before t_max) of the ray into the four child
    boxes of traversal row ``row``: the same values as ``child_entry(nodes, row, c, near, oi, i,
    t_max)`` for c = 0..3 (which returns BIG instead of +inf for a miss).

    nodes : (M, ROW_SLOTS) float32, the traversal rows; near : the near-plane slot bases
    (:func:`~shadelab.trace.bvh.near_planes`); oi = (ox ix, oy iy, oz iz); i : the ray's inverse
    direction (world, 1/metres); t_max : metres.
    """
    return _row_entries(
        nodes,
        row,
        near[0],
        near[1],
        near[2],
        FAR_X - near[0],
        FAR_Y - near[1],
        FAR_Z - near[2],
        oi[0],
        oi[1],
        oi[2],
        i[0],
        i[1],
        i[2],
        t_max,
    )
