"""Four slab tests of a BVH traversal row as one SIMD sequence.

LLVM does not vectorise the four slab tests of a row (:func:`shadelab.trace.bvh.child_entry`, one child
at a time) in any form they were written in, so :func:`box_entries` emits the vector instructions
itself, through a Numba intrinsic: per axis, the four near and the four far planes are one load each
(the row stores them plane by plane, see :func:`~shadelab.trace.bvh.pack_nodes`), widened to float64
and met at ``p i - o i`` with one fused multiply-add for all four boxes. The arithmetic is the same as
the scalar test's, so the entries are bit-identical to it (which the tests check through
:func:`shadelab.trace.bvh.row_entries`); the scalar test stays as the reference path. Where the planes
lie in a row is the business of :mod:`shadelab.trace.bvh`, which passes their slot offsets.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

LANES = 4  # boxes per call: the children of one traversal row


@intrinsic
def box_entries(typingctx, nodes, nx, ny, nz, fx, fy, fz, oix, oiy, oiz, ix, iy, iz, t_max):
    """Entry distances (float64 LANES-tuple, +inf where the ray misses a box before t_max) of a ray
    into LANES boxes whose planes lie plane by plane in ``nodes``.

    nodes : float32 C-contiguous array, read as flat slots; nx, ny, nz (fx, fy, fz) : flat slot index
    of the LANES near (far) planes along x, y, z; oi* = o i and i* = 1 / d per axis (world, metres and
    1/metres); t_max : metres.
    """

    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        args = list(args)
        for k in range(1, 7):
            args[k] = context.cast(builder, args[k], sig.args[k], types.intp)
        for k in range(7, 14):
            args[k] = context.cast(builder, args[k], sig.args[k], types.float64)
        slots, oi, inv, t_max = args[1:7], args[7:10], args[10:13], args[13]
        i32 = ir.IntType(32)
        f64xn = ir.VectorType(ir.DoubleType(), LANES)
        f32xn_ptr = ir.VectorType(ir.FloatType(), LANES).as_pointer()

        def declare(name, n_args):
            fn_type = ir.FunctionType(f64xn, [f64xn] * n_args)
            return cgutils.get_or_insert_function(builder.module, fn_type, name)

        fma = declare(f"llvm.fma.v{LANES}f64", 3)
        vmax = declare(f"llvm.maxnum.v{LANES}f64", 2)
        vmin = declare(f"llvm.minnum.v{LANES}f64", 2)

        def splat(x):
            one = builder.insert_element(ir.Constant(f64xn, ir.Undefined), x, ir.Constant(i32, 0))
            return builder.shuffle_vector(one, one, ir.Constant(ir.VectorType(i32, LANES), [0] * LANES))

        def plane_distances(slot, axis):
            ptr = builder.bitcast(builder.gep(ary.data, [slot]), f32xn_ptr)
            planes = builder.fpext(builder.load(ptr, align=4), f64xn)
            return builder.call(fma, [planes, splat(inv[axis]), splat(builder.fneg(oi[axis]))])

        near = [plane_distances(slots[a], a) for a in range(3)]
        far = [plane_distances(slots[3 + a], a) for a in range(3)]
        t_near = builder.call(
            vmax,
            [builder.call(vmax, near[:2]), builder.call(vmax, [near[2], ir.Constant(f64xn, [0.0] * LANES)])],
        )
        t_far = builder.call(vmin, [builder.call(vmin, far[:2]), builder.call(vmin, [far[2], splat(t_max)])])
        entry = builder.select(
            builder.fcmp_ordered("<=", t_near, t_far), t_near, ir.Constant(f64xn, [float("inf")] * LANES)
        )
        values = [builder.extract_element(entry, ir.Constant(i32, c)) for c in range(LANES)]
        return context.make_tuple(builder, sig.return_type, values)

    if not (isinstance(nodes, types.Array) and nodes.dtype == types.float32 and nodes.layout == "C"):
        raise TypeError("box_entries needs a C-contiguous float32 node array")
    arguments = (nodes, nx, ny, nz, fx, fy, fz, oix, oiy, oiz, ix, iy, iz, t_max)
    sig = types.UniTuple(types.float64, LANES)(*arguments)
    return sig, codegen
