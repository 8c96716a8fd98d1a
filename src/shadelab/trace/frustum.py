"""Primary visibility per pixel: the camera rays of one pixel meet only the triangles in its frustum.

Every camera ray of pixel (x, y) starts at the eye and passes through the pixel's square on the image
plane, so it stays inside the pyramid from the eye through that square (a prism for an orthographic
camera): the pixel's frustum, bounded by four side planes. This is the rasterizer's clipping against
the view frustum, done per pixel. A traversal of the BVH with those planes (:func:`frustum_groups`)
finds the SIMD triangle groups with a triangle not wholly outside one of them; when there are at
most CANDIDATE_GROUPS, each sample of the pixel tests just those groups (:func:`camera_hit`) instead
of traversing the BVH from its root.

A render finds every pixel's groups once, before its first pass (:func:`candidate_table`: 4 bytes
per group and pixel); a pixel with more groups (a fine mesh behind it) is traced through the BVH. The
test is the BVH's own (:func:`shadelab.trace.simd.nearest_triangle_hit` on the same groups), so a ray
gets the same hit, bit for bit, as :func:`~.bvh_traversal.closest_hit` gives it; only which of two
triangles hit at exactly the same distance is reported may differ. The frustum is the pixel's square
widened by FRUSTUM_MARGIN of a pixel on each side: far more than the rounding of a ray's direction,
of its triangle test or of the plane tests, so no triangle a camera ray of the pixel hits is left out.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..brdf.jit import JIT, PARALLEL_JIT
from .aggregate import closest_hit
from .bvh_layout import COUNT, GROUP_SLOTS, HI, LO, REF, WIDTH
from .bvh_traversal import BIG
from .prepare import parallel_parts, rejoined
from .simd import LANES, nearest_triangle_hit
from .surface import CAM_ORTHO, camera_ray

CANDIDATE_GROUPS = 3  # a pixel with more triangle groups in its frustum is traced through the BVH
TABLE_SLOTS = 1 + CANDIDATE_GROUPS  # per pixel: the number of groups (-1: too many), then the groups
FRUSTUM_MARGIN = 1e-3  # pixels added on each side of the pixel's square
MIN_SAMPLES = 4  # renders of fewer samples per pixel trace every camera ray through the BVH
PLANES = 4
PLANE_SIZE = 6  # a point on the plane (xyz), then its inward normal (xyz)


@nb.njit(**JIT, inline="always")
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@nb.njit(**JIT, inline="always")
def _side(planes, k, q0, q1, q2):
    """Signed distance (times the normal's length) of point q from plane k, positive inside."""
    return (
        planes[k, 3] * (q0 - planes[k, 0])
        + planes[k, 4] * (q1 - planes[k, 1])
        + planes[k, 5] * (q2 - planes[k, 2])
    )


@nb.njit(**JIT, inline="always")
def pixel_frustum(cam, width, height, x, y, planes):
    """Write to ``planes`` (PLANES, PLANE_SIZE) float64 the four side planes of pixel (x, y)'s frustum
    (pixels, row 0 at the top), widened by FRUSTUM_MARGIN pixel: per plane a point on it and its inward
    normal (world, metres; not unit). ``cam`` : :func:`shadelab.trace.surface.camera_record`."""
    lo, hi = -FRUSTUM_MARGIN, 1.0 + FRUSTUM_MARGIN
    corners = (
        camera_ray(cam, width, height, x, y, lo, lo),
        camera_ray(cam, width, height, x, y, hi, lo),
        camera_ray(cam, width, height, x, y, hi, hi),
        camera_ray(cam, width, height, x, y, lo, hi),
    )
    cx, cy, cz = 0.0, 0.0, 0.0  # a point inside the frustum: the corners' mean at unit distance
    for k in range(PLANES):
        o, d = corners[k]
        cx += 0.25 * (o[0] + d[0])
        cy += 0.25 * (o[1] + d[1])
        cz += 0.25 * (o[2] + d[2])
    for k in range(PLANES):
        o, d = corners[k]
        o2, d2 = corners[(k + 1) % PLANES]
        if cam[CAM_ORTHO] != 0.0:  # the plane through two corner rays' origins along the common direction
            n = _cross((o2[0] - o[0], o2[1] - o[1], o2[2] - o[2]), d)
        else:  # the plane through the eye and two corner directions
            n = _cross(d, d2)
        planes[k, 0], planes[k, 1], planes[k, 2] = o[0], o[1], o[2]
        planes[k, 3], planes[k, 4], planes[k, 5] = n[0], n[1], n[2]
        if _side(planes, k, cx, cy, cz) < 0.0:
            planes[k, 3], planes[k, 4], planes[k, 5] = -n[0], -n[1], -n[2]


@nb.njit(**JIT, inline="always")
def box_outside(planes, lo0, lo1, lo2, hi0, hi1, hi2):
    """True when the box (world, metres) lies wholly outside one of the frustum's planes: its corner
    farthest along that plane's inward normal is outside it. An inverted (empty) box is outside."""
    if not (lo0 <= hi0 and lo1 <= hi1 and lo2 <= hi2):
        return True
    for k in range(PLANES):
        q0 = hi0 if planes[k, 3] >= 0.0 else lo0
        q1 = hi1 if planes[k, 4] >= 0.0 else lo1
        q2 = hi2 if planes[k, 5] >= 0.0 else lo2
        if _side(planes, k, q0, q1, q2) < 0.0:
            return True
    return False


@nb.njit(**JIT, inline="always")
def triangle_outside(planes, p, i0, i1, i2):
    """True when triangle (p[i0], p[i1], p[i2]) (rows of the (V, 3) positions) lies wholly outside one
    of the frustum's planes (all three corners outside it)."""
    for k in range(PLANES):
        if (
            _side(planes, k, p[i0, 0], p[i0, 1], p[i0, 2]) < 0.0
            and _side(planes, k, p[i1, 0], p[i1, 1], p[i1, 2]) < 0.0
            and _side(planes, k, p[i2, 0], p[i2, 1], p[i2, 2]) < 0.0
        ):
            return True
    return False


@nb.njit(**JIT, inline="always")
def _group_in_frustum(ks, planes, g):
    """True when a triangle of group g (a BVH triangle group) is not wholly outside the frustum."""
    for j in range(LANES):
        f = ks.aggregate.lane_face[g * LANES + j]
        if f >= 0 and not triangle_outside(
            planes, ks.positions, ks.faces[f, 0], ks.faces[f, 1], ks.faces[f, 2]
        ):
            return True
    return False


@nb.njit(**JIT, inline="always")
def frustum_groups(ks, stack, planes, out):
    """Write to out[1:] the BVH triangle groups of ``ks`` (a KernelScene) that hold a triangle not
    wholly outside the frustum ``planes`` (see :func:`pixel_frustum`), and to out[0] their number, or
    -1 when there are more than CANDIDATE_GROUPS (then out[1:] is unspecified).

    out : (TABLE_SLOTS,) int32; stack : (S,) float64 scratch of at least BVH.stack_size entries."""
    nodes, links = ks.aggregate.nodes, ks.aggregate.links
    n = 0
    sp = 0
    row = 0
    while True:
        for c in range(WIDTH):
            if box_outside(
                planes,
                nodes[row, LO + c],
                nodes[row, LO + WIDTH + c],
                nodes[row, LO + 2 * WIDTH + c],
                nodes[row, HI + c],
                nodes[row, HI + WIDTH + c],
                nodes[row, HI + 2 * WIDTH + c],
            ):
                continue
            ref = links[row, REF + c]
            if ref >= 0:
                stack[sp] = ref
                sp += 1
                continue
            g0 = -ref - 1
            for g in range(g0, g0 + links[row, COUNT + c]):
                if not _group_in_frustum(ks, planes, g):
                    continue
                if n == CANDIDATE_GROUPS:
                    out[0] = -1
                    return
                n += 1
                out[n] = g
        if sp == 0:
            break
        sp -= 1
        row = int(stack[sp])
    out[0] = n


@nb.njit(**JIT)
def candidate_row(ks, cam, width, height, y, stack, planes, table):
    """Row y of :func:`candidate_table`; stack, planes : the row's scratch (BVH.stack_size,) and
    (PLANES, PLANE_SIZE). A plain function, so that the parallel loop's passes see one call."""
    for x in range(width):
        pixel_frustum(cam, width, height, x, y, planes)
        frustum_groups(ks, stack, planes, table[y, x])


@nb.njit(**PARALLEL_JIT)
def _candidate_table(scene_fields, aggregate_fields, convex, cam, width, height, stack_size):
    table = np.empty((height, width, TABLE_SLOTS), np.int32)
    for y in nb.prange(height):
        ks = rejoined(scene_fields, aggregate_fields, convex)
        candidate_row(ks, cam, width, height, y, np.empty(stack_size), np.empty((PLANES, PLANE_SIZE)), table)
    return table


def candidate_table(ks, cam, width: int, height: int, stack_size: int) -> np.ndarray:
    """(height, width, TABLE_SLOTS) int32: for each pixel (row 0 at the top) :func:`frustum_groups` of
    its frustum. ks : KernelScene; cam : :func:`shadelab.trace.surface.camera_record`; stack_size :
    BVH.stack_size."""
    return _candidate_table(*parallel_parts(ks), cam, width, height, stack_size)


def no_candidates() -> np.ndarray:
    """The candidate table of a render that traces every camera ray through the BVH."""
    return np.zeros((0, 0, TABLE_SLOTS), np.int32)


@nb.njit(**JIT, inline="always")
def camera_hit(ks, stack, table, x, y, o, d):
    """(hit face, t, u, v) of the nearest hit of camera ray o + t d of pixel (x, y) (face -1 on a miss;
    see :func:`shadelab.trace.aggregate.closest_hit`): from the pixel's groups in ``table``
    (:func:`candidate_table`) when it has them there, else the scene's query
    (:func:`shadelab.trace.aggregate.closest_hit`)."""
    groups = ks.aggregate.groups
    if table.shape[0] > 0 and table[y, x, 0] >= 0:
        best_t, best_lane, best_u, best_v = BIG, -1, 0.0, 0.0
        for k in range(1, 1 + table[y, x, 0]):
            g = table[y, x, k]
            t, j, u, v = nearest_triangle_hit(
                groups, g * GROUP_SLOTS, o[0], o[1], o[2], d[0], d[1], d[2], best_t
            )
            if t < best_t:
                best_t, best_lane, best_u, best_v = t, g * LANES + j, u, v
        best_face = ks.aggregate.lane_face[best_lane] if best_lane >= 0 else -1
        return best_face, best_t, best_u, best_v
    return closest_hit(ks.aggregate, stack, -1, o, d)
