"""From a :class:`~shadelab.scene.types.Scene` to the flat arrays the trace kernels read.

The meshes are merged into one triangle list by :func:`shadelab.scene.geometry.merge_meshes`, a BVH
is built over it, and the emissive triangles become a discrete
distribution for light sampling: triangle k is picked with probability proportional to
area_k x luminance(Le_k), and a point uniformly on it, so the area density of a light sample on
face f is ``face_light_pdf[f] = luminance(Le_f) / sum_k area_k luminance(Le_k)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..scene.geometry import merge_meshes
from ..scene.lights import ambient_radiance, pack_lights
from ..scene.types import Scene
from .bvh import BVH, build_bvh

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])  # Rec. 709 / sRGB primaries


@dataclass(frozen=True)
class TraceScene:
    """A scene as arrays (F triangles, V vertices, M materials, K emissive triangles, L lights).

    positions : (V, 3) float64 world, metres; normals : (V, 3) float64 unit shading normals
    uvs : (V, 2) float64 texture coordinates (zeros when the meshes have none)
    faces : (F, 3) int64, counter-clockwise seen from the front; face_material : (F,) int32
    face_normals : (F, 3) float64 unit geometric normals (front side, from the winding)
    records : (M, RECORD_SIZE) float64, blob : (B,) float64 (see shadelab.brdf.record)
    emission : (M, 3) float64 radiance W/(sr m^2); two_sided : (M,) bool
    texels : (T, 3) float32 all base-colour textures, concatenated row-major, linear RGB
    texture_info : (M, 3) int64 (offset into texels, width, height); offset -1 = untextured
    emit_faces : (K,) int32 emissive faces; emit_cdf : (K,) float64 cumulative pick probability
    face_light_pdf : (F,) float64 area density (1/m^2) of a light sample landing on the face
    lights : (L, LIGHT_RECORD_SIZE) float64 point / spot / directional lights
    ambient : (3,) ambient surround radiance La; background : (3,) radiance of escaping camera rays
    bvh : the hierarchy over the faces
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    faces: np.ndarray
    face_material: np.ndarray
    face_normals: np.ndarray
    records: np.ndarray
    blob: np.ndarray
    emission: np.ndarray
    two_sided: np.ndarray
    texels: np.ndarray
    texture_info: np.ndarray
    emit_faces: np.ndarray
    emit_cdf: np.ndarray
    face_light_pdf: np.ndarray
    lights: np.ndarray
    ambient: np.ndarray
    background: np.ndarray
    bvh: BVH


class KernelScene(NamedTuple):
    """The arrays of a :class:`TraceScene` and its BVH, as one argument for the njit kernels."""

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    faces: np.ndarray
    face_material: np.ndarray
    face_normals: np.ndarray
    records: np.ndarray
    blob: np.ndarray
    emission: np.ndarray
    two_sided: np.ndarray
    texels: np.ndarray
    texture_info: np.ndarray
    emit_faces: np.ndarray
    emit_cdf: np.ndarray
    face_light_pdf: np.ndarray
    lights: np.ndarray
    ambient: np.ndarray
    background: np.ndarray
    bvh_nodes: np.ndarray
    bvh_links: np.ndarray
    tri_verts: np.ndarray
    tri_face: np.ndarray


def kernel_scene(ts: TraceScene) -> KernelScene:
    """Bundle ``ts`` for the kernels, every array C-contiguous with a fixed dtype (one compiled
    specialisation serves every scene)."""
    b = ts.bvh
    c = np.ascontiguousarray
    f64, i64, i32 = np.float64, np.int64, np.int32
    return KernelScene(
        c(ts.positions, f64),
        c(ts.normals, f64),
        c(ts.uvs, f64),
        c(ts.faces, i64),
        c(ts.face_material, i32),
        c(ts.face_normals, f64),
        c(ts.records, f64),
        c(ts.blob, f64),
        c(ts.emission, f64),
        c(ts.two_sided, np.bool_),
        c(ts.texels, np.float32),
        c(ts.texture_info, i64),
        c(ts.emit_faces, i32),
        c(ts.emit_cdf, f64),
        c(ts.face_light_pdf, f64),
        c(ts.lights, f64),
        c(ts.ambient, f64),
        c(ts.background, f64),
        b.nodes,
        b.links,
        c(b.tri_verts, f64),
        c(b.tri_face, i32),
    )


def prepare_scene(scene: Scene) -> TraceScene:
    """Merge, pack and index ``scene`` for the kernels (builds the BVH: O(F log F))."""
    g = merge_meshes(scene)
    positions, faces, face_material = g.positions, g.faces, g.face_material
    emission = np.asarray(g.emission, dtype=np.float64).reshape(-1, 3)
    area = g.face_area
    face_power = area * (emission @ LUMINANCE)[face_material] if len(emission) else np.zeros(len(faces))
    emit_faces = np.flatnonzero(face_power > 0.0).astype(np.int32)
    total = float(face_power[emit_faces].sum())
    if total > 0.0:
        emit_cdf = np.cumsum(face_power[emit_faces]) / total
        emit_cdf[-1] = 1.0
        face_light_pdf = np.where(face_power > 0.0, (emission @ LUMINANCE)[face_material] / total, 0.0)
    else:
        emit_cdf = np.zeros(0)
        face_light_pdf = np.zeros(len(faces))

    return TraceScene(
        positions=positions,
        normals=g.normals,
        uvs=g.uvs,
        faces=faces,
        face_material=face_material,
        face_normals=g.face_normals,
        records=g.records,
        blob=g.blob,
        emission=np.ascontiguousarray(emission),
        two_sided=g.two_sided,
        texels=g.texels,
        texture_info=g.texture_table,
        emit_faces=emit_faces,
        emit_cdf=np.ascontiguousarray(emit_cdf),
        face_light_pdf=np.ascontiguousarray(face_light_pdf),
        lights=np.ascontiguousarray(pack_lights(scene.lights)),
        ambient=np.asarray(ambient_radiance(scene.lights), dtype=np.float64),
        background=np.broadcast_to(np.asarray(scene.background, dtype=np.float64), 3).copy(),
        bvh=build_bvh(positions, faces),
    )
