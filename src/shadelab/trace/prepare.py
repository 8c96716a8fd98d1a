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


class KernelScene(NamedTuple):
    """A scene as the njit kernels read it (F triangles, V vertices, M materials, K emissive triangles,
    L lights), every array C-contiguous with a fixed dtype (one compiled specialisation serves every scene).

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
    bvh_nodes, bvh_links, tri_verts, tri_face : the BVH's traversal arrays (see :class:`~.bvh.BVH`)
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
    bvh_nodes: np.ndarray
    bvh_links: np.ndarray
    tri_verts: np.ndarray
    tri_face: np.ndarray


@dataclass(frozen=True)
class TraceScene:
    """A prepared scene: the kernels' arrays and the BVH they hold the traversal arrays of (kept for its
    stack size and statistics)."""

    kernel: KernelScene
    bvh: BVH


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

    bvh = build_bvh(positions, faces)
    c = np.ascontiguousarray
    f64, i64, i32 = np.float64, np.int64, np.int32
    kernel = KernelScene(
        positions=c(positions, f64),
        normals=c(g.normals, f64),
        uvs=c(g.uvs, f64),
        faces=c(faces, i64),
        face_material=c(face_material, i32),
        face_normals=c(g.face_normals, f64),
        records=c(g.records, f64),
        blob=c(g.blob, f64),
        emission=c(emission, f64),
        two_sided=c(g.two_sided, np.bool_),
        texels=c(g.texels, np.float32),
        texture_info=c(g.texture_table, i64),
        emit_faces=c(emit_faces, i32),
        emit_cdf=c(emit_cdf, f64),
        face_light_pdf=c(face_light_pdf, f64),
        lights=c(pack_lights(scene.lights), f64),
        ambient=c(ambient_radiance(scene.lights), f64),
        background=np.broadcast_to(np.asarray(scene.background, dtype=f64), 3).copy(),
        bvh_nodes=bvh.nodes,
        bvh_links=bvh.links,
        tri_verts=c(bvh.tri_verts, f64),
        tri_face=c(bvh.tri_face, i32),
    )
    return TraceScene(kernel, bvh)
