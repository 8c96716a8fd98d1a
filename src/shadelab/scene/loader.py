"""``load_scene``: a TOML scene file (see docs/scene-format.md) or a bare mesh file -> :class:`Scene`.

The loader checks every value (one-line ShadelabError naming file, table and key), loads the meshes,
applies object transforms, computes missing vertex normals and resolves material names to indices.
"""

from __future__ import annotations

import dataclasses
import os
import tomllib
import warnings

import numpy as np

from .. import preparation_store, validate
from ..errors import ShadelabError
from . import schema
from .framing import DEFAULT_FOV_Y, UP, clip_planes, default_lights, framing_camera
from .meshfile import MESH_EXTENSIONS, FileMaterial, MeshFile, load_mesh_file
from .normals import bounding_box, degenerate_faces, smooth_vertex_normals
from .schema import Where, as_bool, as_color, as_float, as_int, as_str, as_vector, check_keys
from .textures import load_texture
from .transforms import TRANSFORM_KEYS, object_matrix, transform_normals, transform_points
from .types import Camera, Light, Material, Mesh, RenderSettings, Scene

TOP_KEYS = ("camera", "materials", "lights", "objects", "render", "background")
CAMERA_KEYS = (
    "position",
    "look_at",
    "up",
    "fov_y",
    "resolution",
    "projection",
    "ortho_height",
    "near",
    "far",
)
OBJECT_KEYS = ("mesh", "material", "emission", "name") + TRANSFORM_KEYS
MATERIAL_SCENE_KEYS = ("emission", "two_sided", "albedo_texture", "base_color_texture")
LIGHT_KEYS = {
    "point": ("type", "position", "intensity"),
    "directional": ("type", "direction", "irradiance"),
    "spot": ("type", "position", "direction", "intensity", "inner_angle", "outer_angle"),
    "ambient": ("type", "radiance"),
}
LIGHT_VALUE_KEY = {
    "point": "intensity",
    "directional": "irradiance",
    "spot": "intensity",
    "ambient": "radiance",
}
RENDER_CHOICES = validate.RENDER_CHOICES
RENDER_KEYS = tuple(f.name for f in dataclasses.fields(RenderSettings)) + ("background",)
DEFAULT_MATERIAL_SPEC = {"brdf": "lambert", "albedo": [0.8, 0.8, 0.8]}


def _build_brdf(spec: dict, where: Where, base_dir: str | None = None):
    """``shadelab.brdf.from_spec`` with its ValueError re-raised as ShadelabError prefixed by ``where``;
    ``base_dir`` resolves relative data-file paths (measured BRDFs)."""
    from ..brdf import from_spec

    try:
        return from_spec(dict(spec), base_dir=base_dir)
    except ValueError as e:
        raise where.error(str(e)) from None


def _relative(base_dir: str, value: str) -> str:
    return os.path.normpath(os.path.join(base_dir, os.path.expanduser(value)))


@dataclasses.dataclass
class MeshCache:
    """Mesh files read and world-space meshes built, kept across loads of variants of one scene
    (``load_scene(path, document=..., cache=...)``): a variant whose [[objects]] are unchanged reuses
    them instead of reading and building them again. files : path -> MeshFile; meshes : (path, object
    matrix, material indices of the file's parts, name) -> (Mesh, degenerate faces skipped)."""

    files: dict = dataclasses.field(default_factory=dict)
    meshes: dict = dataclasses.field(default_factory=dict)
    framed: tuple | None = None  # (meshes, their positions, resolution -> framing camera keywords)

    def positions_and_framing(
        self, meshes: list, resolution: tuple[int, int], framed: bool = True
    ) -> tuple[np.ndarray, dict]:
        """The meshes' positions, concatenated (N, 3) world metres, and the framing camera's keyword
        arguments at ``resolution`` (:func:`~shadelab.scene.framing.framing_camera`), computed once for
        the same mesh objects in the same order (the last list of meshes only). ``framed`` False: a
        camera that does not depend on the meshes stands for it (up, fov_y and resolution only), and
        the positions are the two corners (2, 3) of their bounding box, all that the clip planes read."""
        resolution = tuple(resolution)
        if not framed:
            boxes = [bounding_box(m.positions) for m in meshes if len(m.positions)]
            corners = np.zeros((1, 3))
            if boxes:
                corners = np.array(
                    [np.min([lo for lo, _ in boxes], axis=0), np.max([hi for _, hi in boxes], axis=0)]
                )
            return corners, {"up": UP.copy(), "fov_y": DEFAULT_FOV_Y, "resolution": resolution}
        held = self.framed
        same = held is not None and len(held[0]) == len(meshes)
        if not (same and all(a is b for a, b in zip(held[0], meshes, strict=True))):
            positions = np.concatenate([m.positions for m in meshes]) if meshes else np.zeros((1, 3))
            held = self.framed = (tuple(meshes), positions, {})
        _, positions, by_resolution = held
        if resolution not in by_resolution:
            by_resolution[resolution] = framing_camera(positions, resolution)
        framing = by_resolution[resolution]
        return positions, {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in framing.items()}


class _Builder:
    """State of one load: the materials list (name -> index) and mesh-file cache."""

    def __init__(self, scene_file: str, cache: MeshCache | None = None):
        self.file = scene_file
        self.base_dir = os.path.dirname(os.path.abspath(scene_file))
        self.materials: list[Material] = []
        self.index: dict[object, int] = {}
        self.cache = MeshCache() if cache is None else cache
        self.mesh_files: dict[str, MeshFile] = self.cache.files
        self.skipped: dict[str, int] = {}

    def add_material(self, key, material: Material) -> int:
        if key not in self.index:
            self.index[key] = len(self.materials)
            self.materials.append(material)
        return self.index[key]

    # ---- materials -------------------------------------------------------------------------------
    def scene_material(self, name: str, table: dict) -> Material:
        where = Where(self.file, f"[materials.{name}]")
        if not isinstance(table, dict):
            raise where.error(f"expected a table, got {table!r}")
        textures = [k for k in ("albedo_texture", "base_color_texture") if k in table]
        if len(textures) > 1:
            raise where.error("give albedo_texture or base_color_texture, not both", textures[1])
        texture = None
        if textures:
            value = as_str(table[textures[0]], where, textures[0])
            texture = load_texture(_relative(self.base_dir, value), where, textures[0])
        emission = as_color(table["emission"], where, "emission") if "emission" in table else np.zeros(3)
        two_sided = as_bool(table["two_sided"], where, "two_sided") if "two_sided" in table else False
        spec = {k: v for k, v in table.items() if k not in MATERIAL_SCENE_KEYS}
        brdf = _build_brdf(spec, where, self.base_dir)
        return Material(name=name, brdf=brdf, emission=emission, two_sided=two_sided, texture=texture)

    def file_material(self, mesh_path: str, fm: FileMaterial | None) -> int:
        if fm is None:
            key = ("default",)
            if key not in self.index:
                brdf = _build_brdf(DEFAULT_MATERIAL_SPEC, Where(self.file, "default material"))
                self.add_material(key, Material(name="default", brdf=brdf))
            return self.index[key]
        key = (mesh_path, fm.name)
        if key not in self.index:
            where = Where(mesh_path, f"material {fm.name!r}")
            brdf = _build_brdf(fm.spec, where, os.path.dirname(mesh_path))
            name = f"{os.path.basename(mesh_path)}:{fm.name}"
            material = Material(
                name,
                brdf,
                np.asarray(fm.emission, float),
                fm.two_sided,
                fm.texture,
                fm.metallic_roughness_texture,
                fm.normal_texture,
                fm.normal_scale,
                fm.occlusion_texture,
            )
            self.add_material(key, material)
        return self.index[key]

    def with_emission(self, index: int, emission: np.ndarray, owner: str) -> int:
        base = self.materials[index]
        key = ("emissive", index, tuple(emission))
        return self.add_material(
            key, dataclasses.replace(base, name=f"{base.name}@{owner}", emission=emission)
        )

    # ---- meshes ----------------------------------------------------------------------------------
    def mesh_file(self, path: str, where: Where, key: str | None = "mesh") -> MeshFile:
        if path not in self.mesh_files:
            self.mesh_files[path] = load_mesh_file(path, where, key)
        return self.mesh_files[path]

    def object_mesh(self, mf: MeshFile, matrix: np.ndarray, material_of_part, name: str) -> Mesh:
        """One world-space Mesh from all parts of a mesh file; ``material_of_part(part) -> index``."""
        materials = tuple(material_of_part(part) for part in mf.parts)
        key = (mf.path, matrix.tobytes(), materials, name)
        if key not in self.cache.meshes:
            self.cache.meshes[key] = self._build_object_mesh(mf, matrix, materials, name)
        mesh, skipped = self.cache.meshes[key]
        if skipped:
            self.skipped[mf.path] = self.skipped.get(mf.path, 0) + skipped
        return mesh

    def _build_object_mesh(self, mf: MeshFile, matrix: np.ndarray, materials: tuple, name: str):
        positions, normals, uvs, faces, face_material = [], [], [], [], []
        offset, skipped = 0, 0
        any_uv = any(part.uvs is not None for part in mf.parts)
        flip = np.linalg.det(matrix[:3, :3]) < 0
        for part, material in zip(mf.parts, materials, strict=True):
            p = transform_points(matrix, part.positions)
            validate.coordinates(p, f"{self.file}: {name}")
            f = part.faces[:, [0, 2, 1]] if flip else part.faces
            bad = degenerate_faces(p, f)
            if bad.any():
                skipped += int(bad.sum())
                f = f[~bad]
            if part.normals is not None:
                n = transform_normals(matrix, part.normals)
            else:
                n = smooth_vertex_normals(p, f)
            positions.append(p)
            normals.append(n)
            if any_uv:
                uvs.append(part.uvs if part.uvs is not None else np.zeros((len(p), 2)))
            faces.append(f + offset if offset else f)
            face_material.append(np.full(len(f), material, dtype=np.int32))
            offset += len(p)

        def joined(arrays):  # one part's array as it is (no copy)
            return arrays[0] if len(arrays) == 1 else np.concatenate(arrays)

        mesh = Mesh(
            name=name,
            positions=joined(positions),
            normals=joined(normals),
            faces=joined(faces).astype(np.int64, copy=False),
            face_material=joined(face_material),
            uvs=joined(uvs) if any_uv else None,
        )
        return mesh, skipped

    def warn_skipped(self) -> None:
        if self.skipped:
            total = sum(self.skipped.values())
            detail = ", ".join(f"{os.path.basename(p)} ({n})" for p, n in self.skipped.items())
            warnings.warn(
                f"{self.file}: skipped {total} degenerate (zero-area) faces: {detail}", stacklevel=3
            )


def _needs_framing(table) -> bool:
    """Whether the ``[camera]`` table leaves to the framing camera a value that depends on the meshes:
    position, look_at, or an orthographic view's ortho_height (near and far are clip_planes')."""
    if not isinstance(table, dict):
        return True
    placed = "position" in table and "look_at" in table
    return not placed or (table.get("projection") == "orthographic" and "ortho_height" not in table)


def _camera(table: dict | None, where: Where, framing: dict, positions: np.ndarray) -> Camera:
    """The ``[camera]`` table over the framing camera's values; clip planes not given are those of
    the camera it describes (:func:`~shadelab.scene.framing.clip_planes`), not the framing camera's."""
    kw = dict(framing)
    if table is not None:
        check_keys(table, CAMERA_KEYS, where)
        for key in ("position", "look_at", "up"):
            if key in table:
                kw[key] = as_vector(table[key], where, key)
                if np.abs(kw[key]).max() > validate.MAX_COORDINATE:  # before the clip planes use it
                    limit = validate.MAX_COORDINATE
                    raise where.error(f"{table[key]!r}: expected 3 finite numbers within +-{limit:g} m", key)
        if "fov_y" in table:
            kw["fov_y"] = as_float(table["fov_y"], where, "fov_y", 0.0, 179.0, strict_min=True)
        if "resolution" in table:
            r = table["resolution"]
            if not (isinstance(r, list) and len(r) == 2 and all(isinstance(x, int) and x > 0 for x in r)):
                raise where.error(
                    f"expected [width, height] in pixels (positive integers), got {r!r}", "resolution"
                )
            kw["resolution"] = (int(r[0]), int(r[1]))
        if "projection" in table:
            kw["projection"] = as_str(
                table["projection"], where, "projection", ("perspective", "orthographic")
            )
        if "ortho_height" in table:
            kw["ortho_height"] = as_float(table["ortho_height"], where, "ortho_height", 0.0, strict_min=True)
        kw["near"], kw["far"] = clip_planes(kw["position"], positions)
        for key in ("near", "far"):
            if key in table:
                kw[key] = as_float(table[key], where, key, 0.0, strict_min=True)
        if "far" not in table:
            kw["far"] = max(kw["far"], 2.0 * kw["near"])
    view = np.asarray(kw["look_at"], float) - np.asarray(kw["position"], float)
    if np.linalg.norm(view) < 1e-12:
        raise where.error("position and look_at are the same point", "look_at")
    if np.linalg.norm(np.cross(view, np.asarray(kw["up"], float))) < 1e-9 * np.linalg.norm(view):
        raise where.error("up is parallel to the view direction (look_at - position)", "up")
    if kw.get("far", 1e4) <= kw.get("near", 1e-3):
        raise where.error(f"far ({kw['far']}) must be greater than near ({kw['near']})", "far")
    return Camera(**kw)


def _light(table: dict, where: Where) -> Light:
    if not isinstance(table, dict):
        raise where.error(f"expected a table, got {table!r}")
    if "type" not in table:
        raise where.error(f"missing key 'type' ({', '.join(LIGHT_KEYS)})")
    kind = as_str(table["type"], where, "type", tuple(LIGHT_KEYS))
    check_keys(table, LIGHT_KEYS[kind], where)
    required = [k for k in LIGHT_KEYS[kind] if k not in ("inner_angle", "outer_angle")]
    for key in required:
        if key not in table:
            raise where.error(f"a {kind} light needs {', '.join(required[1:])}; missing {key!r}")
    kw = {"kind": kind, "value": as_color(table[LIGHT_VALUE_KEY[kind]], where, LIGHT_VALUE_KEY[kind])}
    if "position" in table:
        kw["position"] = as_vector(table["position"], where, "position")
    if "direction" in table:
        d = as_vector(table["direction"], where, "direction", nonzero=True)
        kw["direction"] = d / np.linalg.norm(d)
    if kind == "spot":
        inner = as_float(table.get("inner_angle", 30.0), where, "inner_angle", 0.0, 90.0)
        outer = as_float(table.get("outer_angle", max(inner, 45.0)), where, "outer_angle", 0.0, 90.0)
        if outer < inner:
            raise where.error(f"outer_angle ({outer}) must be >= inner_angle ({inner})", "outer_angle")
        kw.update(inner_angle=inner, outer_angle=outer)
    return Light(**kw)


def _render(table: dict, where: Where) -> RenderSettings:
    check_keys(table, RENDER_KEYS, where)
    kw = {}
    for key, value in table.items():
        if key in RENDER_CHOICES:
            kw[key] = as_str(value, where, key, RENDER_CHOICES[key])
        elif key in ("spp", "max_depth"):
            kw[key] = as_int(value, where, key, 1)
        elif key in ("seed", "rr_depth"):
            kw[key] = as_int(value, where, key, 0)
        elif key in ("shadows", "cull_backfaces"):
            kw[key] = as_bool(value, where, key)
    settings = RenderSettings(**kw)
    validate.render_settings(settings, f"{where.label()} ")
    return settings


def _read_toml(path: str) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ShadelabError(f"{path}: TOML syntax error: {e}") from None
    except UnicodeDecodeError as e:
        raise ShadelabError(f"{path}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    except RecursionError:
        raise ShadelabError(f"{path}: arrays or tables nested too deeply to read") from None


def load_scene(path, document: dict | None = None, cache: MeshCache | None = None) -> Scene:
    """Load a scene: a ``.toml`` scene file, or a mesh file (.obj, .ply, .stl, .off, .gltf, .glb) shown
    with its own materials, cameras and lights or else defaults (see :mod:`shadelab.scene.framing`).

    document : the parsed tables of a TOML scene to use instead of the file's (a variant of it, such
        as a sweep's); ``path`` still names it in messages and resolves its relative paths.
    cache : a :class:`MeshCache` shared by loads of variants of one scene.
    Returns a :class:`~shadelab.scene.types.Scene` in world space (metres, linear RGB).
    Raises ShadelabError (one line, naming the file and field) for any bad input. The mesh files kept
    in :mod:`shadelab.preparation_store` are written after the load, in one background thread.
    """
    with preparation_store.writes_after():
        return _load_scene(os.fspath(path), document, cache)


def _load_scene(path: str, document: dict | None, cache: MeshCache | None) -> Scene:
    if document is not None:
        return _load_toml(path, document, cache)
    validate.input_file(path, "scene", missing="no such scene or mesh file")
    ext = os.path.splitext(path)[1].lower()
    if ext in MESH_EXTENSIONS:
        scene = _load_mesh_only(path)
    elif ext != ".toml":
        raise ShadelabError(
            f"{path}: unknown scene format {ext!r}; expected .toml or {', '.join(MESH_EXTENSIONS)}"
        )
    else:
        scene = _load_toml(path)
    validate.scene_contents(scene, path)
    return scene


def _load_mesh_only(path: str) -> Scene:
    builder = _Builder(path)
    mf = builder.mesh_file(path, Where(path, ""), key=None)
    mesh = builder.object_mesh(
        mf, np.eye(4), lambda part: builder.file_material(path, part.material), os.path.basename(path)
    )
    if mf.cameras:
        camera = Camera(**mf.cameras[0])
    else:
        camera = Camera(**framing_camera(mesh.positions))
    lights = tuple(Light(**kw) for kw in mf.lights) or default_lights(camera.position, camera.look_at)
    if mf.lights:
        lights += (default_lights(camera.position, camera.look_at)[1],)
    builder.warn_skipped()
    return Scene(camera=camera, materials=tuple(builder.materials), meshes=(mesh,), lights=lights, path=path)


def _load_toml(path: str, doc: dict | None = None, cache: MeshCache | None = None) -> Scene:
    doc = _read_toml(path) if doc is None else doc
    top = Where(path, "top level")
    check_keys(doc, TOP_KEYS, top)
    builder = _Builder(path, cache)

    materials_table = doc.get("materials", {})
    if not isinstance(materials_table, dict):
        raise top.error("expected a table of [materials.NAME] tables", "materials")
    for name, table in materials_table.items():
        builder.add_material(("scene", name), builder.scene_material(name, table))
    material_names = list(materials_table)

    objects = doc.get("objects", [])
    if not isinstance(objects, list):
        raise top.error("expected [[objects]] tables", "objects")
    meshes, cameras, file_lights = [], [], []
    for i, table in enumerate(objects):
        where = Where(path, f"[[objects]] #{i + 1}")
        if not isinstance(table, dict):
            raise where.error(f"expected a table, got {table!r}")
        check_keys(table, OBJECT_KEYS, where)
        if "mesh" not in table:
            raise where.error("missing key 'mesh' (path of the mesh file, relative to the scene file)")
        mesh_path = _relative(builder.base_dir, as_str(table["mesh"], where, "mesh"))
        mf = builder.mesh_file(mesh_path, where)
        matrix = object_matrix(table, where)
        if "material" in table:
            name = as_str(table["material"], where, "material")
            if name not in materials_table:
                import difflib

                near = difflib.get_close_matches(name, material_names, n=1, cutoff=0.5)
                hint = f" (did you mean {near[0]!r}?)" if near else ""
                known = ", ".join(material_names) or "none defined"
                raise where.error(f"no material {name!r}{hint}; materials: {known}", "material")
            fixed = builder.index[("scene", name)]

            def material_of_part(part, fixed=fixed):
                return fixed
        else:

            def material_of_part(part, mesh_path=mesh_path):
                return builder.file_material(mesh_path, part.material)

        label = as_str(table.get("name", os.path.basename(mesh_path)), where, "name")
        if "emission" in table:
            emission = as_color(table["emission"], where, "emission")
            base_of_part = material_of_part

            def material_of_part(part, base_of_part=base_of_part, emission=emission, label=label):
                return builder.with_emission(base_of_part(part), emission, label)

        meshes.append(builder.object_mesh(mf, matrix, material_of_part, label))
        for kw in mf.cameras:
            cameras.append(_transformed_camera(kw, matrix))
        for kw in mf.lights:
            file_lights.append(_transformed_light(kw, matrix))

    camera_where = Where(path, "[camera]")
    camera_table = doc.get("camera")
    if camera_table is None and cameras:
        camera = Camera(**cameras[0])
    else:
        resolution = (512, 512)
        if isinstance(camera_table, dict) and isinstance(camera_table.get("resolution"), list):
            r = camera_table["resolution"]
            if len(r) == 2 and all(isinstance(x, int) and x > 0 for x in r):
                resolution = tuple(r)
        framed = _needs_framing(camera_table)
        all_positions, framing = builder.cache.positions_and_framing(meshes, resolution, framed)
        camera = _camera(camera_table, camera_where, framing, all_positions)

    if "lights" in doc:
        if not isinstance(doc["lights"], list):
            raise top.error("expected [[lights]] tables", "lights")
        lights = tuple(_light(t, Where(path, f"[[lights]] #{i + 1}")) for i, t in enumerate(doc["lights"]))
    else:
        lights = tuple(Light(**kw) for kw in file_lights)

    render_table = doc.get("render", {})
    render_where = Where(path, "[render]")
    render = _render(render_table, render_where) if isinstance(render_table, dict) else None
    if render is None:
        raise top.error("expected a table", "render")
    if "background" in doc and "background" in render_table:
        raise render_where.error("background is given both at the top level and in [render]", "background")
    background = np.zeros(3)
    if "background" in doc:
        background = as_color(doc["background"], top, "background")
    elif "background" in render_table:
        background = as_color(render_table["background"], render_where, "background")

    builder.warn_skipped()
    return Scene(
        camera=camera,
        materials=tuple(builder.materials),
        meshes=tuple(meshes),
        lights=lights,
        render=render,
        background=background,
        path=path,
    )


def _transformed_camera(kw: dict, matrix: np.ndarray) -> dict:
    out = dict(kw)
    out["position"] = transform_points(matrix, np.asarray(kw["position"])[None])[0]
    out["look_at"] = transform_points(matrix, np.asarray(kw["look_at"])[None])[0]
    up = matrix[:3, :3] @ np.asarray(kw["up"], float)
    out["up"] = up / np.linalg.norm(up)
    return out


def _transformed_light(kw: dict, matrix: np.ndarray) -> dict:
    out = dict(kw)
    out["position"] = transform_points(matrix, np.asarray(kw["position"])[None])[0]
    d = matrix[:3, :3] @ np.asarray(kw["direction"], float)
    out["direction"] = d / np.linalg.norm(d)
    return out


__all__ = ["MeshCache", "load_scene", "schema"]
