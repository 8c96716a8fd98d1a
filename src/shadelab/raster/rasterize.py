"""Rasterization with a depth buffer, one tile per thread, into the visibility buffer (:class:`Fragments`).

A sample (i, j) at (j + 0.5, i + 0.5) is inside a triangle when its three edge functions are positive,
or zero on a *top* or *left* edge (the top-left fill rule: a sample on an edge shared by two triangles
belongs to exactly one). Screen-linear barycentrics l_k = e_k / (2 area) interpolate the NDC depth;
the perspective-correct weights, which interpolate world-space attributes, are
b_k = (l_k / w_k) / sum_j (l_j / w_j).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..brdf.jit import JIT, PARALLEL_JIT
from .binning import TILE, TileBins
from .buffers import frame_buffer
from .corners import corner, signed_area2
from .types import Fragments, ScreenTriangles
from .viewport import SUBPIXEL

EDGE_STEP = 1.0 / (SUBPIXEL * SUBPIXEL)  # edge functions are exact multiples of this
TILE_GROUPS = 64
NARROW_SPAN = 8  # boxes at most this many samples wide are scanned, not solved for the run start


@nb.njit(**JIT)
def is_top_left(ax, ay, bx, by):
    """Edge a -> b of a triangle with positive signed_area2 (y down) is a top or a left edge."""
    dy = by - ay
    return dy < 0.0 or (dy == 0.0 and bx - ax > 0.0)


@nb.njit(**JIT)
def edge_function(ax, ay, bx, by, px, py):
    """(b - a) x (p - a): positive on the inside of edge a -> b of a positive-area triangle."""
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


@nb.njit(inline="always", **JIT)
def span_start(e, step, bias, n_max):
    """The smallest n in 0..n_max with e + n step >= bias (an edge function e stepping by ``step`` per
    sample passes the fill rule's ``bias``), or n_max + 1 when there is none.

    The division only estimates n; the result is then checked with the exact edge values (multiples of
    EDGE_STEP, so e + n step is exact), so it agrees with testing every sample.
    """
    if e >= bias:
        return 0
    if step <= 0.0:
        return n_max + 1
    estimate = math.ceil((bias - e) / step)
    if estimate > n_max + 1:
        return n_max + 1
    n = int(estimate)
    if n > 0 and e + (n - 1) * step >= bias:
        n -= 1
    elif e + n * step < bias:
        n += 1
    return min(n, n_max + 1)


@nb.njit(inline="always", **JIT)  # inlined into the tile loop: no call per triangle
def _raster_triangle(
    t,
    n_faces,
    faces,
    screen,
    clipped_screen,
    clipped_weights,
    clipped_face,
    tj0,
    tj1,
    ti0,
    ti1,
    bounds,
    face_id,
    bary,
    depth,
):
    # the triangle's sample box (from culling) clipped to the tile; empty: no corner is even read
    jmin, jmax = max(bounds[t, 0], tj0), min(bounds[t, 1], tj1)
    imin, imax = max(bounds[t, 2], ti0), min(bounds[t, 3], ti1)
    if jmin > jmax or imin > imax:
        return
    x0, y0, z0, iw0 = corner(t, 0, n_faces, faces, screen, clipped_screen)
    x1, y1, z1, iw1 = corner(t, 1, n_faces, faces, screen, clipped_screen)
    x2, y2, z2, iw2 = corner(t, 2, n_faces, faces, screen, clipped_screen)
    # columns 1, 2 of the corner weights w.r.t. the original face (identity for unclipped faces)
    w01, w02, w11, w12, w21, w22 = 0.0, 0.0, 1.0, 0.0, 0.0, 1.0
    f = t
    if t >= n_faces:
        c = t - n_faces
        f = clipped_face[c]
        w01, w02 = clipped_weights[c, 0, 1], clipped_weights[c, 0, 2]
        w11, w12 = clipped_weights[c, 1, 1], clipped_weights[c, 1, 2]
        w21, w22 = clipped_weights[c, 2, 1], clipped_weights[c, 2, 2]
    area2 = signed_area2(x0, y0, x1, y1, x2, y2)
    if area2 < 0.0:  # make the winding positive: swap corners 1 and 2
        x1, y1, z1, iw1, x2, y2, z2, iw2 = x2, y2, z2, iw2, x1, y1, z1, iw1
        w11, w12, w21, w22 = w21, w22, w11, w12
        area2 = -area2
    bias0 = 0.0 if is_top_left(x1, y1, x2, y2) else EDGE_STEP
    bias1 = 0.0 if is_top_left(x2, y2, x0, y0) else EDGE_STEP
    bias2 = 0.0 if is_top_left(x0, y0, x1, y1) else EDGE_STEP
    step0, step1, step2 = -(y2 - y1), -(y0 - y2), -(y1 - y0)
    inv_area2 = 1.0 / area2
    px = jmin + 0.5
    n_max = jmax - jmin
    for i in range(imin, imax + 1):
        py = i + 0.5
        e0 = edge_function(x1, y1, x2, y2, px, py)
        e1 = edge_function(x2, y2, x0, y0, px, py)
        e2 = edge_function(x0, y0, x1, y1, px, py)
        # the inside samples of a row are one run (a convex shape): in a wide box jump to its start
        # (three divisions), in a narrow one just test from the left; stop at the run's end
        n = 0
        if n_max >= NARROW_SPAN:
            n = max(span_start(e0, step0, bias0, n_max), span_start(e1, step1, bias1, n_max))
            n = max(n, span_start(e2, step2, bias2, n_max))
            if n > n_max:
                continue
            e0, e1, e2 = e0 + n * step0, e1 + n * step1, e2 + n * step2
        entered = False
        row = np.uint64(i)  # unsigned indices: no wrap-around of negative ones to compute per sample
        for j in range(jmin + n, jmax + 1):
            if e0 >= bias0 and e1 >= bias1 and e2 >= bias2:
                entered = True
                col = np.uint64(j)
                l0, l1, l2 = e0 * inv_area2, e1 * inv_area2, e2 * inv_area2
                z = l0 * z0 + l1 * z1 + l2 * z2
                if z < depth[row, col] and z <= 1.0:
                    q0, q1, q2 = l0 * iw0, l1 * iw1, l2 * iw2
                    inv_q = 1.0 / (q0 + q1 + q2)
                    b0, b1, b2 = q0 * inv_q, q1 * inv_q, q2 * inv_q
                    depth[row, col] = z
                    face_id[row, col] = f
                    bary[row, col, 0] = b0 * w01 + b1 * w11 + b2 * w21
                    bary[row, col, 1] = b0 * w02 + b1 * w12 + b2 * w22
            elif entered:
                break
            e0 += step0
            e1 += step1
            e2 += step2


@nb.njit(**PARALLEL_JIT)
def _raster_tiles(
    start,
    ids,
    tiles_x,
    faces,
    screen,
    clipped_screen,
    clipped_weights,
    clipped_face,
    bounds,
    face_id,
    bary,
    depth,
):
    height, width = depth.shape
    n_faces = faces.shape[0]
    n_tiles = start.shape[0] - 1
    for group in nb.prange(TILE_GROUPS):  # interleaved tiles balance the threads' loads
        for k in range(group, n_tiles, TILE_GROUPS):
            tj0, ti0 = (k % tiles_x) * TILE, (k // tiles_x) * TILE
            tj1, ti1 = min(tj0 + TILE, width) - 1, min(ti0 + TILE, height) - 1
            # bary is left as it is where no triangle lands (face_id -1 there: nothing reads it)
            for i in range(ti0, ti1 + 1):
                # slices, not a loop over signed j: that one compiles to scatter stores (the negative
                # index wrap-around)
                depth[i, tj0 : tj1 + 1] = np.inf
                face_id[i, tj0 : tj1 + 1] = -1
            for s in range(start[k], start[k + 1]):
                _raster_triangle(
                    ids[s],
                    n_faces,
                    faces,
                    screen,
                    clipped_screen,
                    clipped_weights,
                    clipped_face,
                    tj0,
                    tj1,
                    ti0,
                    ti1,
                    bounds,
                    face_id,
                    bary,
                    depth,
                )


def raster_stage(triangles: ScreenTriangles, faces: np.ndarray, bins: TileBins) -> Fragments:
    """Rasterize the binned triangles into a (height, width) visibility buffer (see :class:`Fragments`)."""
    h, w = triangles.height, triangles.width
    face_id = frame_buffer("face_id", (h, w), np.int64)
    bary = frame_buffer("bary", (h, w, 2), np.float64)
    depth = frame_buffer("ndc_depth", (h, w), np.float64)
    _raster_tiles(
        bins.start,
        bins.ids,
        bins.tiles_x,
        faces,
        triangles.screen,
        triangles.clipped_screen,
        triangles.clipped_weights,
        triangles.clipped_face,
        triangles.bounds,
        face_id,
        bary,
        depth,
    )
    return Fragments(face_id=face_id, bary=bary, depth=depth)
