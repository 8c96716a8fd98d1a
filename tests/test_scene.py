"""Scene layer: the TOML format, mesh files, transforms, normals, defaults and error messages."""

import base64
import json
import math
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

from shadelab.errors import ShadelabError
from shadelab.scene import load_scene, merge_meshes
from shadelab.scene.normals import face_geometry, weld_ids

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples" / "scenes"
DATA = Path(__file__).resolve().parent / "data"
SHARED = REPO.parent / "shared"

TRIANGLE_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def write_scene(folder: Path, toml: str, meshes: dict | None = None) -> Path:
    for name, text in (meshes or {}).items():
        (folder / name).write_text(text)
    path = folder / "scene.toml"
    path.write_text(toml)
    return path


def minimal(extra: str = "", obj_line: str = "", top: str = "") -> str:
    """A one-triangle scene; ``top`` holds top-level keys, ``extra`` more tables."""
    return (
        f'{top}\n[materials.m]\nbrdf = "lambert"\nalbedo = 0.5\n\n'
        f'[[objects]]\nmesh = "tri.obj"\nmaterial = "m"\n{obj_line}\n{extra}'
    )


# ---- the shared scenes ---------------------------------------------------------------------------


def test_examples_are_copies_of_the_shared_scenes():
    if not SHARED.is_dir():
        pytest.skip("../shared not present")
    for name in ("cornell-box", "bunny", "shading-modes"):
        assert (EXAMPLES / name / "scene.toml").read_bytes() == (
            SHARED / "scenes" / name / "scene.toml"
        ).read_bytes()


def test_cornell_box():
    scene = load_scene(EXAMPLES / "cornell-box" / "scene.toml")
    cam = scene.camera
    np.testing.assert_array_equal(cam.position, [0, 0, 3.9])
    np.testing.assert_array_equal(cam.look_at, [0, 0, 0])
    assert cam.fov_y == 39.3077 and cam.resolution == (256, 256) and cam.projection == "perspective"
    assert scene.lights == ()
    assert scene.render.integrator == "path" and scene.render.spp == 64 and scene.render.max_depth == 8
    names = [m.name for m in scene.materials]
    assert names[:3] == ["white", "red", "green"] and len(names) == 4
    assert scene.materials[1].brdf.name == "lambert"
    np.testing.assert_allclose(scene.materials[1].brdf.params["albedo"], [0.570068, 0.0430135, 0.0443706])
    light_material = scene.materials[3]
    np.testing.assert_array_equal(light_material.emission, [18.387, 13.9873, 6.75357])
    assert light_material.brdf.params == scene.materials[0].brdf.params
    assert [len(m.faces) for m in scene.meshes] == [2, 2, 2, 2, 2, 12, 12, 2]

    geo = merge_meshes(scene)
    assert geo.faces.shape == (36, 3) and geo.positions.shape == (5 * 4 + 2 * 24 + 4, 3)
    assert geo.records.shape[0] == 4 and geo.emission.shape == (4, 3)
    emissive = geo.emissive_faces
    assert emissive.tolist() == [34, 35]
    np.testing.assert_allclose(geo.face_normals[emissive], [[0, -1, 0]] * 2, atol=1e-12)  # faces down
    np.testing.assert_allclose(geo.face_area[emissive].sum(), 0.46 * 0.38, rtol=1e-12)
    # walls face into the box: the floor up, the back wall toward the camera
    np.testing.assert_allclose(geo.face_normals[0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(geo.face_normals[4], [0, 0, 1], atol=1e-12)
    # boxes keep their flat faces: welding does not round off hard edges
    for mesh in scene.meshes[5:7]:
        fn, _ = face_geometry(mesh.positions, mesh.faces)
        for k in range(3):
            np.testing.assert_allclose(mesh.normals[mesh.faces[:, k]], fn, atol=1e-12)


def test_bunny():
    scene = load_scene(EXAMPLES / "bunny" / "scene.toml")
    (mesh,) = scene.meshes
    assert mesh.faces.shape == (69451, 3) and mesh.uvs is None
    (clay,) = scene.materials
    assert clay.brdf.name == "blinn-phong"
    assert clay.brdf.params["exponent"] == 48.0 and clay.brdf.params["ka"] == [0.8, 0.45, 0.3]
    point, ambient = scene.lights
    assert point.kind == "point" and ambient.kind == "ambient"
    np.testing.assert_array_equal(point.position, [0.6, 0.9, 0.7])
    np.testing.assert_array_equal(point.value, [1.3, 1.3, 1.3])
    np.testing.assert_array_equal(ambient.value, [0.04, 0.04, 0.05])
    assert scene.camera.fov_y == 30.0 and scene.render.shading == "phong"
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-12)
    # smooth normals agree with the faces around them
    fn, _ = face_geometry(mesh.positions, mesh.faces)
    cos = np.einsum("ij,ij->i", mesh.normals[mesh.faces[:, 0]], fn)
    assert np.median(cos) > 0.95 and (cos > 0).mean() > 0.99


def test_shading_modes_sphere_keeps_file_normals():
    scene = load_scene(EXAMPLES / "shading-modes" / "scene.toml")
    (mesh,) = scene.meshes
    assert mesh.faces.shape == (224, 3) and mesh.positions.shape == (114, 3)
    # the file's own normals (vn i belongs to v i: faces are written "f i//i ..."), not recomputed ones
    lines = (EXAMPLES.parent / "data" / "meshes" / "sphere_114v.obj").read_text().splitlines()
    file_normals = np.array(
        [[float(x) for x in line.split()[1:]] for line in lines if line.startswith("vn ")]
    )
    np.testing.assert_allclose(
        mesh.normals, file_normals / np.linalg.norm(file_normals, axis=1)[:, None], atol=1e-12
    )
    radial = mesh.positions / np.linalg.norm(mesh.positions, axis=1)[:, None]
    assert np.einsum("ij,ij->i", mesh.normals, radial).min() > 0.99
    (plastic,) = scene.materials
    assert plastic.brdf.name == "phong" and plastic.brdf.params["ks"] == [0.6, 0.6, 0.6]
    sun, ambient = scene.lights
    np.testing.assert_allclose(sun.direction, -np.ones(3) / math.sqrt(3), atol=1e-15)
    np.testing.assert_array_equal(sun.value, [1, 1, 1])
    assert scene.render.shading == "gouraud" and scene.render.integrator == "raster"
    assert scene.camera.resolution == (400, 400)


# ---- transforms ----------------------------------------------------------------------------------


def test_translate_rotate_scale(tmp_path):
    path = write_scene(
        tmp_path,
        minimal(obj_line="scale = 2.0\nrotate = [0, 0, 90]\ntranslate = [1, 2, 3]"),
        {"tri.obj": TRIANGLE_OBJ},
    )
    (mesh,) = load_scene(path).meshes
    # scale 2, then 90 degrees about z (x -> y, y -> -x), then translate
    np.testing.assert_allclose(mesh.positions, [[1, 2, 3], [1, 4, 3], [-1, 2, 3]], atol=1e-12)
    np.testing.assert_allclose(mesh.normals, [[0, 0, 1]] * 3, atol=1e-12)


def test_axis_angle_and_matrix(tmp_path):
    toml = minimal(obj_line="rotate = { axis = [1, 0, 0], angle = 90 }")
    (mesh,) = load_scene(write_scene(tmp_path, toml, {"tri.obj": TRIANGLE_OBJ})).meshes
    np.testing.assert_allclose(mesh.positions[2], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(mesh.normals[0], [0, -1, 0], atol=1e-12)
    toml = minimal(obj_line="matrix = [[1, 0, 0, 5], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]")
    (mesh,) = load_scene(write_scene(tmp_path, toml)).meshes
    np.testing.assert_allclose(mesh.positions[1], [6, 0, 0])


def test_normals_use_inverse_transpose(tmp_path):
    # a plane tilted 45 degrees, stretched 3x along x: normals stay perpendicular to the surface
    tilted = "v 0 0 0\nv 1 0 -1\nv 0 1 0\nvn 0.70710678 0 0.70710678\nvn 0.70710678 0 0.70710678\n"
    tilted += "vn 0.70710678 0 0.70710678\nf 1//1 2//2 3//3\n"
    path = write_scene(tmp_path, minimal(obj_line="scale = [3, 1, 1]"), {"tri.obj": tilted})
    (mesh,) = load_scene(path).meshes
    fn, _ = face_geometry(mesh.positions, mesh.faces)
    np.testing.assert_allclose(mesh.normals, np.repeat(fn, 3, axis=0), atol=1e-8)
    np.testing.assert_allclose(fn[0], np.array([1, 0, 3]) / math.sqrt(10), atol=1e-12)


def test_mirroring_keeps_front_faces(tmp_path):
    path = write_scene(tmp_path, minimal(obj_line="scale = [-1, 1, 1]"), {"tri.obj": TRIANGLE_OBJ})
    (mesh,) = load_scene(path).meshes
    fn, _ = face_geometry(mesh.positions, mesh.faces)
    np.testing.assert_allclose(fn[0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(mesh.normals, [[0, 0, 1]] * 3, atol=1e-12)


# ---- lights, materials, camera, render keys -----------------------------------------------------------


def test_lights_camera_render_background(tmp_path):
    extra = """
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
projection = "orthographic"
ortho_height = 3.0
resolution = [320, 200]

[[lights]]
type = "spot"
position = [0, 2, 0]
direction = [0, -2, 0]
intensity = 7.0
inner_angle = 10
outer_angle = 20

[[lights]]
type = "ambient"
radiance = 0.1

[render]
integrator = "whitted"
spp = 4
max_depth = 3
seed = 7
shadows = true
cull_backfaces = true
rr_depth = 2
tonemap = "aces"
sampler = "independent"
"""
    scene = load_scene(
        write_scene(tmp_path, minimal(extra, top="background = [0.1, 0.2, 0.3]"), {"tri.obj": TRIANGLE_OBJ})
    )
    spot, ambient = scene.lights
    assert spot.kind == "spot" and spot.inner_angle == 10 and spot.outer_angle == 20
    np.testing.assert_array_equal(spot.direction, [0, -1, 0])
    np.testing.assert_array_equal(spot.value, [7, 7, 7])
    np.testing.assert_array_equal(ambient.value, [0.1] * 3)
    cam = scene.camera
    assert cam.projection == "orthographic" and cam.ortho_height == 3.0 and cam.resolution == (320, 200)
    np.testing.assert_array_equal(cam.up, [0, 1, 0])
    r = scene.render
    assert (r.integrator, r.spp, r.max_depth, r.seed, r.shadows, r.cull_backfaces, r.rr_depth, r.tonemap) == (
        "whitted",
        4,
        3,
        7,
        True,
        True,
        2,
        "aces",
    )
    assert r.sampler == "independent"
    bad_sampler = minimal('[render]\nsampler = "sobol"\n')
    expect_error(write_scene(tmp_path, bad_sampler), r"\[render\] sampler.*stratified.*independent")
    np.testing.assert_array_equal(scene.background, [0.1, 0.2, 0.3])
    in_render = minimal("[render]\nbackground = 0.5\n")
    np.testing.assert_array_equal(load_scene(write_scene(tmp_path, in_render)).background, [0.5] * 3)
    both = minimal("[render]\nbackground = 0.5\n", top="background = 1.0")
    expect_error(write_scene(tmp_path, both), r"\[render\] background: .*both")


def test_material_scene_keys_and_object_emission(tmp_path):
    from shadelab.image import save_image

    texture = np.zeros((2, 3, 3), np.float32)
    texture[0, :, 0] = 1.0  # top row red
    texture[1, :, 2] = 0.25
    save_image(tmp_path / "tex.png", texture)
    toml = """
[materials.glow]
brdf = "lambert"
albedo = [0.2, 0.3, 0.4]
emission = [1, 2, 3]
two_sided = true
albedo_texture = "tex.png"

[materials.plain]
brdf = "lambert"

[[objects]]
mesh = "tri.obj"
material = "glow"

[[objects]]
mesh = "tri.obj"
material = "plain"
emission = 5.0
name = "lamp"
"""
    scene = load_scene(write_scene(tmp_path, toml, {"tri.obj": TRIANGLE_OBJ}))
    glow, plain, lamp = scene.materials
    assert glow.two_sided and not plain.two_sided
    np.testing.assert_array_equal(glow.emission, [1, 2, 3])
    assert glow.texture.shape == (2, 3, 3) and glow.texture.dtype == np.float32
    np.testing.assert_allclose(glow.texture, texture, atol=1e-3)
    assert "emission" not in glow.brdf.params and "albedo_texture" not in glow.brdf.params
    assert lamp.name == "plain@lamp" and lamp.brdf is plain.brdf
    np.testing.assert_array_equal(lamp.emission, [5, 5, 5])
    assert scene.meshes[1].face_material.tolist() == [2] and scene.meshes[1].name == "lamp"
    geo = merge_meshes(scene)
    np.testing.assert_array_equal(geo.texture_table[:, :3], [[0, 3, 2], [-1, -1, -1], [-1, -1, -1]])
    assert (geo.texture_table[:, 3:] == -1).all()  # no metallic-roughness or normal textures
    np.testing.assert_allclose(geo.texels[0], texture[0, 0], atol=1e-3)  # row 0 = top, row-major
    np.testing.assert_allclose(geo.texels[3], texture[1, 0], atol=1e-3)
    assert geo.two_sided.tolist() == [True, False, False]
    assert geo.faces.tolist() == [[0, 1, 2], [3, 4, 5]]


def test_obj_mtl_materials(tmp_path):
    (tmp_path / "two.mtl").write_text(
        "newmtl red\nKd 0.8 0.1 0.1\nKs 0 0 0\n\n"
        "newmtl shiny\nKd 0.5 0.5 0.5\nKs 0.3 0.3 0.3\nNs 20\nKe 4 4 4\n"
    )
    obj = "mtllib two.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nusemtl red\nf 1 2 3\nusemtl shiny\nf 1 3 4\n"
    (tmp_path / "two.obj").write_text(obj)
    scene = load_scene(tmp_path / "two.obj")
    by_name = {m.name.split(":")[1]: m for m in scene.materials}
    assert by_name["red"].brdf.name == "lambert" and by_name["red"].brdf.params["albedo"] == [0.8, 0.1, 0.1]
    shiny = by_name["shiny"].brdf
    assert shiny.name == "phong" and shiny.params["ks"] == [0.3] * 3 and shiny.params["exponent"] == 20
    np.testing.assert_array_equal(by_name["shiny"].emission, [4, 4, 4])
    (mesh,) = scene.meshes
    assert sorted(mesh.face_material.tolist()) == [0, 1]  # one mesh, two materials
    # the same file from a scene without a material key keeps the file's materials
    toml = '[[objects]]\nmesh = "two.obj"\n'
    assert len(load_scene(write_scene(tmp_path, toml)).materials) == 2


def test_missing_mtl_gives_default_material():
    scene = load_scene(EXAMPLES.parent / "data" / "meshes" / "sphere_114v.obj")
    (material,) = scene.materials
    assert material.name == "default" and material.brdf.name == "lambert"


@pytest.mark.parametrize("ext", ["stl", "off", "ply"])
def test_other_mesh_formats(tmp_path, ext):
    import trimesh

    box = trimesh.creation.box(extents=(1, 2, 3))
    box.export(tmp_path / f"box.{ext}")
    (mesh,) = load_scene(tmp_path / f"box.{ext}").meshes
    assert len(mesh.faces) == 12
    np.testing.assert_allclose(np.ptp(mesh.positions, axis=0), [1, 2, 3])


def test_ply_bunny_with_extra_properties():
    (mesh,) = load_scene(DATA / "meshes" / "bun_zipper_res4.ply").meshes
    assert mesh.positions.shape == (453, 3) and mesh.faces.shape == (948, 3)


# ---- glTF ------------------------------------------------------------------------------------------


def test_gltf_box_material():
    scene = load_scene(DATA / "gltf" / "Box" / "Box.gltf")
    (material,) = scene.materials
    assert material.brdf.name == "metallic-roughness"
    p = material.brdf.params
    np.testing.assert_allclose(p["base_color"], [0.8, 0, 0], rtol=1e-6)
    assert p["metallic"] == 0.0 and p["roughness"] == 1.0
    assert not material.two_sided and material.texture is None
    (mesh,) = scene.meshes
    assert len(mesh.faces) == 12
    # the node matrix (a rotation about x) is applied; the cube stays a unit cube with flat normals
    np.testing.assert_allclose(np.ptp(mesh.positions, axis=0), [1, 1, 1], atol=1e-6)
    fn, _ = face_geometry(mesh.positions, mesh.faces)
    np.testing.assert_allclose(mesh.normals[mesh.faces[:, 0]], fn, atol=1e-6)


@pytest.mark.parametrize("path", ["BoxTextured/BoxTextured.glb", "BoxTextured/glTF/BoxTextured.gltf"])
def test_gltf_texture(path):
    scene = load_scene(DATA / "gltf" / path)
    (material,) = scene.materials
    assert material.texture is not None and material.texture.shape == (211, 211, 3)
    assert (
        material.texture.dtype == np.float32 and 0 <= material.texture.min() and material.texture.max() <= 1
    )
    (mesh,) = scene.meshes
    assert mesh.uvs is not None and mesh.uvs.shape == (len(mesh.positions), 2)
    assert merge_meshes(scene).has_uv.all()


def test_gltf_two_sided():
    (material,) = load_scene(DATA / "gltf" / "TwoSidedPlane" / "TwoSidedPlane.gltf").materials
    assert material.two_sided and material.texture is not None


def _gltf_with_camera_and_light(folder: Path) -> Path:
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32).tobytes()
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1, 2]}],
        "nodes": [
            {"mesh": 0},
            {"camera": 0, "translation": [0, 0, 4]},
            {
                "extensions": {"KHR_lights_punctual": {"light": 0}},
                "translation": [0, 3, 0],
                "rotation": [-math.sin(math.pi / 4), 0, 0, math.cos(math.pi / 4)],
            },
        ],
        "cameras": [
            {
                "type": "perspective",
                "perspective": {"yfov": math.radians(50), "aspectRatio": 2.0, "znear": 0.1, "zfar": 100},
            }
        ],
        "extensions": {
            "KHR_lights_punctual": {
                "lights": [
                    {
                        "type": "spot",
                        "color": [1, 0.5, 0.25],
                        "intensity": 8,
                        "spot": {"outerConeAngle": math.pi / 6},
                    }
                ]
            }
        },
        "extensionsUsed": ["KHR_lights_punctual"],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5126,
                "count": 3,
                "type": "VEC3",
                "min": [0, 0, 0],
                "max": [1, 1, 0],
            }
        ],
        "bufferViews": [{"buffer": 0, "byteLength": len(positions)}],
        "buffers": [
            {
                "byteLength": len(positions),
                "uri": "data:application/octet-stream;base64," + base64.b64encode(positions).decode(),
            }
        ],
    }
    path = folder / "lit.gltf"
    path.write_text(json.dumps(doc))
    return path


def test_gltf_camera_and_punctual_light(tmp_path):
    scene = load_scene(_gltf_with_camera_and_light(tmp_path))
    cam = scene.camera
    np.testing.assert_allclose(cam.position, [0, 0, 4])
    np.testing.assert_allclose(cam.look_at, [0, 0, 3])
    assert cam.fov_y == pytest.approx(50) and cam.resolution == (1024, 512) and cam.near == 0.1
    spot = next(light for light in scene.lights if light.kind == "spot")
    np.testing.assert_allclose(spot.position, [0, 3, 0])
    np.testing.assert_allclose(spot.direction, [0, -1, 0], atol=1e-12)  # -z rotated -90 degrees about x
    np.testing.assert_allclose(spot.value, [8, 4, 2])
    assert spot.inner_angle == 0 and spot.outer_angle == pytest.approx(30)
    assert {light.kind for light in scene.lights} == {"spot", "ambient"}
    (material,) = scene.materials
    assert material.name == "default"


def test_gltf_camera_in_toml_scene_is_transformed(tmp_path):
    _gltf_with_camera_and_light(tmp_path)
    scene = load_scene(write_scene(tmp_path, '[[objects]]\nmesh = "lit.gltf"\ntranslate = [10, 0, 0]\n'))
    np.testing.assert_allclose(scene.camera.position, [10, 0, 4])
    assert [light.kind for light in scene.lights] == ["spot"]


# ---- defaults --------------------------------------------------------------------------------------


@pytest.mark.parametrize("mesh", ["meshes/teapot.obj", "gltf/Box/Box.gltf", "meshes/bun_zipper_res4.ply"])
def test_mesh_without_toml_is_framed_as_seen_from_the_view_direction(mesh):
    from shadelab.scene.framing import MARGIN, VIEW_DIRECTION

    scene = load_scene(DATA / mesh)
    cam = scene.camera
    positions = np.concatenate([m.positions for m in scene.meshes])
    right, up, back = cam.basis()
    np.testing.assert_allclose(back, VIEW_DIRECTION, atol=1e-12)
    rel = positions - cam.position
    depth = -(rel @ back)
    w, h = cam.resolution
    tan_y = math.tan(math.radians(cam.fov_y) / 2)
    # screen coordinates of the vertices, -1 .. 1 across the view
    sx, sy = (rel @ right) / (depth * tan_y * w / h), (rel @ up) / (depth * tan_y)
    # the model fills 1 / MARGIN of the view in one dimension, and its extent is centred in both
    assert max(np.abs(sx).max(), np.abs(sy).max()) == pytest.approx(1 / MARGIN, rel=1e-9)
    assert sx.max() + sx.min() == pytest.approx(0.0, abs=1e-9)
    assert sy.max() + sy.min() == pytest.approx(0.0, abs=1e-9)
    assert cam.near < depth.min() and cam.far > depth.max()
    kinds = [light.kind for light in scene.lights]
    assert kinds == ["directional", "ambient"]
    assert scene.render.integrator == "raster" and scene.render.shading == "phong"


def test_the_framing_camera_is_the_same_with_the_hull_s_input_pruned(monkeypatch):
    import trimesh
    from scipy.spatial import ConvexHull

    from shadelab.scene import framing

    rng = np.random.default_rng(4)
    sphere = np.asarray(trimesh.creation.icosphere(subdivisions=5).vertices)
    clouds = [
        np.concatenate([m.positions for m in load_scene(DATA / "meshes/bun_zipper_res4.ply").meshes]),
        sphere * [1.0, 0.5, 2.0] + [3.0, 0.0, -1.0],
        rng.normal(size=(5000, 3)),
        np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0.5, 0.5, 0]] * 3),  # flat, repeated
    ]
    for cloud in clouds[:3]:  # no hull vertex is pruned
        a, b = cloud[:, 2] + 10.0, cloud[:, 0]
        kept = framing.outline_candidates(a, b)
        assert np.isin(ConvexHull(np.column_stack([a, b])).vertices, kept).all()
        assert len(kept) < len(a) / 2
    pruned = [framing.framing_camera(cloud) for cloud in clouds]
    monkeypatch.setattr(framing, "outline_candidates", lambda a, b: np.arange(len(a)))
    for cloud, camera in zip(clouds, pruned, strict=True):
        whole = framing.framing_camera(cloud)
        for key, value in whole.items():
            np.testing.assert_array_equal(camera[key], value, err_msg=key)


def test_toml_without_camera_frames_the_scene(tmp_path):
    path = write_scene(tmp_path, minimal(), {"tri.obj": TRIANGLE_OBJ})
    cam = load_scene(path).camera
    right, up, back = cam.basis()
    # the camera looks at the triangle's plane from in front, its view centred on the triangle
    assert cam.position[2] > 0 and abs(cam.look_at[2]) < 0.01
    assert np.linalg.norm(cam.look_at - [0.5, 0.5, 0]) < 0.05


# ---- normals ---------------------------------------------------------------------------------------


def test_teapot_welding_gives_seamless_normals():
    (mesh,) = load_scene(DATA / "meshes" / "teapot.obj").meshes
    ids = weld_ids(mesh.positions)
    assert len(mesh.positions) - (ids.max() + 1) == 403  # the duplicated seam vertices
    fn, _ = face_geometry(mesh.positions, mesh.faces)
    worst_smooth = 0.0
    for group in np.nonzero(np.bincount(ids) > 1)[0]:
        vertices = np.nonzero(ids == group)[0]
        around = np.isin(mesh.faces, vertices).any(axis=1)
        spread = fn[around] @ fn[around].T
        if spread.min() < math.cos(math.radians(60)):  # a real crease (the spout's tip): may differ
            continue
        angles = np.degrees(np.arccos(np.clip(mesh.normals[vertices] @ mesh.normals[vertices[0]], -1, 1)))
        worst_smooth = max(worst_smooth, angles.max())
    assert worst_smooth < 1e-5
    # without welding the seam would show: the duplicates' one-sided normals differ by many degrees
    from shadelab.scene.normals import corner_angles

    own = np.zeros_like(mesh.positions)
    np.add.at(
        own,
        mesh.faces.reshape(-1),
        np.repeat(fn, 3, axis=0) * corner_angles(mesh.positions, mesh.faces).reshape(-1, 1),
    )
    own /= np.linalg.norm(own, axis=1, keepdims=True)
    dup = np.nonzero(np.bincount(ids)[ids] > 1)[0]
    first = {}
    for v in dup:
        first.setdefault(ids[v], v)
    one_sided = max(np.degrees(np.arccos(np.clip(own[v] @ own[first[ids[v]]], -1, 1))) for v in dup)
    assert one_sided > 5


def test_angle_weighted_normal_closed_form():
    from shadelab.scene.normals import smooth_vertex_normals

    # corner of a cube cut by three faces: two triangles on z = 0 (total angle 90 deg at the origin),
    # one on x = 0 (45 deg at the origin): n ~ 90 (0, 0, 1) + 45 (1, 0, 0)
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, -1], [0, 1, -1]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3], [0, 4, 5]])
    n = smooth_vertex_normals(positions, faces, crease_degrees=180)
    expected = np.array([math.pi / 4, 0, math.pi / 2])
    np.testing.assert_allclose(n[0], expected / np.linalg.norm(expected), atol=1e-12)


# ---- bad input -----------------------------------------------------------------------------------


def expect_error(path, pattern):
    with pytest.raises(ShadelabError, match=pattern) as info:
        load_scene(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    return message


def test_toml_syntax_error_names_the_line(tmp_path):
    path = write_scene(tmp_path, "[camera]\nposition = [0, 0, 1]\nfov_y = = 3\n")
    expect_error(path, r"TOML syntax error: .*line 3")


@pytest.mark.parametrize(
    "toml, pattern",
    [
        (minimal("[camera]\nfovy = 30\n"), r"\[camera\]: unknown key 'fovy' \(did you mean 'fov_y'\?\)"),
        (
            minimal("", "materail = 'm'"),
            r"\[\[objects\]\] #1: unknown key 'materail' \(did you mean 'material'\?\)",
        ),
        (minimal("[render]\nsamples = 4\n"), r"\[render\]: unknown key 'samples'"),
        (
            minimal("[render]\nintegrator = 'pathh'\n"),
            r"\[render\] integrator: 'pathh' is not one of .*'path'",
        ),
        (minimal("[render]\nspp = 0\n"), r"\[render\] spp: expected an integer >= 1"),
        (minimal("[render]\nshadows = 1\n"), r"\[render\] shadows: expected true or false"),
        (
            minimal("[[lights]]\ntype = 'point'\nposition = [0, 1, 0]\nintensty = 3\n"),
            r"\[\[lights\]\] #1: unknown key 'intensty' \(did you mean 'intensity'\?\)",
        ),
        (
            minimal("[[lights]]\ntype = 'point'\nposition = [0, 1, 0]\n"),
            r"\[\[lights\]\] #1: .*missing 'intensity'",
        ),
        (minimal("[[lights]]\ntype = 'laser'\n"), r"\[\[lights\]\] #1 type: 'laser' is not one of"),
        (
            minimal(
                "[[lights]]\ntype = 'spot'\nposition = [0, 1, 0]\ndirection = [0, -1, 0]\nintensity = 1\n"
                "inner_angle = 40\nouter_angle = 20\n"
            ),
            r"outer_angle \(20.0\) must be >= inner_angle",
        ),
        (minimal("[camera]\nposition = [0, 0]\n"), r"\[camera\] position: expected a list of 3 numbers"),
        (minimal("[camera]\nfov_y = 'wide'\n"), r"\[camera\] fov_y: expected a number, got 'wide'"),
        (minimal("[camera]\nresolution = [640, -1]\n"), r"\[camera\] resolution: expected \[width, height\]"),
        (minimal("[camera]\nposition = [0, 0, 0]\nlook_at = [0, 0, 0]\n"), r"same point"),
        (minimal("", "scale = [1, 0, 1]"), r"\[\[objects\]\] #1 scale: the transform is singular"),
        (minimal("", "matrix = [1, 2, 3]"), r"\[\[objects\]\] #1 matrix: expected a 4x4 matrix"),
        (minimal("", "rotate = { axis = [0, 0, 1] }"), r"\[\[objects\]\] #1 rotate: expected \{axis"),
        (
            minimal("", "rotate = { axis = [0, 0, 1], angel = 3 }"),
            r"#1 rotate: unknown key 'angel' \(did you mean 'angle'",
        ),
        (minimal("", "emission = [1, -1, 0]"), r"\[\[objects\]\] #1 emission: expected finite non-negative"),
        (minimal(top="shading = 'phong'"), r"top level: unknown key 'shading'"),
        (minimal(top="background = [1, 2]"), r"top level background: expected a number or a list of 3"),
        ('[[objects]]\nmesh = "tri.obj"\nmaterial = "steel"\n', r"#1 material: no material 'steel'"),
        (
            '[materials.m]\nbrdf = "lambert"\n[[objects]]\nmesh = "tri.obj"\nmaterial = "n"\n',
            r"no material 'n'.*materials: m",
        ),
        ('[[objects]]\nmaterial = "m"\n', r"#1: missing key 'mesh'"),
        (
            '[materials.m]\nbrdf = "lambert"\ntwo_sided = "yes"\n',
            r"\[materials.m\] two_sided: expected true or false",
        ),
    ],
)
def test_bad_values(tmp_path, toml, pattern):
    path = write_scene(tmp_path, toml, {"tri.obj": TRIANGLE_OBJ})
    expect_error(path, pattern)


def test_brdf_errors_are_prefixed_with_the_material(tmp_path):
    path = write_scene(tmp_path, '[materials.clay]\nbrdf = "lambertian"\n')
    message = expect_error(path, r"\[materials.clay\]: ")
    assert message.startswith(f"{path}: [materials.clay]: ")
    path = write_scene(tmp_path, '[materials.clay]\nbrdf = "lambert"\nalbedo = 0.5\nroughness = 1\n')
    expect_error(path, r"\[materials.clay\]: .*roughness")


def test_missing_and_broken_files(tmp_path):
    path = write_scene(tmp_path, '[[objects]]\nmesh = "missing.obj"\n')
    expect_error(path, r"#1 mesh: mesh file '.*missing.obj' does not exist")
    path = write_scene(tmp_path, '[[objects]]\nmesh = "thing.xyz"\n', {"thing.xyz": "x"})
    expect_error(path, r"unknown mesh format '.xyz'")
    path = write_scene(tmp_path, minimal(), {"tri.obj": "v 0 0 0\nv 1 0 0\nv inf 1 0\nf 1 2 3\n"})
    expect_error(path, r"#1 mesh: .*1 vertices with NaN or infinite coordinates")
    (tmp_path / "bad.png").write_bytes(b"\x89PNG garbage")
    toml = '[materials.t]\nbrdf = "lambert"\nalbedo_texture = "bad.png"\n'
    expect_error(write_scene(tmp_path, toml), r"\[materials.t\] albedo_texture: cannot read texture")
    toml = '[materials.t]\nbrdf = "lambert"\nbase_color_texture = "nope.png"\n'
    expect_error(
        write_scene(tmp_path, toml), r"\[materials.t\] base_color_texture: texture file .* does not exist"
    )
    with pytest.raises(ShadelabError, match="no such scene"):
        load_scene(tmp_path / "nothing.toml")


def test_degenerate_faces_are_skipped_with_one_warning(tmp_path):
    obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\nf 1 1 3\n"
    toml = '[[objects]]\nmesh = "a.obj"\n[[objects]]\nmesh = "a.obj"\ntranslate = [0, 0, 1]\n'
    path = write_scene(tmp_path, toml, {"a.obj": obj})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load_scene(path)
    assert [len(m.faces) for m in scene.meshes] == [1, 1]
    messages = [str(w.message) for w in caught if "degenerate" in str(w.message)]
    assert len(messages) == 1 and "skipped 4 degenerate" in messages[0] and "a.obj" in messages[0]


def test_binary_glb_header_is_read():
    from shadelab.scene.gltf import read_gltf_json

    with open(DATA / "gltf" / "BoxTextured" / "BoxTextured.glb", "rb") as f:
        magic, version, _ = struct.unpack("<4sII", f.read(12))
    assert magic == b"glTF" and version == 2
    doc = read_gltf_json(str(DATA / "gltf" / "BoxTextured" / "BoxTextured.glb"))
    assert doc["asset"]["version"] == "2.0"


def test_a_camera_inside_the_scene_gets_clip_planes_of_its_own(tmp_path):
    import shutil

    box = tmp_path / "box"
    shutil.copytree(EXAMPLES / "cornell-box", box)
    text = (box / "scene.toml").read_text()
    text = text.replace("position = [0.0, 0.0, 3.9]", "position = [0.3, -0.2, 0.2]")
    (box / "inside.toml").write_text(text.replace("fov_y = 39.3077", "fov_y = 90"))
    cam = load_scene(box / "inside.toml").camera
    positions = np.concatenate([m.positions for m in load_scene(box / "inside.toml").meshes])
    # inside the box: nothing is nearer than the walls and boxes, 0.2 m and more away
    assert cam.near < 0.01 and cam.far > np.linalg.norm(positions - cam.position, axis=1).max()
    (box / "near.toml").write_text(text.replace("[camera]", "[camera]\nnear = 0.25"))
    assert load_scene(box / "near.toml").camera.near == 0.25  # an explicit near is honoured


def test_a_placed_camera_is_not_framed_and_an_orthographic_one_without_height_is(tmp_path, monkeypatch):
    """The framing camera (a 2D hull and a bisection over every vertex) is computed only where the
    [camera] table leaves a value that depends on the meshes to it: with position and look_at given,
    the camera is the table's, clip planes its own."""
    import shutil

    from shadelab.scene import framing, loader

    box = tmp_path / "box"
    shutil.copytree(EXAMPLES / "cornell-box", box)
    framed = load_scene(box / "scene.toml").camera
    text = (box / "scene.toml").read_text()
    (box / "ortho.toml").write_text(text.replace("[camera]", '[camera]\nprojection = "orthographic"'))
    expected_height = framing.framing_camera(
        np.concatenate([m.positions for m in load_scene(box / "scene.toml").meshes]), (256, 256)
    )["ortho_height"]

    def refused(*_args, **_kwargs):
        raise AssertionError("framed")

    monkeypatch.setattr(loader, "framing_camera", refused)
    scene = load_scene(box / "scene.toml")
    cam = scene.camera
    np.testing.assert_array_equal(cam.position, [0.0, 0.0, 3.9])  # the table's values
    np.testing.assert_array_equal(cam.look_at, [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(cam.up, [0.0, 1.0, 0.0])
    assert (cam.fov_y, cam.resolution) == (39.3077, (256, 256))
    positions = np.concatenate([m.positions for m in scene.meshes])
    assert (cam.near, cam.far) == framing.clip_planes(cam.position, positions)
    for name in ("position", "look_at", "up"):
        np.testing.assert_array_equal(getattr(cam, name), getattr(framed, name))
    with pytest.raises(AssertionError, match="framed"):
        load_scene(box / "ortho.toml")
    monkeypatch.undo()
    assert load_scene(box / "ortho.toml").camera.ortho_height == expected_height


def test_the_render_choice_names_are_one_list():
    from shadelab import api, commands
    from shadelab.image import TONEMAPS
    from shadelab.lab import state
    from shadelab.raster.shading import SHADING_MODES
    from shadelab.validate import RENDER_CHOICES

    assert tuple(SHADING_MODES) == RENDER_CHOICES["shading"] == commands.SHADINGS == state.SHADINGS
    assert tuple(TONEMAPS) == RENDER_CHOICES["tonemap"]
    assert api.INTEGRATORS == commands.INTEGRATORS == state.INTEGRATORS == RENDER_CHOICES["integrator"]


def test_face_geometry_equals_its_numpy_reference_bit_for_bit():
    """The one-pass normals and areas against the NumPy reference, over scales from 1e-8 to 1e3 m and
    with degenerate faces (a repeated corner: zero normal, zero area)."""
    from shadelab.scene.normals import face_geometry, face_geometry_reference

    rng = np.random.default_rng(8)
    positions = rng.normal(size=(500, 3)) * 10 ** rng.uniform(-8, 3, (500, 1))
    faces = rng.integers(0, 500, (5000, 3))
    faces[:50, 1] = faces[:50, 0]
    normals, areas = face_geometry(positions, faces)
    expected_normals, expected_areas = face_geometry_reference(positions, faces)
    np.testing.assert_array_equal(normals, expected_normals)
    np.testing.assert_array_equal(areas, expected_areas)
    assert (areas[:50] == 0).all() and (normals[:50] == 0).all()


def test_the_bounding_box_and_mesh_size_are_the_row_reductions():
    from shadelab.scene.normals import bounding_box, mesh_size

    points = np.random.default_rng(8).normal(size=(5000, 3)) * [1.0, 3.0, 0.5]
    lo, hi = bounding_box(points)
    np.testing.assert_array_equal(lo, points.min(axis=0))
    np.testing.assert_array_equal(hi, points.max(axis=0))
    assert mesh_size(points) == np.ptp(points, axis=0).max() and mesh_size(points[:0]) == 0.0
