"""A slow, plain NumPy rasterizer for tiny images: the reference the fast pipeline is tested against.

It follows the same conventions (snapped screen coordinates, top-left fill rule, NDC depth test with the
earlier triangle winning ties, perspective-correct barycentrics) with none of the machinery: one
triangle at a time, near-plane clipping on Python lists, no tiles, no guard band (keep test geometry
within a few screen widths of the view).
"""

from __future__ import annotations

import numpy as np

from ..scene.geometry import merge_meshes
from ..scene.types import Scene
from .resolve import sample_grid
from .transform import projection_matrix
from .types import Fragments
from .viewport import SUBPIXEL


def _clip_near(corners: list[np.ndarray]) -> list[np.ndarray]:
    """Clip a polygon (rows: x, y, z, w, then 3 weights) by the near plane z + w >= 0."""
    out = []
    for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
        da, db = a[2] + a[3], b[2] + b[3]
        if da >= 0:
            out.append(a)
        if (da >= 0) != (db >= 0):
            out.append(a + da / (da - db) * (b - a))
    return out


def _to_screen(c: np.ndarray, width: int, height: int) -> tuple[float, float, float, float]:
    x = (0.5 + 0.5 * c[0] / c[3]) * width
    y = (0.5 - 0.5 * c[1] / c[3]) * height
    snap = lambda t: np.floor(t * SUBPIXEL + 0.5) / SUBPIXEL  # noqa: E731
    return snap(x), snap(y), c[2] / c[3], 1.0 / c[3]


def _rasterize_one(corners, weights, face, width, height, face_id, bary, depth, cull_backfaces):
    (x0, y0, z0, q0), (x1, y1, z1, q1), (x2, y2, z2, q2) = corners
    area2 = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    if area2 == 0 or (cull_backfaces and area2 > 0):
        return
    w = np.array(weights)
    if area2 < 0:
        x1, y1, z1, q1, x2, y2, z2, q2 = x2, y2, z2, q2, x1, y1, z1, q1
        w = w[[0, 2, 1]]
        area2 = -area2
    j = np.arange(
        max(0, int(np.ceil(min(x0, x1, x2) - 0.5))), min(width - 1, int(np.floor(max(x0, x1, x2) - 0.5))) + 1
    )
    i = np.arange(
        max(0, int(np.ceil(min(y0, y1, y2) - 0.5))), min(height - 1, int(np.floor(max(y0, y1, y2) - 0.5))) + 1
    )
    if j.size == 0 or i.size == 0:
        return
    px, py = np.meshgrid(j + 0.5, i + 0.5)
    inside = np.ones(px.shape, dtype=bool)
    lam = []
    for (ax, ay), (bx, by) in (((x1, y1), (x2, y2)), ((x2, y2), (x0, y0)), ((x0, y0), (x1, y1))):
        e = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
        top_left = (by - ay) < 0 or ((by - ay) == 0 and (bx - ax) > 0)
        inside &= (e > 0) | ((e == 0) & top_left)
        lam.append(e / area2)
    z = lam[0] * z0 + lam[1] * z1 + lam[2] * z2
    region = np.ix_(i, j)
    win = inside & (z < depth[region]) & (z <= 1.0)
    q = np.stack([lam[0] * q0, lam[1] * q1, lam[2] * q2])
    b = q / q.sum(axis=0)
    original = np.einsum("kij,kc->ijc", b, w)
    depth[region] = np.where(win, z, depth[region])
    face_id[region] = np.where(win, face, face_id[region])
    bary[region] = np.where(win[..., None], original[..., 1:], bary[region])


def reference_fragments(scene: Scene) -> Fragments:
    """The visibility buffer of ``scene`` on its sample grid (resolution x spp sub-grid), slowly."""
    width, height = scene.camera.resolution
    sx, sy = sample_grid(scene.render.spp)
    width, height = width * sx, height * sy
    geom = merge_meshes(scene)
    world_to_clip = projection_matrix(scene.camera) @ scene.camera.world_to_camera()
    clip = np.c_[geom.positions, np.ones(len(geom.positions))] @ world_to_clip.T
    face_id = np.full((height, width), -1, dtype=np.int64)
    bary = np.zeros((height, width, 2))
    depth = np.full((height, width), np.inf)
    deferred = []
    for f, face in enumerate(geom.faces):
        c = clip[face]
        x, y, z, w = c.T
        if any(np.all(t) for t in (x < -w, x > w, y < -w, y > w, z < -w, z > w)):
            continue
        rows = [np.r_[c[k], np.eye(3)[k]] for k in range(3)]
        if np.all(z + w >= 0):
            corners = [_to_screen(r, width, height) for r in rows]
            _rasterize_one(
                corners, np.eye(3), f, width, height, face_id, bary, depth, scene.render.cull_backfaces
            )
        else:
            deferred.append((f, _clip_near(rows)))
    for f, poly in deferred:  # clipped triangles come after all faces, as in the fast path
        for t in range(1, len(poly) - 1):
            tri = [poly[0], poly[t], poly[t + 1]]
            corners = [_to_screen(r, width, height) for r in tri]
            weights = np.array([r[4:] for r in tri])
            _rasterize_one(
                corners, weights, f, width, height, face_id, bary, depth, scene.render.cull_backfaces
            )
    return Fragments(face_id=face_id, bary=bary, depth=depth)


def _reference_light(brdf, lights, ambient, p, n, v, g) -> np.ndarray:
    """L = ka La + sum_j f_r E_j cos(theta_j) at point p, unit normal n, unit view direction v (world),
    over the lights on the viewer's side of the geometric normal g."""
    from ..brdf.frame import orthonormal_basis, to_local
    from ..brdf.kernels import brdf_ambient
    from ..scene.lights import light_incidence

    t, b = orthonormal_basis(*n)
    frame = (t, b, tuple(n))
    wo = np.array(to_local(*frame, tuple(v)))
    if wo[2] < 1e-4 and not brdf.is_delta:  # view below an interpolated normal: onto the horizon
        wo = np.array([*(wo[:2] * np.sqrt((1 - 1e-8) / np.dot(wo[:2], wo[:2]))), 1e-4])
    blob = brdf.blob if brdf.blob.size else np.zeros(1)
    total = np.array(brdf_ambient(brdf.record, blob, abs(wo[2]))) * ambient
    for rec in lights:
        wx, wy, wz, er, eg, eb, _ = light_incidence(rec, *p)
        cos_i = float(np.dot(n, (wx, wy, wz)))
        if cos_i > 0 and np.dot(g, (wx, wy, wz)) > 0:
            wi = np.array(to_local(*frame, (wx, wy, wz)))
            total += brdf.eval(wi, wo) * np.array([er, eg, eb]) * cos_i
    return total


def reference_shade(scene: Scene, fragments: Fragments) -> np.ndarray:
    """(Hs, Ws, 3) radiance of the visibility buffer, one sample at a time (no textures, no shadows).

    The same rules as :mod:`shadelab.raster.shading` (modes, facing, emission), written plainly.
    """
    from ..scene.lights import ambient_radiance, pack_lights

    geom = merge_meshes(scene)
    lights, ambient = pack_lights(scene.lights), ambient_radiance(scene.lights)
    mode = scene.render.shading
    eye = np.asarray(scene.camera.position, float)
    forward = -scene.camera.basis()[2]

    def view(p):
        if scene.camera.projection == "orthographic":
            return -forward
        return (eye - p) / np.linalg.norm(eye - p)

    out = np.broadcast_to(np.asarray(scene.background, float), fragments.face_id.shape + (3,)).copy()
    for i, j in zip(*np.nonzero(fragments.face_id >= 0), strict=True):
        f = fragments.face_id[i, j]
        m = geom.face_material[f]
        brdf = scene.materials[m].brdf
        b1, b2 = fragments.bary[i, j]
        w = np.array([1 - b1 - b2, b1, b2])
        corners = geom.positions[geom.faces[f]]
        normals = geom.normals[geom.faces[f]]
        p = w @ corners
        ng = geom.face_normals[f]
        front = np.dot(ng, view(p)) > 0
        if not front and not geom.two_sided[m]:
            out[i, j] = 0.0
            continue
        sign = 1.0 if front or brdf.name == "dielectric" else -1.0
        if mode == "flat":
            c = corners.mean(axis=0)
            colour = _reference_light(brdf, lights, ambient, c, sign * ng, view(c), sign * ng)
        elif mode == "gouraud":
            colour = sum(
                w[k]
                * _reference_light(
                    brdf, lights, ambient, corners[k], sign * normals[k], view(corners[k]), sign * normals[k]
                )
                for k in range(3)
            )
        else:
            n = w @ normals
            colour = _reference_light(
                brdf, lights, ambient, p, sign * n / np.linalg.norm(n), view(p), sign * ng
            )
        out[i, j] = colour + geom.emission[m]
    return out
