"""Four slab tests of a BVH traversal row, and four ray-triangle tests of a leaf group, as SIMD sequences.

LLVM does not vectorise the four slab tests of a row (:func:`~.bvh_traversal.child_entry`, one child
at a time) in any form they were written in, so :func:`box_entries` emits the vector instructions
itself, through a Numba intrinsic: per axis, the four near and the four far planes are one load each
(the row stores them plane by plane, see :func:`~shadelab.trace.bvh_layout.pack_nodes`), widened to float64
and met at ``p i - o i`` with one fused multiply-add for all four boxes. The arithmetic is the same as
the scalar test's, so the entries are bit-identical to it (which the tests check through
:func:`~.bvh_traversal.row_entries`); the scalar test stays as the reference path. Where the planes
lie in a row is the business of :mod:`shadelab.trace.bvh_layout`, which passes their slot offsets.

:func:`nearest_triangle_hit` does the same for the triangles of a leaf: a leaf's triangles lie in groups
of LANES, component by component (:func:`shadelab.trace.bvh_layout.triangle_groups`), so each of the nine
components (v0, e1 = v1 - v0, e2 = v2 - v0) of four triangles is one load, the normal n = e1 x e2 is
computed from them, and the test of :func:`shadelab.trace.bvh_traversal.triangle_test` runs on all four
at once, operation for operation: its sums of products are explicit fused multiply-adds and its other
instructions are exact (IEEE_FLAGS), so the kernel's fast-math flags cannot reorder it and it gives the
bits of its scalar reference, :func:`shadelab.trace.bvh_traversal.group_hit_reference`, in every
compiled context.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

LANES = 4  # boxes per call: the children of one traversal row; triangles per leaf group
TRIANGLE_COMPONENTS = 9  # v0, e1, e2 (xyz each): the rows of a leaf group
# IEEE operations: Numba gives every floating-point instruction without flags the kernel's fast-math
# flags after lowering, so exact ones carry "arcp", which changes nothing in +, -, * and 1 / x
IEEE_FLAGS = ("arcp",)
F64XN = ir.VectorType(ir.DoubleType(), LANES)


def splat(builder, x, vector=F64XN):
    """The scalar x in every lane of a vector of type ``vector`` (default: LANES float64)."""
    i32 = ir.IntType(32)
    one = builder.insert_element(ir.Constant(vector, ir.Undefined), x, ir.Constant(i32, 0))
    return builder.shuffle_vector(one, one, ir.Constant(ir.VectorType(i32, vector.count), [0] * vector.count))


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
        f32xn_ptr = ir.VectorType(ir.FloatType(), LANES).as_pointer()
        fma_type = ir.FunctionType(F64XN, [F64XN] * 3)
        fma = cgutils.get_or_insert_function(builder.module, fma_type, f"llvm.fma.v{LANES}f64")

        # compare and select rather than llvm.maxnum / minnum, whose NaN rule costs x86 two more
        # instructions per use; no operand is NaN (inverse directions are finite, empty slots are +-inf)
        def vmax(pair):
            return builder.select(builder.fcmp_ordered(">", pair[0], pair[1]), pair[0], pair[1])

        def vmin(pair):
            return builder.select(builder.fcmp_ordered("<", pair[0], pair[1]), pair[0], pair[1])

        def plane_distances(slot, axis):
            ptr = builder.bitcast(builder.gep(ary.data, [slot]), f32xn_ptr)
            planes = builder.fpext(builder.load(ptr, align=4), F64XN)
            return builder.call(
                fma, [planes, splat(builder, inv[axis]), splat(builder, builder.fneg(oi[axis]))]
            )

        near = [plane_distances(slots[a], a) for a in range(3)]
        far = [plane_distances(slots[3 + a], a) for a in range(3)]
        t_near = vmax([vmax(near[:2]), vmax([near[2], ir.Constant(F64XN, [0.0] * LANES)])])
        t_far = vmin([vmin(far[:2]), vmin([far[2], splat(builder, t_max)])])
        entry = builder.select(
            builder.fcmp_ordered("<=", t_near, t_far), t_near, ir.Constant(F64XN, [float("inf")] * LANES)
        )
        values = [builder.extract_element(entry, ir.Constant(i32, c)) for c in range(LANES)]
        return context.make_tuple(builder, sig.return_type, values)

    if not (isinstance(nodes, types.Array) and nodes.dtype == types.float32 and nodes.layout == "C"):
        raise TypeError("box_entries needs a C-contiguous float32 node array")
    arguments = (nodes, nx, ny, nz, fx, fy, fz, oix, oiy, oiz, ix, iy, iz, t_max)
    sig = types.UniTuple(types.float64, LANES)(*arguments)
    return sig, codegen


def _fma(builder, a, b, c):
    """a b + c rounded once (``llvm.fma``), for float64 scalars or <LANES x double> vectors."""
    kind = a.type
    name = f"llvm.fma.v{LANES}f64" if isinstance(kind, ir.VectorType) else "llvm.fma.f64"
    return builder.call(
        cgutils.get_or_insert_function(builder.module, ir.FunctionType(kind, [kind] * 3), name), [a, b, c]
    )


def cross_fused(builder, a, b):
    """a x b of two 3-tuples of LLVM values, each component one product and one fused multiply-add
    (a1 b2 - a2 b1 = fma(a1, b2, -(a2 b1))): :func:`shadelab.trace.bvh_traversal.cross_fused`'s
    operations, whatever the kernel's math flags."""

    def term(i, j):
        return _fma(builder, a[i], b[j], builder.fneg(builder.fmul(a[j], b[i], flags=IEEE_FLAGS)))

    return term(1, 2), term(2, 0), term(0, 1)


def dot_fused(builder, a, b):
    """a . b of two 3-tuples: fma(a2, b2, fma(a1, b1, a0 b0)), as
    :func:`shadelab.trace.bvh_traversal.dot_fused`."""
    return _fma(builder, a[2], b[2], _fma(builder, a[1], b[1], builder.fmul(a[0], b[0], flags=IEEE_FLAGS)))


@intrinsic
def fma(typingctx, a, b, c):
    """a b + c rounded once, for float64 in njit code (``llvm.fma.f64``; Numba's ``math.fma`` is not
    there for every version), so that the scalar tests run the SIMD sequences' operations."""

    def codegen(context, builder, sig, args):
        x = [context.cast(builder, v, t, types.float64) for v, t in zip(args, sig.args, strict=True)]
        return _fma(builder, *x)

    return types.float64(a, b, c), codegen


def _triangle_lanes(context, builder, sig, args):
    """The arithmetic of :func:`shadelab.trace.bvh_traversal.triangle_test` on LANES triangles, its
    operations spelt out (fused multiply-adds as ``llvm.fma``, the rest IEEE_FLAGS): each lane's result
    is that of the same operations in the same order, in any compiled context and in the scalar test.
    Returns (inside <LANES x i1>, t, u, v, det) vectors: the lanes hit, and their distances and
    barycentric weights still scaled by the determinant."""
    ary = context.make_array(sig.args[0])(context, builder, args[0])
    start = context.cast(builder, args[1], sig.args[1], types.intp)
    o = [context.cast(builder, args[k], sig.args[k], types.float64) for k in (2, 3, 4)]
    d = [context.cast(builder, args[k], sig.args[k], types.float64) for k in (5, 6, 7)]
    t_max = context.cast(builder, args[8], sig.args[8], types.float64)
    ptr_type = F64XN.as_pointer()
    intp = context.get_value_type(types.intp)

    def load(k):
        slot = builder.add(start, ir.Constant(intp, LANES * k))
        return builder.load(builder.bitcast(builder.gep(ary.data, [slot]), ptr_type), align=8)

    def mul(a, b):
        return builder.fmul(a, b, flags=IEEE_FLAGS)

    def add(a, b):
        return builder.fadd(a, b, flags=IEEE_FLAGS)

    def sub(a, b):
        return builder.fsub(a, b, flags=IEEE_FLAGS)

    def less(op, a, b):
        return builder.fcmp_ordered(op, a, b, flags=IEEE_FLAGS)

    v0x, v0y, v0z, e1x, e1y, e1z, e2x, e2y, e2z = (load(k) for k in range(TRIANGLE_COMPONENTS))
    e1, e2 = (e1x, e1y, e1z), (e2x, e2y, e2z)
    n = cross_fused(builder, e1, e2)
    dv = tuple(splat(builder, x) for x in d)
    zero = ir.Constant(F64XN, [0.0] * LANES)
    c = tuple(sub(v, splat(builder, x)) for v, x in zip((v0x, v0y, v0z), o, strict=True))
    r = cross_fused(builder, dv, c)
    det = dot_fused(builder, dv, n)
    sign = builder.select(
        less(">", det, zero), ir.Constant(F64XN, [1.0] * LANES), ir.Constant(F64XN, [-1.0] * LANES)
    )
    det = mul(det, sign)
    u = mul(dot_fused(builder, e2, r), builder.fneg(sign))
    v = mul(dot_fused(builder, e1, r), sign)
    t = mul(dot_fused(builder, c, n), sign)
    inside = builder.and_(less(">=", u, zero), less(">=", v, zero))
    inside = builder.and_(inside, less("<=", add(u, v), det))
    inside = builder.and_(inside, less(">", det, zero))
    inside = builder.and_(inside, less(">", t, zero))
    inside = builder.and_(inside, less("<", t, mul(splat(builder, t_max), det)))
    return inside, t, u, v, det


def _check_groups(groups, name):
    if not (isinstance(groups, types.Array) and groups.dtype == types.float64 and groups.layout == "C"):
        raise TypeError(f"{name} needs a C-contiguous float64 triangle group array")


@intrinsic
def nearest_triangle_hit(typingctx, groups, base, ox, oy, oz, dx, dy, dz, t_max):
    """The nearest of LANES ray-triangle tests (both sides hit), one SIMD sequence.

    groups : float64 C-contiguous array read as flat slots; base : flat slot of the group's first
    component: component k of lane j is slot base + LANES k + j (v0 xyz, e1 xyz, e2 xyz in world metres).
    o, d : the ray (world, metres; d need not be unit); t_max : only hits with 0 < t < t_max count.
    Returns (t, lane, u, v): the smallest hit distance (+inf when no lane is hit), its lane (the first
    one on a tie) and its barycentric weights of v1 and v2. Each lane's arithmetic is that of
    :func:`shadelab.trace.bvh_traversal.triangle_test`, operation for operation (see :func:`_triangle_lanes`).
    A group with no lane hit (most of those a ray tests) branches out before the divisions.
    """

    def codegen(context, builder, sig, args):
        inside, t, u, v, det = _triangle_lanes(context, builder, sig, args)
        i32 = ir.IntType(32)
        f64 = ir.DoubleType()
        intp = context.get_value_type(types.intp)
        bits = builder.zext(builder.bitcast(inside, ir.IntType(LANES)), i32)
        out_t = cgutils.alloca_once_value(builder, ir.Constant(f64, float("inf")))
        out_lane = cgutils.alloca_once_value(builder, ir.Constant(intp, 0))
        out_u = cgutils.alloca_once_value(builder, ir.Constant(f64, 0.0))
        out_v = cgutils.alloca_once_value(builder, ir.Constant(f64, 0.0))
        with builder.if_then(builder.icmp_unsigned("!=", bits, ir.Constant(i32, 0)), likely=False):
            inv = builder.fdiv(ir.Constant(F64XN, [1.0] * LANES), det, flags=IEEE_FLAGS)
            infinity = ir.Constant(F64XN, [float("inf")] * LANES)
            hit_t = builder.select(inside, builder.fmul(t, inv, flags=IEEE_FLAGS), infinity)
            nearest = hit_t  # a min-reduction tree whose every lane ends with the smallest value
            width = LANES
            while width > 1:
                width //= 2
                mask = [lane + width if lane % (2 * width) < width else lane - width for lane in range(LANES)]
                other = builder.shuffle_vector(nearest, nearest, ir.Constant(ir.VectorType(i32, LANES), mask))
                nearest = builder.select(builder.fcmp_ordered("<", other, nearest), other, nearest)
            best = builder.extract_element(nearest, ir.Constant(i32, 0))
            equal = builder.fcmp_ordered("==", hit_t, splat(builder, best))
            first = builder.zext(builder.bitcast(equal, ir.IntType(LANES)), i32)
            cttz = cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(i32, [i32, ir.IntType(1)]), "llvm.cttz.i32"
            )
            lane = builder.call(cttz, [first, ir.Constant(ir.IntType(1), 0)])
            lane = builder.and_(lane, ir.Constant(i32, LANES - 1))  # no lane equal (a NaN t): lane 0
            inv_lane = builder.extract_element(inv, lane)
            builder.store(best, out_t)
            builder.store(builder.sext(lane, intp), out_lane)
            builder.store(builder.fmul(builder.extract_element(u, lane), inv_lane, flags=IEEE_FLAGS), out_u)
            builder.store(builder.fmul(builder.extract_element(v, lane), inv_lane, flags=IEEE_FLAGS), out_v)
        values = [builder.load(x) for x in (out_t, out_lane, out_u, out_v)]
        return context.make_tuple(builder, sig.return_type, values)

    _check_groups(groups, "nearest_triangle_hit")
    arguments = (groups, base, ox, oy, oz, dx, dy, dz, t_max)
    sig = types.Tuple((types.float64, types.intp, types.float64, types.float64))(*arguments)
    return sig, codegen


@intrinsic
def any_triangle_hit(typingctx, groups, base, ox, oy, oz, dx, dy, dz, t_max):
    """Whether any of the LANES triangles of :func:`nearest_triangle_hit`'s group is hit for
    0 < t < t_max (a shadow query: no divisions, no search for the nearest)."""

    def codegen(context, builder, sig, args):
        inside = _triangle_lanes(context, builder, sig, args)[0]
        bits = builder.bitcast(inside, ir.IntType(LANES))
        return builder.icmp_unsigned("!=", bits, ir.Constant(ir.IntType(LANES), 0))

    _check_groups(groups, "any_triangle_hit")
    return types.boolean(groups, base, ox, oy, oz, dx, dy, dz, t_max), codegen
