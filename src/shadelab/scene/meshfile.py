"""Reading one mesh file (OBJ + MTL, PLY, STL, OFF, glTF / GLB) through trimesh into plain arrays.

A binary triangle PLY is read by :mod:`.ply` (plyfile) instead, into the arrays trimesh would give,
without trimesh's import. trimesh is asked not to process the mesh (``process=False``): vertices
are neither merged nor reordered, so the file's own normals and UV seams survive; welding for
smooth normals is done later (:mod:`shadelab.scene.normals`). A file with several materials (OBJ
``usemtl`` groups, glTF primitives) gives one :class:`MeshPart` per material; glTF node transforms
are applied.

A file that refers to no other file (PLY without a texture, STL, OFF, OBJ without ``mtllib``) and
defines no material is read once: its parts are kept in :mod:`shadelab.preparation_store` under the
SHA-256 of the file's bytes (and the versions of trimesh and plyfile), and a later load of the same
bytes maps them from there without either. Small files are kept too: a scene whose every file is
found there loads without importing trimesh (about half a second).
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
from dataclasses import dataclass, field
from importlib import metadata

import numpy as np

from .. import preparation_store, validate
from . import gltf
from .ply import read_triangle_ply
from .schema import Where
from .textures import texture_from_pil
from .transforms import row_lengths, transform_normals, transform_points
from .types import Camera

MESH_EXTENSIONS = (".obj", ".ply", ".stl", ".off", ".gltf", ".glb")
STORED_EXTENSIONS = (".obj", ".ply", ".stl", ".off")  # the formats that can be read from one file


@dataclass(frozen=True)
class FileMaterial:
    """A material defined inside a mesh file.

    spec : the dict for :func:`shadelab.brdf.from_spec`; emission : (3,) radiance W/(sr m^2);
    texture : (H, W, 3) float32 linear base-colour texture or None; the glTF data textures (as stored,
    see :class:`shadelab.scene.types.Material`): metallic_roughness_texture, normal_texture (with
    normal_scale), occlusion_texture, each or None.
    """

    name: str
    spec: dict
    emission: np.ndarray = field(default_factory=lambda: np.zeros(3))
    two_sided: bool = False
    texture: np.ndarray | None = None
    metallic_roughness_texture: np.ndarray | None = None
    normal_texture: np.ndarray | None = None
    normal_scale: float = 1.0
    occlusion_texture: np.ndarray | None = None


@dataclass(frozen=True)
class MeshPart:
    """One material's triangles of a mesh file, in the file's world frame (glTF nodes applied).

    positions : (V, 3) float64; normals : (V, 3) float64 unit, the file's own, or None;
    uvs : (V, 2) float64 or None; faces : (F, 3) int64; material : FileMaterial or None (no material)
    """

    name: str
    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    material: FileMaterial | None = None


@dataclass(frozen=True)
class MeshFile:
    """A loaded mesh file: its parts and, for glTF, its cameras and lights (Camera / Light kwargs)."""

    path: str
    parts: tuple[MeshPart, ...]
    cameras: tuple[dict, ...] = ()
    lights: tuple[dict, ...] = ()


def _floats(values, default) -> list[float]:
    if values is None:
        return list(default)
    if isinstance(values, str):
        values = values.split()
    values = [float(v) for v in np.ravel(values)]
    return values * 3 if len(values) == 1 else values[:3]


def _obj_material(material) -> FileMaterial | None:
    """Kd -> kd / albedo, Ks -> ks, Ns -> exponent, Ke -> emission, map_Kd -> texture."""
    raw = getattr(material, "kwargs", None) or {}
    image = getattr(material, "image", None)
    texture = texture_from_pil(image) if image is not None else None
    if "kd" not in raw and texture is None:
        return None  # trimesh's stand-in when the file has no usable MTL entry
    kd = _floats(raw.get("kd"), (0.8, 0.8, 0.8))
    ks = _floats(raw.get("ks"), (0.0, 0.0, 0.0))
    if any(ks):
        exponent = max(_floats(raw.get("ns"), (32.0,))[0], 1.0)
        spec = {"brdf": "phong", "kd": kd, "ks": ks, "exponent": exponent}
    else:
        spec = {"brdf": "lambert", "albedo": kd}
    emission = np.array(_floats(raw.get("ke"), (0.0, 0.0, 0.0)), dtype=np.float64)
    return FileMaterial(getattr(material, "name", None) or "material", spec, emission, False, texture)


def _gltf_material(material, factors: dict) -> FileMaterial:
    """pbrMetallicRoughness -> brdf "metallic-roughness"; doubleSided -> two_sided."""
    name = getattr(material, "name", None) or "material"
    exact = factors.get(name)
    if exact is None:  # fall back on trimesh's (8-bit) copy of the factors
        color = material.baseColorFactor
        base = [1.0, 1.0, 1.0] if color is None else [float(c) / 255.0 for c in np.ravel(color)[:3]]
        exact = {
            "base_color": base,
            "metallic": 1.0 if material.metallicFactor is None else float(material.metallicFactor),
            "roughness": 1.0 if material.roughnessFactor is None else float(material.roughnessFactor),
            "emission": [0.0, 0.0, 0.0],
            "two_sided": bool(getattr(material, "doubleSided", False)),
        }
    spec = {
        "brdf": "metallic-roughness",
        "base_color": exact["base_color"],
        "metallic": exact["metallic"],
        "roughness": exact["roughness"],
    }
    image = getattr(material, "baseColorTexture", None)
    texture = texture_from_pil(image) if image is not None else None
    data = {}
    for key in ("metallicRoughnessTexture", "normalTexture", "occlusionTexture"):
        image = getattr(material, key, None)
        data[key] = texture_from_pil(image, linear=True) if image is not None else None
    return FileMaterial(
        name,
        spec,
        np.array(exact["emission"], float),
        exact["two_sided"],
        texture,
        metallic_roughness_texture=data["metallicRoughnessTexture"],
        normal_texture=data["normalTexture"],
        normal_scale=float(exact.get("normal_scale", 1.0)),
        occlusion_texture=data["occlusionTexture"],
    )


def _file_normals(mesh) -> np.ndarray | None:
    """The vertex normals stored in the file, or None (trimesh would otherwise compute its own)."""
    cached = mesh._cache.cache.get("vertex_normals")  # set only when the loader read them
    return _unit_normals(cached, len(mesh.vertices))


def _unit_normals(normals, n_vertices: int) -> np.ndarray | None:
    """A file's vertex normals (n_vertices, 3) made unit length, or None where there are none, their
    count is not n_vertices, or one is not finite or shorter than 1e-8."""
    if normals is None or len(normals) != n_vertices:
        return None
    n = np.asarray(normals, dtype=np.float64)
    length = row_lengths(n)
    if not np.all(np.isfinite(n)) or np.any(length < 1e-8):
        return None
    return n / length[:, None]


def load_mesh_file(path: str, where: Where, key: str | None = "mesh") -> MeshFile:
    """Read the mesh file at ``path``; ShadelabError naming ``where`` / ``key`` on any problem."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in MESH_EXTENSIONS:
        raise where.error(
            f"{path!r}: unknown mesh format {ext!r}; expected {', '.join(MESH_EXTENSIONS)}", key
        )
    validate.input_file(path, f"{where.label(key)}: mesh file")
    _check_container(path, ext, where.label(key))
    stored_name = _stored_name(path, ext)
    if stored_name is not None:
        stored = preparation_store.find(_store_folder(), stored_name, {"MeshPart": MeshPart})
        if stored is not None:
            return MeshFile(path, tuple(stored))
    triangles = read_triangle_ply(path) if ext == ".ply" else None
    if triangles is not None:
        mesh_file = MeshFile(path, (_ply_part(path, *triangles, f"{where.label(key)}: mesh {path!r}"),))
    else:
        mesh_file = _read_with_trimesh(path, ext, where, key)
    if stored_name is not None and all(part.material is None for part in mesh_file.parts):
        preparation_store.keep(_store_folder(), stored_name, [_contiguous(part) for part in mesh_file.parts])
    return mesh_file


def _ply_part(path: str, positions, faces, normals, label: str) -> MeshPart:
    """The one part of a PLY read by :func:`~.ply.read_triangle_ply`: what trimesh's reader gives."""
    validate.coordinates(positions, label)
    normals = _unit_normals(normals, len(positions))
    return MeshPart(name=os.path.basename(path), positions=positions, faces=faces, normals=normals)


def _read_with_trimesh(path: str, ext: str, where: Where, key: str | None) -> MeshFile:
    import trimesh

    quiet = logging.getLogger("trimesh")
    level = quiet.level
    quiet.setLevel(logging.ERROR)  # e.g. "material file not found": a default material follows
    try:
        loaded = trimesh.load(path, process=False, force="scene")
    except Exception as e:
        reason = str(e).splitlines()[0] if str(e) else type(e).__name__
        if isinstance(e, ImportError | AssertionError):  # trimesh's reader met what it did not expect
            reason = f"not a valid {ext} file ({type(e).__name__} in trimesh's reader)"
        raise where.error(f"cannot read mesh {path!r}: {reason}", key) from None
    finally:
        quiet.setLevel(level)

    doc, factors = None, {}
    if ext in (".gltf", ".glb"):
        try:
            doc = gltf.read_gltf_json(path)
            factors = gltf.material_factors(doc)
        except (OSError, ValueError, KeyError, IndexError, TypeError):
            doc = None
    parts = []
    for node in loaded.graph.nodes_geometry:
        matrix, geometry_name = loaded.graph[node]
        mesh = loaded.geometry[geometry_name]
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            continue
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        validate.coordinates(vertices, f"{where.label(key)}: mesh {path!r}")
        positions = transform_points(matrix, vertices)
        validate.coordinates(positions, f"{where.label(key)}: mesh {path!r} (node transforms applied)")
        normals = _file_normals(mesh)
        if normals is not None:
            normals = transform_normals(matrix, normals)
        faces = np.asarray(mesh.faces, dtype=np.int64)
        if np.linalg.det(matrix[:3, :3]) < 0:
            faces = faces[:, [0, 2, 1]]
        visual = mesh.visual
        uvs = getattr(visual, "uv", None) if visual.kind == "texture" else None
        if uvs is not None and len(uvs) != len(vertices):
            uvs = None
        material = None
        source = getattr(visual, "material", None) if visual.kind == "texture" else None
        if source is not None:
            label = f"{where.label(key)}: mesh {path!r} material {getattr(source, 'name', None)!r}"
            try:
                if ext in (".gltf", ".glb"):
                    material = _gltf_material(source, factors)
                else:
                    material = _obj_material(source)
            except (TypeError, ValueError) as e:
                raise validate.fail(label, f"unreadable value ({e})") from None
            if material is not None:
                validate.color(material.emission, f"{label} {'emissiveFactor' if doc else 'Ke'} (emission)")
        parts.append(
            MeshPart(
                name=str(geometry_name),
                positions=positions,
                faces=faces,
                normals=normals,
                uvs=None if uvs is None else np.asarray(uvs, dtype=np.float64),
                material=material,
            )
        )
    if not parts:
        raise where.error(f"mesh {path!r} has no triangles", key)
    try:
        cameras = tuple(gltf.cameras(doc)) if doc else ()
        lights = tuple(gltf.lights(doc)) if doc else ()
    except (TypeError, ValueError, KeyError, IndexError) as e:
        raise where.error(f"mesh {path!r}: bad camera or light ({e})", key) from None
    for i, kw in enumerate(cameras):
        validate.camera(Camera(**kw), f"{where.label(key)}: mesh {path!r} camera #{i + 1}")
    return MeshFile(path, tuple(parts), cameras, lights)


def _store_folder():
    return preparation_store.store_folder(__name__)


def _stored_name(path: str, ext: str) -> str | None:
    """The store's name for the file at ``path``: the SHA-256 (hex) of its extension, the readers'
    versions and its bytes; None where the format may refer to other files (an OBJ's ``mtllib``, a
    PLY's ``TextureFile`` comment), is not one of STORED_EXTENSIONS, or the store is off."""
    if ext not in STORED_EXTENSIONS or not preparation_store.enabled():
        return None
    digest = hashlib.sha256(f"{ext}\0{_readers_version()}\0".encode())
    with open(path, "rb") as f:
        chunk = f.read(1 << 23)
        if ext == ".ply" and b"texturefile" in chunk.split(b"end_header", 1)[0].lower():
            return None
        tail = b""
        while chunk:
            digest.update(chunk)
            if ext == ".obj" and b"mtllib" in tail + chunk:
                return None
            tail = chunk[-5:]
            chunk = f.read(1 << 23)
    return digest.hexdigest()


@functools.cache
def _readers_version() -> str:
    # reads the installed distributions' metadata: once
    return f"trimesh {metadata.version('trimesh')}, plyfile {metadata.version('plyfile')}"


def _contiguous(part: MeshPart) -> MeshPart:
    def plain(a):
        return None if a is None else np.ascontiguousarray(a)

    return MeshPart(part.name, plain(part.positions), plain(part.faces), plain(part.normals), plain(part.uvs))


def _check_container(path: str, ext: str, label: str) -> None:
    """What trimesh's readers assume without saying: text formats hold no NUL bytes, a binary STL is
    as long as its triangle count says, a glTF file's buffers hold the bytes its accessors read."""
    with open(path, "rb") as f:
        head = f.read(1 << 16)
    size = os.path.getsize(path)
    if ext in (".obj", ".off", ".gltf") and b"\0" in head:
        raise validate.fail(
            label, f"{path!r} is not a text {ext} file (a NUL byte at offset {head.index(0)})"
        )
    if ext == ".stl" and not head.lstrip().startswith(b"solid"):
        count = int.from_bytes(head[80:84], "little") if len(head) >= 84 else -1
        if count < 0 or size != 84 + 50 * count:
            raise validate.fail(
                label,
                f'{path!r} is neither an ASCII STL ("solid ...") nor a binary one ({size} bytes; a binary '
                f"STL of the {max(count, 0)} triangles its header counts has {84 + 50 * max(count, 0)})",
            )
    if ext in (".gltf", ".glb"):
        try:
            problem = gltf.buffer_problem(path)
        except (OSError, ValueError, KeyError, IndexError, TypeError, RecursionError) as e:
            problem = f"not a valid glTF file ({e})"
        if problem:
            raise validate.fail(label, f"{path!r}: {problem}")
