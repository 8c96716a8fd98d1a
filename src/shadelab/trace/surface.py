"""What the integrators do at a surface point: rays, hit records, light sampling, shadow rays.

Every function here is an njit building block shared by the Whitted and path integrators. ``ks`` is
the :class:`~shadelab.trace.prepare.KernelScene` named tuple of arrays; directions are world-space
3-tuples of float64, positions in metres.

Self-intersection: a ray leaving a surface starts at the hit point moved along the *geometric*
normal, to the side the ray leaves by, by ``OFFSET_EPS x (1 + max |p_i|)`` (the scale of the
floating-point error of p, as in pbrt and Mitsuba; :func:`shadelab.scene.illumination.offset_origin`,
the rasterizer's too). Shadow rays are offset at both ends.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..brdf.frame import normalize, orthonormal_basis, to_local
from ..brdf.jit import JIT
from ..brdf.kernels import brdf_eval, brdf_pdf
from ..scene.illumination import local_illumination, offset_origin
from ..scene.texturing import is_textured, textured_record
from .aggregate import occluded

# light samples seen at a smaller cosine from the emitter are dropped (their share of the light is as
# small): a point in the emitter's own plane has a cosine of rounding noise, and the shadow ray's
# offsets, whose side that noise picks, could put its ends on both sides of the plane
# (:mod:`shadelab.trace.occluders` leaves out what lies behind an emitter)
GRAZING_COS = 1e-9

# camera record layout (see camera_record)
CAM_POSITION = 0
CAM_RIGHT = 3
CAM_UP = 6
CAM_BACK = 9
CAM_HALF_HEIGHT = 12  # tan(fov_y / 2) (perspective) or ortho_height / 2 (orthographic), at distance 1
CAM_ASPECT = 13
CAM_ORTHO = 14
CAM_SIZE = 15


def camera_record(camera) -> np.ndarray:
    """(CAM_SIZE,) float64 packing of a :class:`~shadelab.scene.types.Camera` for the kernels."""
    right, up, back = camera.basis()
    w, h = camera.resolution
    rec = np.zeros(CAM_SIZE)
    rec[CAM_POSITION : CAM_POSITION + 3] = camera.position
    rec[CAM_RIGHT : CAM_RIGHT + 3] = right
    rec[CAM_UP : CAM_UP + 3] = up
    rec[CAM_BACK : CAM_BACK + 3] = back
    if camera.projection == "orthographic":
        rec[CAM_HALF_HEIGHT] = 0.5 * camera.ortho_height
        rec[CAM_ORTHO] = 1.0
    else:
        rec[CAM_HALF_HEIGHT] = math.tan(math.radians(camera.fov_y) / 2.0)
    rec[CAM_ASPECT] = w / h
    return rec


@nb.njit(**JIT, inline="always")
def camera_ray(cam, width, height, x, y, jx, jy):
    """Ray through image point (x + jx, y + jy) (pixels, row 0 at the top): (origin, unit direction)."""
    sx = (2.0 * (x + jx) / width - 1.0) * cam[CAM_HALF_HEIGHT] * cam[CAM_ASPECT]
    sy = (1.0 - 2.0 * (y + jy) / height) * cam[CAM_HALF_HEIGHT]
    px, py, pz = cam[CAM_POSITION], cam[CAM_POSITION + 1], cam[CAM_POSITION + 2]
    if cam[CAM_ORTHO] != 0.0:
        o = (
            px + sx * cam[CAM_RIGHT] + sy * cam[CAM_UP],
            py + sx * cam[CAM_RIGHT + 1] + sy * cam[CAM_UP + 1],
            pz + sx * cam[CAM_RIGHT + 2] + sy * cam[CAM_UP + 2],
        )
        return o, (-cam[CAM_BACK], -cam[CAM_BACK + 1], -cam[CAM_BACK + 2])
    d = normalize(
        (
            sx * cam[CAM_RIGHT] + sy * cam[CAM_UP] - cam[CAM_BACK],
            sx * cam[CAM_RIGHT + 1] + sy * cam[CAM_UP + 1] - cam[CAM_BACK + 1],
            sx * cam[CAM_RIGHT + 2] + sy * cam[CAM_UP + 2] - cam[CAM_BACK + 2],
        )
    )
    return (px, py, pz), d


@nb.njit(**JIT, inline="always")
def hit_point(ks, f, u, v):
    """Face index, position, geometric normal (front side) and shading normal (same side) of a hit on
    face f at barycentrics (u, v) of its second and third corners."""
    i0, i1, i2 = ks.faces[f, 0], ks.faces[f, 1], ks.faces[f, 2]
    w = 1.0 - u - v
    P, N = ks.positions, ks.normals
    p = (
        w * P[i0, 0] + u * P[i1, 0] + v * P[i2, 0],
        w * P[i0, 1] + u * P[i1, 1] + v * P[i2, 1],
        w * P[i0, 2] + u * P[i1, 2] + v * P[i2, 2],
    )
    ng = (ks.face_normals[f, 0], ks.face_normals[f, 1], ks.face_normals[f, 2])
    if ks.face_flat[f]:  # what the interpolation below gives (to 1e-9), without its square root and division
        return f, p, ng, ng
    ns = (
        w * N[i0, 0] + u * N[i1, 0] + v * N[i2, 0],
        w * N[i0, 1] + u * N[i1, 1] + v * N[i2, 1],
        w * N[i0, 2] + u * N[i1, 2] + v * N[i2, 2],
    )
    ln = ns[0] * ns[0] + ns[1] * ns[1] + ns[2] * ns[2]
    if not ln > 1e-20:
        ns = ng
    else:
        inv = 1.0 / math.sqrt(ln)
        if ns[0] * ng[0] + ns[1] * ng[1] + ns[2] * ng[2] < 0.0:
            inv = -inv
        ns = (ns[0] * inv, ns[1] * inv, ns[2] * inv)
    return f, p, ng, ns


@nb.njit(**JIT, inline="always")
def material_record(ks, m, f, u, v, scratch):
    """The record of material m at barycentrics (u, v) of face f, a row of the per-thread ``scratch``.

    scratch : (M + 1, RECORD_SIZE) float64, rows 0 .. M - 1 the thread's copy of ks.records (a view
        into it touches only the thread's own reference count), row M for a textured material: its
        record with its textures applied (:func:`shadelab.scene.texturing.textured_record`, bilinear,
        the rasterizer's lookup).
    """
    if not is_textured(ks.texture_info, m):
        return scratch[m]
    rec = scratch[scratch.shape[0] - 1]
    w = 1.0 - u - v
    i0, i1, i2 = ks.faces[f, 0], ks.faces[f, 1], ks.faces[f, 2]
    tu = w * ks.uvs[i0, 0] + u * ks.uvs[i1, 0] + v * ks.uvs[i2, 0]
    tv = w * ks.uvs[i0, 1] + u * ks.uvs[i1, 1] + v * ks.uvs[i2, 1]
    textured_record(rec, scratch, m, tu, tv, ks.texture_info, ks.texels)
    return rec


@nb.njit(**JIT, inline="always")
def blocked(ks, stack, o, d, t_max):
    """The tracer's shadow query for :func:`~shadelab.scene.illumination.local_illumination`: True when
    something lies on o + t d for 0 < t < t_max (inf: a directional light)."""
    return occluded(ks.aggregate, stack, -1, o, d, t_max, False)


@nb.njit(**JIT, inline="always")
def point_lights(ks, stack, rec, p, ng, frame, wo_local, ambient):
    """ka La plus the radiance reflected toward wo from the point, spot and directional lights, with
    shadow rays: :func:`shadelab.scene.illumination.local_illumination` (ambient : La (3,), zeros
    for none). ng : the geometric normal on the viewer's side; frame : (t, b, n) the shading frame (see
    :func:`shading_frame`); wo_local : wo in that frame.
    """
    return local_illumination(rec, ks.blob, ks.lights, ambient, p, ng, frame, wo_local, blocked, ks, stack)


@nb.njit(**JIT, inline="always")
def pick_emitter(ks, u):
    """Index into emit_faces of the emissive triangle whose CDF interval contains u."""
    lo = 0
    hi = ks.emit_cdf.shape[0] - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if ks.emit_cdf[mid] > u:
            hi = mid
        else:
            lo = mid + 1
    return lo


@nb.njit(**JIT, inline="always")
def area_light_sample(ks, stack, face, rec, p, ng, frame, wo_local, u):
    """One light sample on the emissive triangles (next-event estimation) seen from point p of face
    ``face``, from the uniform numbers u = (u0, u1, u2): u0 picks the triangle, (u1, u2) the point on
    it. frame : (t, b, n) the shading frame.

    Returns (contribution rgb = f Le cos_i / pdf_light, pdf_light, pdf_brdf), both pdfs per unit solid
    angle at p; contribution is 0 when the sample is occluded, behind the emitter or below the surface.
    """
    u0, u1, u2 = u
    t, b, ns = frame
    k = pick_emitter(ks, u0)
    f = ks.emit_faces[k]
    m = ks.face_material[f]
    su = math.sqrt(u1)
    b0 = 1.0 - su
    b1 = u2 * su
    b2 = 1.0 - b0 - b1
    P = ks.positions
    i0, i1, i2 = ks.faces[f, 0], ks.faces[f, 1], ks.faces[f, 2]
    q = (
        b0 * P[i0, 0] + b1 * P[i1, 0] + b2 * P[i2, 0],
        b0 * P[i0, 1] + b1 * P[i1, 1] + b2 * P[i2, 1],
        b0 * P[i0, 2] + b1 * P[i1, 2] + b2 * P[i2, 2],
    )
    dx, dy, dz = q[0] - p[0], q[1] - p[1], q[2] - p[2]
    d2 = dx * dx + dy * dy + dz * dz
    if not d2 > 0.0:
        return (0.0, 0.0, 0.0), 0.0, 0.0
    dist = math.sqrt(d2)
    wi = (dx / dist, dy / dist, dz / dist)
    nl = (ks.face_normals[f, 0], ks.face_normals[f, 1], ks.face_normals[f, 2])
    cos_l = -(nl[0] * wi[0] + nl[1] * wi[1] + nl[2] * wi[2])
    if ks.two_sided[m]:
        cos_l = abs(cos_l)
    if cos_l <= GRAZING_COS:
        return (0.0, 0.0, 0.0), 0.0, 0.0
    pdf_light = ks.face_light_pdf[f] * d2 / cos_l
    wi_local = to_local(t, b, ns, wi)
    fr = brdf_eval(rec, ks.blob, wi_local, wo_local)
    if fr[0] == 0.0 and fr[1] == 0.0 and fr[2] == 0.0:
        return (0.0, 0.0, 0.0), pdf_light, 0.0
    # the shadow ray from the unnormalised d (the offsets need only its side): it need not wait for
    # the square root and division that give wi
    o = offset_origin(p, ng, (dx, dy, dz))
    qo = offset_origin(q, nl, (-dx, -dy, -dz))
    seg = (qo[0] - o[0], qo[1] - o[1], qo[2] - o[2])
    if occluded(ks.aggregate, stack, face, o, seg, 1.0, True):
        return (0.0, 0.0, 0.0), pdf_light, 0.0
    pdf_brdf = brdf_pdf(rec, ks.blob, wo_local, wi_local)
    s = abs(wi_local[2]) / pdf_light
    e = ks.emission
    return (fr[0] * e[m, 0] * s, fr[1] * e[m, 1] * s, fr[2] * e[m, 2] * s), pdf_light, pdf_brdf


@nb.njit(**JIT, inline="always")
def power_heuristic(pa, pb):
    """MIS weight of strategy a (pdfs pa, pb of the two strategies for the same sample)."""
    a2 = pa * pa
    s = a2 + pb * pb
    return a2 / s if s > 0.0 else 0.0


@nb.njit(**JIT, inline="always")
def shading_frame(ns):
    """(t, b, n) orthonormal shading frame around unit normal ns."""
    t, b = orthonormal_basis(ns[0], ns[1], ns[2])
    return t, b, ns
