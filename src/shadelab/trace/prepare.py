"""From a :class:`~shadelab.scene.types.Scene` to the flat arrays the trace kernels read.

The meshes are merged into one triangle list by :func:`shadelab.scene.geometry.merge_mesh_geometry`, a BVH
is built over it (with the rows for light samples' shadow rays, :mod:`shadelab.trace.occluders`),
and the emissive triangles become a discrete
distribution for light sampling: triangle k is picked with probability proportional to
area_k x luminance(Le_k), and a point uniformly on it, so the area density of a light sample on
face f is ``face_light_pdf[f] = luminance(Le_f) / sum_k area_k luminance(Le_k)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from .. import preparation_store
from ..brdf.jit import JIT
from ..scene.geometry import merge_face_materials, merge_mesh_geometry, pack_scene_materials
from ..scene.lights import ambient_radiance, pack_lights
from ..scene.normals import face_geometry
from ..scene.types import Scene
from . import preparation_cache
from .aggregate import Aggregate
from .bvh import BVH, build_binary_tree, packed_bvh
from .occluders import (
    ConvexKernel,
    ConvexMesh,
    ConvexRows,
    ShadowRows,
    convex_closest_rows,
    convex_meshes,
    convex_parts,
    emitter_occluders,
    no_convex_parts,
    scene_hull_faces,
    shadow_rows,
    unpruned_rows,
)

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])  # Rec. 709 / sRGB primaries


class KernelScene(NamedTuple):
    """A scene as the njit kernels read it (F triangles, V vertices, M materials, K emissive triangles,
    L lights), every array C-contiguous with a fixed dtype (one compiled specialisation serves every scene).

    positions : (V, 3) float64 world, metres; normals : (V, 3) float64 unit shading normals
    uvs : (V, 2) float64 texture coordinates (zeros when the meshes have none)
    faces : (F, 3) int32, counter-clockwise seen from the front; face_material : (F,) int32
    face_normals : (F, 3) float64 unit geometric normals (front side, from the winding)
    face_flat : (F,) bool, the face's three vertex normals are its geometric normal (either side, to
        1e-9): its shading normal is the geometric one, with no interpolation
    records : (M, RECORD_SIZE) float64, blob : (B,) float64 (see shadelab.brdf.record)
    emission : (M, 3) float64 radiance W/(sr m^2); two_sided : (M,) bool
    texels : (T, 3) float32 all base-colour textures, concatenated row-major, linear RGB
    texture_info : (M, 9) int64 (offset into texels, width, height) of the base-colour, metallic-roughness
        and normal textures; offset -1 = none (see :mod:`shadelab.scene.texturing`)
    emit_faces : (K,) int32 emissive faces; emit_cdf : (K,) float64 cumulative pick probability
    face_light_pdf : (F,) float64 area density (1/m^2) of a light sample landing on the face
    lights : (L, LIGHT_RECORD_SIZE) float64 point / spot / directional lights
    ambient : (3,) ambient surround radiance La; background : (3,) radiance of escaping camera rays
    aggregate : the ray queries' trees and culling structures (:class:`~.aggregate.Aggregate`)
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    faces: np.ndarray
    face_material: np.ndarray
    face_normals: np.ndarray
    face_flat: np.ndarray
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
    aggregate: Aggregate


def parallel_parts(ks: KernelScene) -> tuple[tuple, tuple, object]:
    """``ks`` as a parallel kernel takes it: its fields but the aggregate, the aggregate's fields but
    the convex parts, and the convex parts. Numba's parallel loops hand their body the fields of a
    tuple argument, one level deep, so a kernel with a ``prange`` loop takes these three and its loop
    body rebuilds the scene (:func:`rejoined`)."""
    return tuple(ks)[:-1], tuple(ks.aggregate)[:-1], ks.aggregate.convex


@nb.njit(**JIT, inline="always")
def rejoined(scene_fields, aggregate_fields, convex):
    """The KernelScene of :func:`parallel_parts`' three parts."""
    return KernelScene(*scene_fields, Aggregate(*aggregate_fields, convex))


@dataclass(frozen=True)
class TraceScene:
    """A prepared scene: the kernels' arrays, the BVH they hold the traversal arrays of (kept for its
    statistics) and the entries a traversal stack needs for both trees (:attr:`BVH.stack_size`; the
    shadow rays' tree may be one of its own)."""

    kernel: KernelScene
    bvh: BVH
    stack_size: int


FLAT_TOLERANCE = 1e-9


def flat_faces(corner_normals: np.ndarray, face_normals: np.ndarray) -> np.ndarray:
    """(F,) bool: faces whose corner normals (F, 3, 3) all equal their unit face normal (F, 3), or all
    its opposite, to FLAT_TOLERANCE per component: interpolated and normalised, those give the face
    normal again (turned to its side), so hits on them skip the interpolation."""
    n = face_normals[:, None, :]
    same = np.abs(corner_normals - n).max(axis=(1, 2)) <= FLAT_TOLERANCE
    opposite = np.abs(corner_normals + n).max(axis=(1, 2)) <= FLAT_TOLERANCE
    return np.ascontiguousarray(same | opposite)


@nb.njit(cache=True)
def flat_faces_of(normals, faces, face_normals):
    """:func:`flat_faces` of the corner normals ``normals[faces]`` (normals (V, 3), faces (F, 3),
    face_normals (F, 3)), in one pass without gathering them; flat_faces is the reference."""
    flat = np.empty(faces.shape[0], np.bool_)
    for f in range(faces.shape[0]):
        same, opposite = True, True
        for k in range(3):
            v = faces[f, k]
            for a in range(3):
                c, n = normals[v, a], face_normals[f, a]
                same &= abs(c - n) <= FLAT_TOLERANCE
                opposite &= abs(c + n) <= FLAT_TOLERANCE
        flat[f] = same or opposite
    return flat


@nb.njit(cache=True)
def _first_use_numbering(faces, face_order, n_vertices):
    n = face_order.shape[0]
    order = np.empty(n_vertices, np.int64)
    new_index = np.full(n_vertices, -1, np.int64)
    renumbered = np.empty((n, 3), np.int32)
    k = 0
    for s in range(n):
        f = face_order[s]
        for c in range(3):
            v = faces[f, c]
            if new_index[v] < 0:  # a vertex's number is final at its first use
                new_index[v] = k
                order[k] = v
                k += 1
            renumbered[s, c] = new_index[v]
    for v in range(n_vertices):  # the unused, in their order
        if new_index[v] < 0:
            new_index[v] = k
            order[k] = v
            k += 1
    return order, renumbered


def first_use_order(
    faces: np.ndarray, n_vertices: int, face_order: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The faces (F, 3) taken in ``face_order`` ((F,) the face of each new face; default their own
    order) with their vertices renumbered in the order those faces first use them (unused ones last),
    in one pass. Returns (vertex_order (V,): the old index of each new vertex; the new faces (F, 3)
    int32 in the new numbering); :func:`first_use_order_by_sorting` of ``faces[face_order]`` is the
    reference."""
    faces = np.ascontiguousarray(faces, np.int64)
    if face_order is None:
        face_order = np.arange(len(faces))
    return _first_use_numbering(faces, np.ascontiguousarray(face_order, np.int64), n_vertices)


def first_use_order_by_sorting(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`first_use_order` by sorting (the reference)."""
    flat = faces.ravel()
    used, first = np.unique(flat, return_index=True)
    by_first_use = used[np.argsort(first, kind="stable")]
    unused = np.setdiff1d(np.arange(n_vertices), used, assume_unique=True)
    vertex_order = np.concatenate([by_first_use, unused])
    new_index = np.empty(n_vertices, dtype=np.int64)
    new_index[vertex_order] = np.arange(n_vertices)
    return vertex_order, new_index[faces]


@dataclass(frozen=True)
class GeometryPrep:
    """What the preparation computes from a scene's geometry alone (F faces, V vertices), kept by
    :mod:`.preparation_cache`.

    bvh : the BVH over the meshes as merged (:func:`~shadelab.scene.geometry.merge_mesh_geometry`:
        ``bvh.tri_face`` numbers faces that way), its groups packed from the kernels' arrays (the
        same triangles), so that ``bvh.lane_slot`` is each lane's face in the kernels' numbering;
        the merged arrays are not kept
    order : (F,) int32 the merged face of each kernel face (the BVH's leaf order, ``bvh.tri_face``)
    positions, normals (V, 3), uvs (V, 2), faces (F, 3) int32, face_normals (F, 3), face_flat (F,) :
        the kernels' arrays, faces in leaf order and vertices in their order of first use (see
        :class:`KernelScene`); uvs are zeros, their pages unwritten, when no mesh has any
    mesh_faces : (M,) int64 the faces of each mesh, in the scene's order
    """

    bvh: BVH
    order: np.ndarray
    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    faces: np.ndarray
    face_normals: np.ndarray
    face_flat: np.ndarray
    mesh_faces: np.ndarray


TAKE_CHUNK = 1 << 20  # indices np.take converts to intp at a time in taken()


def taken(values: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``np.take(values, index)`` (values (N,), index (K,) int32) a chunk of TAKE_CHUNK indices at a
    time: np.take converts the whole index array to intp first (84 MB for 10M faces' int32 indices,
    at the preparation's end, where the memory it needs peaks)."""
    out = np.empty(len(index), values.dtype)
    for start in range(0, len(index), TAKE_CHUNK):
        np.take(values, index[start : start + TAKE_CHUNK], out=out[start : start + TAKE_CHUNK])
    return out


def leaf_slots(n_faces: int) -> np.ndarray:
    """(F,) int32: the kernels' face of each leaf-order slot (faces are numbered in leaf order)."""
    return np.arange(n_faces, dtype=np.int32)


def prepare_geometry(meshes) -> GeometryPrep:
    """The geometric preparation of ``meshes`` (builds the BVH: O(F log F)). The merged arrays are
    let go once the kernels' arrays are made from them: what follows reads those."""
    g = merge_mesh_geometry(meshes, with_face_geometry=False)
    built = [build_binary_tree(g.positions, g.faces)]  # (held by a list that packed_bvh takes it from)
    # faces renumbered in the BVH's leaf order and vertices in their order of first use, so that what a
    # hit reads (its face, corners, normals) lies near what its neighbours in the tree read
    order = built[0].order  # int32, the array the BVH keeps as tri_face
    # the faces' normals after the build, which has let its records go (0.8 GB at 10M faces), and
    # np.take, not fancy indexing: three to four times faster on rows in another order
    face_normals = np.take(face_geometry(g.positions, g.faces)[0], order, axis=0)
    vertex_order, faces = first_use_order(g.faces, len(g.positions), order)
    positions, normals = np.take(g.positions, vertex_order, axis=0), np.take(g.normals, vertex_order, axis=0)
    uvs = np.take(g.uvs, vertex_order, axis=0) if g.has_uv.any() else np.zeros((len(vertex_order), 2))
    del g, vertex_order
    # packed over the kernels' arrays, where the face in leaf slot k is face k (so a lane's slot is its
    # face); the binary tree's boxes (0.19 GB at 10M faces) let go once the rows are packed: only the
    # culling structures read them again, and bvh.tree_bounds gives them back
    bvh = packed_bvh(positions, faces, built.pop(), leaf_slots(len(faces)), keep_bounds=False)
    return GeometryPrep(
        bvh=bvh,
        order=order,
        positions=positions,
        normals=normals,
        uvs=uvs,
        faces=faces,
        face_normals=face_normals,
        face_flat=flat_faces_of(normals, faces, face_normals),
        mesh_faces=np.array([len(mesh.faces) for mesh in meshes], np.int64),
    )


class LightPrep(NamedTuple):
    """What the preparation computes from a scene's geometry and its set of emissive faces: the light
    samples' occluders ((F,) bool, the kernels' numbering), their trees (:class:`~.occluders.ShadowRows`),
    the convex parts and their trees' stack entries (:func:`~.occluders.convex_parts`)."""

    occluders: np.ndarray
    shadow: ShadowRows
    convex: ConvexKernel
    convex_stack: int


STORED_KINDS = {
    cls.__name__: cls
    for cls in (GeometryPrep, LightPrep, BVH, ConvexMesh, ConvexRows, ShadowRows, ConvexKernel)
}  # what the preparations kept on disk are made of (:mod:`shadelab.preparation_store`)

# The culling structures (the light samples' shadow tree, the convex parts) are built for a render of
# at least this many camera samples per face, else the queries traverse the BVH alone, with the same
# answers: on the 1.3M-triangle icosphere in the Cornell box they take 0.42 us a face to build and
# save 72 ns a path-traced sample (:mod:`benchmarks.scale`, docs/performance.md).
CULLING_SAMPLES_PER_FACE = 6


def convex_part_rows(geo: GeometryPrep):
    """The large convex meshes of the geometry ``geo`` and their closest-hit trees
    (:func:`~.occluders.convex_meshes`, :func:`~.occluders.convex_closest_rows`, in the kernels'
    numbering; None for the trees without such meshes)."""
    face_mesh = np.take(np.repeat(np.arange(len(geo.mesh_faces), dtype=np.int32), geo.mesh_faces), geo.order)
    meshes = convex_meshes(geo.positions, geo.faces, geo.face_normals, face_mesh)
    return meshes, convex_closest_rows(meshes, len(geo.faces))


def prepare_lights(entry, emit_faces: np.ndarray, emitters_one_sided: bool) -> LightPrep:
    """The occluders, shadow trees and convex parts of the geometry of ``entry`` (a
    :class:`~.preparation_cache.GeometryEntry` of a :class:`GeometryPrep`) for the emissive faces
    emit_faces (K,) (the kernels' numbering), all found in the kernels' arrays."""
    geo = entry.geometry

    def on_hull():
        return entry.derive("hull", lambda: scene_hull_faces(geo.positions, geo.faces, geo.face_normals))

    occluders = emitter_occluders(
        geo.positions, geo.faces, geo.face_normals, emit_faces, emitters_one_sided, on_hull
    )
    shadow = shadow_rows(geo.bvh, geo.positions, geo.faces, occluders, leaf_slots(len(geo.faces)))
    meshes, rows = entry.derive("convex", lambda: convex_part_rows(geo))
    convex, convex_stack = convex_parts(geo.positions, geo.faces, geo.face_normals, occluders, meshes, rows)
    return LightPrep(occluders, shadow, convex, convex_stack)


def unculled_lights(geo: GeometryPrep) -> LightPrep:
    """The :class:`LightPrep` of a render without culling structures: every face an occluder, the
    shadow rays' tree the BVH itself, no convex parts."""
    return LightPrep(np.ones(len(geo.faces), np.bool_), unpruned_rows(geo.bvh), no_convex_parts(), 0)


def prepare_scene(scene: Scene, samples: int | None = None, culling: bool | None = None) -> TraceScene:
    """Merge, pack and index ``scene`` for the kernels (builds the BVH: O(F log F)). What depends on
    the geometry alone is reused from an earlier preparation of the same geometry in this process
    (:mod:`.preparation_cache`); the materials, the light distribution and the lights are packed
    each time. Where the geometry has at least preparation_store.MIN_FACES faces, both are also
    kept on disk for other processes (:mod:`shadelab.preparation_store`).

    The culling structures (:mod:`.occluders`: the light samples' shadow tree, the convex parts) are
    built when ``culling`` is True, or, when it is None, once the renders of this geometry in this
    process reach CULLING_SAMPLES_PER_FACE camera samples per face, this one's ``samples`` (default
    the whole image's) included; kept ones are used either way unless ``culling`` is False. The image
    is the same bit for bit with or without them."""
    with preparation_store.writes_after():  # its files are written while the render goes on
        return _prepare_scene(scene, samples, culling)


def _prepare_scene(scene: Scene, samples: int | None, culling: bool | None) -> TraceScene:
    key = preparation_cache.geometry_key(scene.meshes)
    n_faces = sum(len(mesh.faces) for mesh in scene.meshes)
    large = n_faces >= preparation_store.MIN_FACES

    def stored(name: str, compute, base=None):
        if not large:
            return compute()
        folder = preparation_store.store_folder(__name__)
        return preparation_store.kept(folder, key.hex() + name, compute, STORED_KINDS, base)

    def found(name: str, base):
        if not large:
            return None
        folder = preparation_store.store_folder(__name__)
        return preparation_store.find(folder, key.hex() + name, STORED_KINDS, base)

    entry = preparation_cache.geometry_entry(key, lambda: stored("", lambda: prepare_geometry(scene.meshes)))
    geo = entry.geometry
    m = pack_scene_materials(scene.materials)
    face_material = taken(merge_face_materials(scene.meshes), geo.order)  # in the kernels' numbering
    emission = np.asarray(m.emission, dtype=np.float64).reshape(-1, 3)
    # face f's power is area_f luminance(Le_f): computed on the faces of emissive materials only, taken
    # in the order of the merged faces (so light samples pick the same triangles whatever the numbering)
    luminance = emission @ LUMINANCE if len(emission) else np.zeros(0)
    glowing = np.flatnonzero((luminance > 0.0)[face_material]) if len(emission) else np.zeros(0, np.int64)
    glowing = glowing[np.argsort(geo.order[glowing], kind="stable")]
    glowing_power = face_geometry(geo.positions, geo.faces[glowing])[1] * luminance[face_material[glowing]]
    emit_faces = glowing[glowing_power > 0.0].astype(np.int32)
    emit_power = glowing_power[glowing_power > 0.0]
    total = float(emit_power.sum())
    face_light_pdf = np.zeros(len(face_material))
    if total > 0.0:
        emit_cdf = np.cumsum(emit_power) / total
        emit_cdf[-1] = 1.0
        face_light_pdf[emit_faces] = luminance[face_material[emit_faces]] / total
    else:
        emit_cdf = np.zeros(0)

    emitters_one_sided = not np.any(m.two_sided[face_material[emit_faces]])
    if samples is None:
        width, height = scene.camera.resolution
        samples = int(width) * int(height) * int(scene.render.spp)
    entry.samples += samples
    light_key = preparation_cache.light_key(emit_faces, emitters_one_sided)
    name = "-" + light_key.hex()

    def light_part() -> LightPrep:
        if culling is False:
            return unculled_lights(geo)
        kept = entry.kept_light_part(light_key)
        if kept is not None:
            return kept
        if culling is None and entry.samples < CULLING_SAMPLES_PER_FACE * n_faces:
            on_disk = found(name, entry.geometry)  # built by another process: free to use
            return unculled_lights(geo) if on_disk is None else entry.light_part(light_key, lambda: on_disk)

        def culled():
            return prepare_lights(entry, emit_faces, emitters_one_sided)

        return entry.light_part(light_key, lambda: stored(name, culled, entry.geometry))

    light = light_part()
    shadow, bvh = light.shadow, geo.bvh
    c = np.ascontiguousarray
    f64, i64, i32 = np.float64, np.int64, np.int32
    kernel = KernelScene(
        positions=geo.positions,
        normals=geo.normals,
        uvs=geo.uvs,
        faces=geo.faces,
        face_material=c(face_material, i32),
        face_normals=geo.face_normals,
        face_flat=geo.face_flat,
        records=c(m.records, f64),
        blob=c(m.blob, f64),
        emission=c(emission, f64),
        two_sided=c(m.two_sided, np.bool_),
        texels=c(m.texels, np.float32),
        texture_info=c(m.texture_table, i64),
        emit_faces=c(emit_faces, i32),
        emit_cdf=c(emit_cdf, f64),
        face_light_pdf=c(face_light_pdf, f64),
        lights=c(pack_lights(scene.lights), f64),
        ambient=c(ambient_radiance(scene.lights), f64),
        background=np.broadcast_to(np.asarray(scene.background, dtype=f64), 3).copy(),
        aggregate=Aggregate(
            nodes=shadow.nodes,
            links=shadow.links,
            groups=geo.bvh.groups,
            lane_face=geo.bvh.lane_slot,
            shadow_nodes=shadow.shadow_nodes,
            shadow_links=shadow.shadow_links,
            shadow_groups=shadow.shadow_groups,
            shadow_root=shadow.shadow_root,
            convex=light.convex,
        ),
    )
    return TraceScene(kernel, bvh, max(bvh.stack_size, shadow.stack_size, light.convex_stack))
