"""All meshes of a scene merged into flat arrays, the form both renderers consume.

Index conventions: ``faces`` index the merged vertex arrays; ``face_material`` indexes
``Scene.materials`` and the per-material arrays (``records``, ``emission``, ``two_sided``,
``texture_table``). Texel (row, col) of material m's base-colour texture, row 0 = top of the image
(v = 1), is ``texels[texture_table[m, 0] + row * texture_table[m, 1] + col]``; columns 3..5 and 6..8
do the same for its metallic-roughness and normal textures (:mod:`shadelab.scene.texturing`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .normals import face_geometry
from .types import Scene


@dataclass(frozen=True)
class MergedGeometry:
    """A scene's triangles and materials as contiguous arrays (world space, metres, linear RGB).

    positions : (V, 3) float64 vertex positions
    normals : (V, 3) float64 unit shading normals
    uvs : (V, 2) float64 texture coordinates (0 where the mesh has none); has_uv : (V,) bool
    faces : (F, 3) int64 vertex indices, counter-clockwise seen from the front
    face_material : (F,) int32 material index
    face_normals : (F, 3) float64 unit geometric normals (front side, from the winding)
    face_area : (F,) float64 triangle areas, m^2
    face_mesh : (F,) int32 index into Scene.meshes of each face's mesh
    records : (M, RECORD_SIZE) float64 packed BRDF records; blob : (B,) float64 (B >= 1)
        (from :func:`shadelab.brdf.record.pack_materials`)
    emission : (M, 3) float64 emitted radiance W/(sr m^2), front side (both sides if two_sided)
    two_sided : (M,) bool
    texels : (T, 3) float32 linear RGB of every material texture, concatenated row-major (T >= 1)
    texture_table : (M, 9) int64 (offset into texels, width, height) of the base-colour, the
        metallic-roughness and the normal texture; (-1, -1, -1) without that texture
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    has_uv: np.ndarray
    faces: np.ndarray
    face_material: np.ndarray
    face_normals: np.ndarray | None
    face_area: np.ndarray | None
    face_mesh: np.ndarray
    records: np.ndarray
    blob: np.ndarray
    emission: np.ndarray
    two_sided: np.ndarray
    texels: np.ndarray
    texture_table: np.ndarray

    @property
    def emissive_faces(self) -> np.ndarray:
        """(E,) int64 indices of faces whose material emits (any channel > 0)."""
        return np.nonzero(np.any(self.emission[self.face_material] > 0, axis=1))[0]


def pack_textures(materials) -> tuple[np.ndarray, np.ndarray]:
    """Texture atlas: texels (T, 3) float32 and table (M, TEXTURE_INFO_SIZE) int64 (offset, width,
    height) or -1 per texture kind (see :mod:`shadelab.scene.texturing`)."""
    from .texturing import BASE_COLOR, METALLIC_ROUGHNESS, NORMAL, TEXTURE_INFO_SIZE

    table = np.full((len(materials), TEXTURE_INFO_SIZE), -1, dtype=np.int64)
    parts, offset = [], 0
    for i, material in enumerate(materials):
        for column, texture in (
            (BASE_COLOR, material.texture),
            (METALLIC_ROUGHNESS, getattr(material, "metallic_roughness_texture", None)),
            (NORMAL, getattr(material, "normal_texture", None)),
        ):
            if texture is None:
                continue
            tex = np.asarray(texture, dtype=np.float32)
            if column == NORMAL:  # stored 0..1, packed as the tangent-space vector
                scale = getattr(material, "normal_scale", 1.0)
                tex = (2.0 * tex - 1.0) * np.array([scale, scale, 1.0], dtype=np.float32)
            h, w = tex.shape[:2]
            table[i, column : column + 3] = (offset, w, h)
            parts.append(tex.reshape(-1, 3))
            offset += h * w
    texels = np.concatenate(parts) if parts else np.zeros((1, 3), dtype=np.float32)
    return np.ascontiguousarray(texels, dtype=np.float32), table


@dataclass(frozen=True)
class MergedMeshes:
    """The geometric half of :class:`MergedGeometry` (what depends on the meshes' geometry alone, not
    on their materials): positions, normals (V, 3), uvs (V, 2), has_uv (V,), faces (F, 3),
    face_normals (F, 3), face_area (F,), face_mesh (F,), as there (face_normals and face_area None
    when :func:`merge_mesh_geometry` was asked to leave them out)."""

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    has_uv: np.ndarray
    faces: np.ndarray
    face_normals: np.ndarray | None
    face_area: np.ndarray | None
    face_mesh: np.ndarray


def _cat(parts, shape, dtype):
    return np.ascontiguousarray(np.concatenate(parts) if parts else np.zeros(shape), dtype=dtype)


def merge_mesh_geometry(meshes, with_face_geometry: bool = True) -> MergedMeshes:
    """Concatenate the geometry of ``meshes`` (a sequence of :class:`~.types.Mesh`); without
    ``with_face_geometry``, the faces' normals and areas are left out (None)."""
    positions, normals, uvs, has_uv, faces, face_mesh = [], [], [], [], [], []
    offset = 0
    any_uv = any(mesh.uvs is not None for mesh in meshes)
    for k, mesh in enumerate(meshes):
        n = len(mesh.positions)
        positions.append(np.asarray(mesh.positions, dtype=np.float64))
        normals.append(np.asarray(mesh.normals, dtype=np.float64))
        if any_uv:
            uvs.append(np.zeros((n, 2)) if mesh.uvs is None else np.asarray(mesh.uvs, dtype=np.float64))
        has_uv.append(np.full(n, mesh.uvs is not None))
        faces.append(np.asarray(mesh.faces, dtype=np.int64) + offset)
        face_mesh.append(np.full(len(mesh.faces), k, dtype=np.int32))
        offset += n
    positions_all = _cat(positions, (0, 3), np.float64)
    faces_all = _cat(faces, (0, 3), np.int64)
    face_normals, face_area = face_geometry(positions_all, faces_all) if with_face_geometry else (None, None)
    return MergedMeshes(
        positions=positions_all,
        normals=_cat(normals, (0, 3), np.float64),
        uvs=_cat(uvs, (0, 2), np.float64) if any_uv else np.zeros((offset, 2)),  # zero pages, unwritten
        has_uv=_cat(has_uv, (0,), bool),
        faces=faces_all,
        face_normals=None if face_normals is None else np.ascontiguousarray(face_normals),
        face_area=None if face_area is None else np.ascontiguousarray(face_area),
        face_mesh=_cat(face_mesh, (0,), np.int32),
    )


def merge_face_materials(meshes) -> np.ndarray:
    """(F,) int32: the material index of every face of ``meshes``, concatenated."""
    return _cat([np.asarray(m.face_material, dtype=np.int32) for m in meshes], (0,), np.int32)


@dataclass(frozen=True)
class PackedMaterials:
    """The material half of :class:`MergedGeometry`: records, blob, emission, two_sided, texels,
    texture_table, as there."""

    records: np.ndarray
    blob: np.ndarray
    emission: np.ndarray
    two_sided: np.ndarray
    texels: np.ndarray
    texture_table: np.ndarray


def pack_scene_materials(materials) -> PackedMaterials:
    """Pack ``materials`` (a sequence of :class:`~.types.Material`) for the kernels."""
    from ..brdf.record import pack_materials

    records, blob = pack_materials([m.brdf for m in materials])
    texels, table = pack_textures(materials)
    return PackedMaterials(
        records=np.ascontiguousarray(records),
        blob=np.ascontiguousarray(blob),
        emission=np.array([np.asarray(m.emission, float) for m in materials]).reshape(-1, 3),
        two_sided=np.array([bool(m.two_sided) for m in materials], dtype=bool),
        texels=texels,
        texture_table=table,
    )


def merge_meshes(scene: Scene) -> MergedGeometry:
    """Concatenate ``scene.meshes`` and pack ``scene.materials`` (see :class:`MergedGeometry`)."""
    g = merge_mesh_geometry(scene.meshes)
    m = pack_scene_materials(scene.materials)
    return MergedGeometry(
        positions=g.positions,
        normals=g.normals,
        uvs=g.uvs,
        has_uv=g.has_uv,
        faces=g.faces,
        face_material=merge_face_materials(scene.meshes),
        face_normals=g.face_normals,
        face_area=g.face_area,
        face_mesh=g.face_mesh,
        records=m.records,
        blob=m.blob,
        emission=m.emission,
        two_sided=m.two_sided,
        texels=m.texels,
        texture_table=m.texture_table,
    )
