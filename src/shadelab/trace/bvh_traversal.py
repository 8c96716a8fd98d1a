"""BVH traversal callable from njit code: the nearest hit (:func:`closest_hit`) and any hit
(:func:`any_hit`) along a ray, over the rows and groups of :mod:`.bvh_layout`.

A visit tests a row's four boxes with SIMD instructions (:mod:`shadelab.trace.simd`). The nearest
interior child the ray enters is visited next and the others are pushed on a small explicit stack,
so the queries can be called from inside other njit kernels. The two traversals,
:func:`closest_hit_from` and :func:`any_hit_from`, are compiled once as functions of their own
(``UNCOUNTED_JIT``, not inlined by Numba): the tracers query the scene from several places, and a
Numba-inlined traversal is typed and lowered again at every one of them. The scalar tests
(:func:`child_entry`, :func:`triangle_test`, :func:`moller_trumbore`) stay as the SIMD tests'
references.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..brdf.jit import EXACT_JIT, JIT, UNCOUNTED_JIT
from .bvh_layout import COUNT, FAR_X, FAR_Y, FAR_Z, GROUP_SLOTS, HI, LO, REF, ROW_SLOTS, WIDTH
from .simd import LANES, any_triangle_hit, box_entries, fma, nearest_triangle_hit

DIR_EPS = 1e-12  # direction components are kept at least this far from 0 so 1/d stays finite
BIG = 1e30  # "no hit" distance


@nb.njit(**JIT, inline="always")
def safe_inverse(d):
    """1/d with |d| clamped to at least DIR_EPS (keeps slab tests free of inf * 0)."""
    if abs(d) < DIR_EPS:
        d = DIR_EPS if d >= 0.0 else -DIR_EPS
    return 1.0 / d


@nb.njit(**JIT, inline="always")
def near_planes(ix, iy, iz):
    """Slot bases of the planes a ray with inverse direction i meets first in a child box: per axis the
    min planes where i >= 0, else the max planes. The far planes' bases are FAR_X - near[0] and so on."""
    return (
        LO if ix >= 0.0 else HI,
        LO + WIDTH if iy >= 0.0 else HI + WIDTH,
        LO + 2 * WIDTH if iz >= 0.0 else HI + 2 * WIDTH,
    )


@nb.njit(**JIT, inline="always")
def row_entries(nodes, row, near, oi, i, t_max):
    """Entry distances (float64 WIDTH-tuple, +inf: missed before t_max) of the ray into the child boxes
    of traversal row ``row``, all four in one SIMD sequence (:func:`shadelab.trace.simd.box_entries`):
    the values :func:`child_entry` gives child by child (which says BIG for a miss).

    nodes : (M, ROW_SLOTS) float32 traversal rows; near : from :func:`near_planes`; oi : (ox ix, oy iy,
    oz iz); i : the ray's inverse direction (world, 1/metres); t_max : metres.
    """
    start = row * ROW_SLOTS
    return box_entries(
        nodes,
        start + near[0],
        start + near[1],
        start + near[2],
        start + FAR_X - near[0],
        start + FAR_Y - near[1],
        start + FAR_Z - near[2],
        oi[0],
        oi[1],
        oi[2],
        i[0],
        i[1],
        i[2],
        t_max,
    )


@nb.njit(**JIT, inline="always")
def child_entry(nodes, row, c, near, oi, i, t_max):
    """Entry distance of the ray into the box of child c of ``row``, BIG when it misses the box before
    t_max: the scalar reference of :func:`row_entries`, which traversal calls.
    near : from :func:`near_planes`; oi : (ox ix, oy iy, oz iz); i : the inverse direction. A plane p
    is met at p i - o i (one fused multiply-add; the boxes are padded against its rounding)."""
    nx, ny, nz = near[0] + c, near[1] + c, near[2] + c
    fx, fy, fz = FAR_X - near[0] + c, FAR_Y - near[1] + c, FAR_Z - near[2] + c
    t_near = max(
        max(nodes[row, nx] * i[0] - oi[0], nodes[row, ny] * i[1] - oi[1]),
        max(nodes[row, nz] * i[2] - oi[2], 0.0),
    )
    t_far = min(
        min(nodes[row, fx] * i[0] - oi[0], nodes[row, fy] * i[1] - oi[1]),
        min(nodes[row, fz] * i[2] - oi[2], t_max),
    )
    if t_near <= t_far:
        return t_near
    return BIG


@nb.njit(**JIT, inline="always")
def scaled_hit(t, u, v, det, t_max):
    """(t, u, v) of a hit from numerators scaled by det >= 0, or (BIG, 0, 0) outside the triangle or
    0 < t < t_max: one combined test (bitwise &: no unpredictable early exits), then one division."""
    inside = (u >= 0.0) & (v >= 0.0) & (u + v <= det) & (det > 0.0) & (t > 0.0) & (t < t_max * det)
    if not inside:
        return BIG, 0.0, 0.0
    inv = 1.0 / det
    return t * inv, u * inv, v * inv


@nb.njit(**EXACT_JIT)
def triangle_test(v0x, v0y, v0z, e1x, e1y, e1z, e2x, e2y, e2z, nx, ny, nz, ox, oy, oz, dx, dy, dz, t_max):
    """Test of the ray o + t d against the triangle v0, v0 + e1, v0 + e2 (unnormalised normal
    n = e1 x e2) for 0 < t < t_max (world, metres). Returns (t, u, v); t = BIG on a miss.

    Cramer's rule on o + t d = v0 + u e1 + v e2, with c = v0 - o and r = d x c: det = d.n,
    t = c.n / det, u = -e2.r / det, v = e1.r / det (Moller-Trumbore's solution, with the normal
    given: :func:`cross_fused` of the edges). Both sides of the
    triangle are hit; u, v are the barycentric weights of v1 and v2. The tests run on numerators scaled
    by |det|, so only an accepted hit pays for the division. Its operations are spelt out (the products'
    sums as fused multiply-adds, :func:`cross_fused`, :func:`dot_fused`) and compiled without math flags
    (``EXACT_JIT``, as a function of its own, so that no caller's flags reach it): the SIMD
    :func:`shadelab.trace.simd.nearest_triangle_hit`, which runs the same operations on four triangles
    at once, gives the same bits in every compiled context. :func:`moller_trumbore` is the textbook form.
    """
    cx, cy, cz = v0x - ox, v0y - oy, v0z - oz
    rx, ry, rz = cross_fused(dx, dy, dz, cx, cy, cz)
    det = dot_fused(dx, dy, dz, nx, ny, nz)
    sign = 1.0 if det > 0.0 else -1.0
    det *= sign
    u = dot_fused(e2x, e2y, e2z, rx, ry, rz) * -sign
    v = dot_fused(e1x, e1y, e1z, rx, ry, rz) * sign
    t = dot_fused(cx, cy, cz, nx, ny, nz) * sign
    return scaled_hit(t, u, v, det, t_max)


@nb.njit(**EXACT_JIT)
def cross_fused(ax, ay, az, bx, by, bz):
    """a x b, each component one product and one fused multiply-add (a1 b2 - a2 b1 =
    fma(a1, b2, -(a2 b1))), whatever the caller's flags (``EXACT_JIT``): the normal
    :func:`shadelab.trace.simd.nearest_triangle_hit` computes from a group's edges, and its r = d x c."""
    return fma(ay, bz, -(az * by)), fma(az, bx, -(ax * bz)), fma(ax, by, -(ay * bx))


@nb.njit(**EXACT_JIT)
def dot_fused(ax, ay, az, bx, by, bz):
    """a . b = fma(a2, b2, fma(a1, b1, a0 b0)), as the SIMD triangle test takes it."""
    return fma(az, bz, fma(ay, by, ax * bx))


@nb.njit(**JIT, inline="always")
def moller_trumbore(v0x, v0y, v0z, e1x, e1y, e1z, e2x, e2y, e2z, ox, oy, oz, dx, dy, dz, t_max):
    """The Moller-Trumbore test as published (no stored normal): :func:`triangle_test`'s reference, and
    the brute-force intersector's test. Same arguments (less n) and result."""
    px = dy * e2z - dz * e2y
    py = dz * e2x - dx * e2z
    pz = dx * e2y - dy * e2x
    det = e1x * px + e1y * py + e1z * pz
    sign = 1.0 if det > 0.0 else -1.0
    det *= sign
    tx, ty, tz = ox - v0x, oy - v0y, oz - v0z
    u = (tx * px + ty * py + tz * pz) * sign
    qx = ty * e1z - tz * e1y
    qy = tz * e1x - tx * e1z
    qz = tx * e1y - ty * e1x
    v = (dx * qx + dy * qy + dz * qz) * sign
    t = (e2x * qx + e2y * qy + e2z * qz) * sign
    return scaled_hit(t, u, v, det, t_max)


@nb.njit(**JIT, inline="always")
def ray_triangle(tri, s, ox, oy, oz, dx, dy, dz, t_max):
    """:func:`moller_trumbore` against row s of a (F, 9) table of v0, e1, e2 rows. Returns (t, u, v)."""
    return moller_trumbore(
        tri[s, 0], tri[s, 1], tri[s, 2], tri[s, 3], tri[s, 4], tri[s, 5], tri[s, 6], tri[s, 7], tri[s, 8],
        ox, oy, oz, dx, dy, dz, t_max,
    )  # fmt: skip


@nb.njit(**JIT, inline="always")
def group_hit(groups, g, ox, oy, oz, dx, dy, dz, t_max):
    """The nearest hit among the LANES triangles of group g (:func:`triangle_groups`), one SIMD sequence.

    Returns (t, lane, u, v): t = +inf when no lane has a hit with 0 < t < t_max (metres); the first
    lane on a tie. :func:`group_hit_reference` is its scalar reference.
    """
    return nearest_triangle_hit(groups, g * GROUP_SLOTS, ox, oy, oz, dx, dy, dz, t_max)


@nb.njit(**JIT, inline="always")
def group_blocks(groups, g, ox, oy, oz, dx, dy, dz, t_max):
    """True when a triangle of group g is hit for 0 < t < t_max: :func:`group_hit`'s test alone."""
    return any_triangle_hit(groups, g * GROUP_SLOTS, ox, oy, oz, dx, dy, dz, t_max)


@nb.njit(**JIT, inline="always")
def group_hit_reference(groups, g, ox, oy, oz, dx, dy, dz, t_max):
    """:func:`group_hit` one lane at a time with :func:`triangle_test` (every lane against t_max), the
    normal from :func:`cross_fused`."""
    best_t, best_lane, best_u, best_v = np.inf, 0, 0.0, 0.0
    c = groups[g]
    for j in range(LANES):
        nx, ny, nz = cross_fused(c[3, j], c[4, j], c[5, j], c[6, j], c[7, j], c[8, j])
        t, u, v = triangle_test(
            c[0, j], c[1, j], c[2, j], c[3, j], c[4, j], c[5, j], c[6, j], c[7, j], c[8, j],
            nx, ny, nz, ox, oy, oz, dx, dy, dz, t_max,
        )  # fmt: skip
        if t < BIG and t < best_t:
            best_t, best_lane, best_u, best_v = t, j, u, v
    return best_t, best_lane, best_u, best_v


@nb.njit(**JIT, inline="always")
def _closest_child(links, groups, stack, row, c, entry, ox, oy, oz, dx, dy, dz, hit, near_row, near_t, sp):
    """Child c of ``row`` in :func:`closest_hit`, entered at ``entry``: a leaf's triangles are tested
    now (which may shorten the hit), the nearest interior child is kept in (near_row, near_t) and the
    others are pushed. hit : (t, lane, u, v) so far. Returns (hit, near_row, near_t, sp)."""
    best_t = hit[0]
    if entry > best_t:  # missed (+inf), or entered beyond a hit found in this row's leaves
        return hit, near_row, near_t, sp
    ref = links[row, REF + c]
    if ref < 0:
        best_t, best_lane, best_u, best_v = hit
        g0 = -ref - 1
        for g in range(g0, g0 + links[row, COUNT + c]):
            t, lane, u, v = group_hit(groups, g, ox, oy, oz, dx, dy, dz, best_t)
            if t < best_t:
                best_t, best_lane, best_u, best_v = t, g * LANES + lane, u, v
        return (best_t, best_lane, best_u, best_v), near_row, near_t, sp
    if entry < near_t:
        ref, entry, near_row, near_t = near_row, near_t, ref, entry
    if ref >= 0:
        stack[sp] = ref
        stack[sp + 1] = entry
        sp += 2
    return hit, near_row, near_t, sp


@nb.njit(**JIT, inline="always")
def closest_hit(nodes, links, groups, stack, ox, oy, oz, dx, dy, dz, t_max):
    """Nearest intersection of the ray o + t d, 0 < t < t_max (world, metres; d need not be unit).

    nodes, links : the traversal layout (:func:`pack_nodes`); groups : the leaves' triangle groups
        (:func:`triangle_groups`).
    stack : (S,) float64 scratch of at least BVH.stack_size entries (one per thread): pairs of
        (row, entry distance); a row number is exact in float64 up to 2^53 rows.
    Returns (lane, t, u, v): the lane index g LANES + j of the triangle hit (-1 on a miss; see
    BVH.lane_slot) and the barycentric weights of its v1 and v2.
    """
    return closest_hit_from(nodes, links, groups, 0, stack, ox, oy, oz, dx, dy, dz, t_max)


@nb.njit(**UNCOUNTED_JIT)
def closest_hit_from(nodes, links, groups, root, stack, ox, oy, oz, dx, dy, dz, t_max):
    """:func:`closest_hit` from traversal row ``root`` (see :func:`any_hit_from`)."""
    i = (safe_inverse(dx), safe_inverse(dy), safe_inverse(dz))
    oi = (ox * i[0], oy * i[1], oz * i[2])
    near = near_planes(i[0], i[1], i[2])
    best_t = t_max
    best_slot = -1
    best_u = 0.0
    best_v = 0.0
    row = root
    sp = 0
    while True:
        near_row, near_t = -1, BIG  # the nearest interior child, visited next; the others are pushed
        entries = row_entries(nodes, row, near, oi, i, best_t)
        # the four children one after the other, written out: a loop indexes the tuple through a jump table
        hit = (best_t, best_slot, best_u, best_v)
        hit, near_row, near_t, sp = _closest_child(
            links, groups, stack, row, 0, entries[0], ox, oy, oz, dx, dy, dz, hit, near_row, near_t, sp
        )
        hit, near_row, near_t, sp = _closest_child(
            links, groups, stack, row, 1, entries[1], ox, oy, oz, dx, dy, dz, hit, near_row, near_t, sp
        )
        hit, near_row, near_t, sp = _closest_child(
            links, groups, stack, row, 2, entries[2], ox, oy, oz, dx, dy, dz, hit, near_row, near_t, sp
        )
        hit, near_row, near_t, sp = _closest_child(
            links, groups, stack, row, 3, entries[3], ox, oy, oz, dx, dy, dz, hit, near_row, near_t, sp
        )
        best_t, best_slot, best_u, best_v = hit
        if near_row >= 0 and near_t <= best_t:
            row = near_row
            continue
        # pop the next row the ray enters before the current closest hit
        found = False
        while sp > 0:
            sp -= 2
            if stack[sp + 1] <= best_t:
                row = int(stack[sp])
                found = True
                break
        if not found:
            break
    return best_slot, best_t, best_u, best_v


@nb.njit(**JIT, inline="always")
def _any_child(links, groups, stack, row, c, entry, ox, oy, oz, dx, dy, dz, t_max, blocked, sp):
    """Child c of ``row`` in :func:`any_hit`, unless an earlier child already ``blocked`` the ray: a
    leaf's triangles are tested, an interior child entered before t_max is pushed. Returns (blocked, sp)."""
    if blocked or entry > t_max:
        return blocked, sp
    ref = links[row, REF + c]
    if ref < 0:
        g0 = -ref - 1
        for g in range(g0, g0 + links[row, COUNT + c]):
            if group_blocks(groups, g, ox, oy, oz, dx, dy, dz, t_max):
                return True, sp
        return False, sp
    stack[sp] = ref
    return False, sp + 1


@nb.njit(**JIT, inline="always")
def any_hit(nodes, links, groups, stack, ox, oy, oz, dx, dy, dz, t_max):
    """True when anything blocks the ray o + t d for 0 < t < t_max (a shadow query)."""
    return any_hit_from(nodes, links, groups, 0, stack, ox, oy, oz, dx, dy, dz, t_max)


@nb.njit(**UNCOUNTED_JIT)
def any_hit_from(nodes, links, groups, root, stack, ox, oy, oz, dx, dy, dz, t_max):
    """:func:`any_hit` from traversal row ``root`` (the root of a tree whose rows follow another's in
    the same arrays: :func:`shadelab.trace.occluders.shadow_rows`)."""
    i = (safe_inverse(dx), safe_inverse(dy), safe_inverse(dz))
    oi = (ox * i[0], oy * i[1], oz * i[2])
    near = near_planes(i[0], i[1], i[2])
    row = root
    sp = 0
    while True:
        entries = row_entries(nodes, row, near, oi, i, t_max)
        # written out, child by child, as in closest_hit (a loop indexes the tuple through a jump table)
        blocked, sp = _any_child(
            links, groups, stack, row, 0, entries[0], ox, oy, oz, dx, dy, dz, t_max, False, sp
        )
        blocked, sp = _any_child(
            links, groups, stack, row, 1, entries[1], ox, oy, oz, dx, dy, dz, t_max, blocked, sp
        )
        blocked, sp = _any_child(
            links, groups, stack, row, 2, entries[2], ox, oy, oz, dx, dy, dz, t_max, blocked, sp
        )
        blocked, sp = _any_child(
            links, groups, stack, row, 3, entries[3], ox, oy, oz, dx, dy, dz, t_max, blocked, sp
        )
        if blocked:
            return True
        if sp == 0:
            return False
        sp -= 1
        row = int(stack[sp])
