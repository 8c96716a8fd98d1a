"""The two integrators as njit functions of one camera path: Whitted ray tracing and path tracing.

Both return the radiance (W/(sr m^2), linear RGB) carried back along one camera ray, plus the
first-hit albedo and shading normal (auxiliary buffers for denoisers; zeros unless ``aux``). Random
numbers come from :mod:`shadelab.trace.sampler` (``key``, a SampleKey): the camera jitters the pixel
with two, then each path vertex ``depth`` takes six from
:func:`~shadelab.trace.sampler.vertex_samples` (emitter pick, point on the emitter, BRDF sample,
Russian roulette), stratified over the pixel's samples at the first vertices.

Depth is counted as Mitsuba counts it: ``max_depth`` = 1 shows only emitters seen directly,
2 adds direct light, and so on; ``max_depth <= 0`` means no limit (Russian roulette ends paths).
Rays that escape the scene return ``background`` when the path so far was the camera ray or delta
bounces only, and the ambient surround radiance La after a non-delta bounce.
"""

from __future__ import annotations

import numba as nb

from ..brdf import record as R
from ..brdf.frame import to_local, to_world
from ..brdf.jit import JIT
from ..brdf.kernels import brdf_albedo, brdf_sample, transmits
from ..scene.texturing import NORMAL, mapped_normal
from .aggregate import closest_hit
from .sampler import vertex_samples
from .surface import (
    area_light_sample,
    hit_point,
    material_record,
    offset_origin,
    point_lights,
    power_heuristic,
    shading_frame,
)

STRATEGY_MIS = 0  # next-event estimation and BRDF sampling combined with the power heuristic
STRATEGY_LIGHT = 1  # emitters reached only by next-event estimation (and after delta bounces)
STRATEGY_BRDF = 2  # emitters reached only by BRDF-sampled rays
STRATEGIES = {"mis": STRATEGY_MIS, "light": STRATEGY_LIGHT, "brdf": STRATEGY_BRDF}

WHITTED = 0
PATH = 1

MAX_BOUNCES = 1 << 16  # safety net for max_depth <= 0 in a scene where Russian roulette never ends a path


@nb.njit(**JIT, inline="always")
def interaction(ks, face, u, v, d, scratch):
    """Resolve a hit on ``face`` at barycentrics (u, v) for a ray of unit direction d.

    Returns (f, m, rec, p, ng, ns, wo, reflects, emits): face, material, its (textured) record, the
    point, geometric and shading normals turned to the side they are used on (two-sided materials
    toward the viewer; glass keeps its outward normals), wo = -d, and whether the face reflects and
    emits toward the viewer (a one-sided back face does neither).
    """
    f, p, ng, ns = hit_point(ks, face, u, v)
    m = ks.face_material[f]
    rec = material_record(ks, m, f, u, v, scratch)
    if ks.texture_info[m, NORMAL] >= 0:
        w = 1.0 - u - v
        i0, i1, i2 = ks.faces[f, 0], ks.faces[f, 1], ks.faces[f, 2]
        tu = w * ks.uvs[i0, 0] + u * ks.uvs[i1, 0] + v * ks.uvs[i2, 0]
        tv = w * ks.uvs[i0, 1] + u * ks.uvs[i1, 1] + v * ks.uvs[i2, 1]
        ns = mapped_normal(ns, ks.texture_info, ks.texels, m, f, ks.faces, ks.positions, ks.uvs, tu, tv)
    wo = (-d[0], -d[1], -d[2])
    front = ng[0] * wo[0] + ng[1] * wo[1] + ng[2] * wo[2] > 0.0
    emits = front or ks.two_sided[m]
    reflects = emits or transmits(int(rec[R.MODEL]))
    if not front and ks.two_sided[m]:
        ng = (-ng[0], -ng[1], -ng[2])
        ns = (-ns[0], -ns[1], -ns[2])
    return f, m, rec, p, ng, ns, wo, reflects, emits


@nb.njit(**JIT, inline="always")
def next_segment(ks, rec, p, ng, frame, wo_local, u1, u2):
    """Sample the BRDF at a path vertex with the uniform numbers u1, u2 for the next ray.

    Returns (weight = f cos / pdf rgb, pdf, is_delta, origin, direction): the ray starts off the surface
    on the side it leaves by; pdf is 0 when the BRDF gave no direction.
    """
    wi_local, weight, pdf, is_delta = brdf_sample(rec, ks.blob, wo_local, u1, u2)
    tf, bf, nf = frame
    wi = to_world(tf, bf, nf, wi_local)
    return weight, pdf, is_delta, offset_origin(p, ng, wi), wi


@nb.njit(**JIT, inline="always")
def path_radiance(ks, stack, scratch, key, o, d, hit, max_depth, rr_depth, strategy, aux):
    """Unidirectional path tracing with next-event estimation and MIS (see module docstring).

    Returns (L rgb, albedo rgb, normal xyz) for the camera ray o + t d (d unit, world space), whose
    nearest hit (face, t, u, v) the caller traced (``hit``, see :func:`shadelab.trace.frustum.camera_hit`);
    albedo (the first hit's directional albedo E(mu_o), :func:`~shadelab.brdf.kernels.brdf_albedo`) and
    normal are zeros unless ``aux``.
    """
    lr, lg, lb = 0.0, 0.0, 0.0
    tr, tg, tb = 1.0, 1.0, 1.0
    al = (0.0, 0.0, 0.0)
    nrm = (0.0, 0.0, 0.0)
    depth_limit = max_depth if max_depth > 0 else MAX_BOUNCES
    has_emitters = ks.emit_faces.shape[0] > 0
    prev_pdf = 1.0
    prev_delta = True
    delta_chain = True
    depth = 0
    hit_face, t, u, v = hit
    while True:
        if hit_face < 0:
            env = ks.background if delta_chain else ks.ambient
            lr += tr * env[0]
            lg += tg * env[1]
            lb += tb * env[2]
            break
        f, m, rec, p, ng, ns, wo, reflects, emits = interaction(ks, hit_face, u, v, d, scratch)
        frame = shading_frame(ns)
        tf, bf, nf = frame
        wo_local = to_local(tf, bf, nf, wo)
        if depth == 0 and aux:
            nrm = ns
            if reflects:
                al = brdf_albedo(rec, ks.blob, abs(wo_local[2]))
        if not reflects:
            break
        e = (ks.emission[m, 0], ks.emission[m, 1], ks.emission[m, 2])
        if emits and (e[0] > 0.0 or e[1] > 0.0 or e[2] > 0.0):
            w = 1.0
            if not prev_delta:
                if strategy == STRATEGY_LIGHT:
                    w = 0.0
                elif strategy == STRATEGY_MIS:
                    cos_l = abs(ng[0] * wo[0] + ng[1] * wo[1] + ng[2] * wo[2])
                    pdf_light = ks.face_light_pdf[f] * t * t / max(cos_l, 1e-300)
                    w = power_heuristic(prev_pdf, pdf_light)
            lr += tr * e[0] * w
            lg += tg * e[1] * w
            lb += tb * e[2] * w
        if depth + 1 >= depth_limit:
            break
        us = vertex_samples(key, depth)
        # the next segment first: it does not depend on the light samples, and its arithmetic then
        # overlaps theirs (the light sample's square root and division wait on each other)
        weight, pdf, is_delta, o, d = next_segment(ks, rec, p, ng, frame, wo_local, us[3], us[4])
        if rec[R.IS_DELTA] == 0.0:
            if ks.lights.shape[0] > 0:
                dr, dg, db = point_lights(ks, stack, rec, p, ng, frame, wo_local, (0.0, 0.0, 0.0))
                lr += tr * dr
                lg += tg * dg
                lb += tb * db
            if has_emitters and strategy != STRATEGY_BRDF:
                light_u = (us[0], us[1], us[2])
                c, pdf_light, pdf_brdf = area_light_sample(ks, stack, f, rec, p, ng, frame, wo_local, light_u)
                w = power_heuristic(pdf_light, pdf_brdf) if strategy == STRATEGY_MIS else 1.0
                lr += tr * c[0] * w
                lg += tg * c[1] * w
                lb += tb * c[2] * w
        if not pdf > 0.0:
            break
        tr *= weight[0]
        tg *= weight[1]
        tb *= weight[2]
        if tr == 0.0 and tg == 0.0 and tb == 0.0:
            break
        prev_pdf = pdf
        prev_delta = is_delta
        delta_chain = delta_chain and is_delta
        depth += 1
        if depth >= rr_depth:
            q = min(max(tr, max(tg, tb)), 0.95)
            if us[5] >= q:
                break
            tr /= q
            tg /= q
            tb /= q
        hit_face, t, u, v = closest_hit(ks.aggregate, stack, f, o, d)
    return (lr, lg, lb), al, nrm


@nb.njit(**JIT, inline="always")
def whitted_radiance(ks, stack, scratch, key, o, d, hit, max_depth, aux):
    """Whitted ray tracing: follow delta bounces (mirror, glass: one Fresnel-weighted branch per
    sample), and at the first non-delta surface add its direct light from point, spot and directional
    lights and one emitter sample (shadow rays), plus ka La. ``hit`` : the camera ray's nearest hit,
    as in :func:`path_radiance`. Returns (L, albedo, normal); albedo and normal are zeros unless ``aux``."""
    lr, lg, lb = 0.0, 0.0, 0.0
    tr, tg, tb = 1.0, 1.0, 1.0
    al = (0.0, 0.0, 0.0)
    nrm = (0.0, 0.0, 0.0)
    depth_limit = max_depth if max_depth > 0 else MAX_BOUNCES
    has_emitters = ks.emit_faces.shape[0] > 0
    depth = 0
    hit_face, t, u, v = hit
    while True:
        if hit_face < 0:
            lr += tr * ks.background[0]
            lg += tg * ks.background[1]
            lb += tb * ks.background[2]
            break
        f, m, rec, p, ng, ns, wo, reflects, emits = interaction(ks, hit_face, u, v, d, scratch)
        frame = shading_frame(ns)
        tf, bf, nf = frame
        wo_local = to_local(tf, bf, nf, wo)
        if depth == 0 and aux:
            nrm = ns
            if reflects:
                al = brdf_albedo(rec, ks.blob, abs(wo_local[2]))
        if not reflects:
            break
        e = (ks.emission[m, 0], ks.emission[m, 1], ks.emission[m, 2])
        if emits:
            lr += tr * e[0]
            lg += tg * e[1]
            lb += tb * e[2]
        if depth + 1 >= depth_limit:
            break
        us = vertex_samples(key, depth)
        if rec[R.IS_DELTA] == 0.0:
            dr, dg, db = point_lights(ks, stack, rec, p, ng, frame, wo_local, ks.ambient)
            if has_emitters:
                light_u = (us[0], us[1], us[2])
                c, pdf_light, pdf_brdf = area_light_sample(ks, stack, f, rec, p, ng, frame, wo_local, light_u)
                dr += c[0]
                dg += c[1]
                db += c[2]
            lr += tr * dr
            lg += tg * dg
            lb += tb * db
            break
        weight, pdf, is_delta, o, d = next_segment(ks, rec, p, ng, frame, wo_local, us[3], us[4])
        if not pdf > 0.0:
            break
        tr *= weight[0]
        tg *= weight[1]
        tb *= weight[2]
        if tr == 0.0 and tg == 0.0 and tb == 0.0:
            break
        depth += 1
        hit_face, t, u, v = closest_hit(ks.aggregate, stack, f, o, d)
    return (lr, lg, lb), al, nrm
