"""Hostile input: a corpus of bad scene files, mesh files, arguments and API calls, each with the one
message class it must produce.

Classes (the helper each case calls):

* ``refused_by_cli``: exit code 2, one stderr line ``shadelab: error: ...`` naming the file, key or
  option, no traceback, and (unless said otherwise) refused before the "rendering" line.
* ``refused_by_api``: :class:`~shadelab.errors.ShadelabError` from the Python API, naming the parameter.
* ``renders``: exit code 0 and an image written (inputs that are valid though unusual).
* ``finite`` / explicit asserts: the BRDF API returns finite, in-range values at its edges.
* ``interrupted``: Ctrl-C (a real SIGINT to a real ``shadelab render``): exit 130, one stderr line, no
  traceback, the output file that was there before byte-for-byte untouched.
"""

from __future__ import annotations

import base64
import json
import os
import re
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

import shadelab
from shadelab.api import with_overrides
from shadelab.brdf import from_spec
from shadelab.cli import main
from shadelab.compilation import FIRST_RUN_MESSAGE
from shadelab.errors import ShadelabError
from shadelab.scene import load_scene

TRIANGLE_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
SMALL = ("--width", "8", "--height", "8")

CASES: list = []


def case(item: int):
    """Register a corpus case of category ``item`` (1-7: the numbered sections of this file)."""

    def register(fn):
        CASES.append(pytest.param(fn, id=f"{item}-{fn.__name__}"))
        return fn

    return register


@contextmanager
def deadline(seconds: float):
    """Raise TimeoutError in the main thread after ``seconds`` (a hang is a failed case, not a stuck run)."""

    def expire(signum, frame):
        raise TimeoutError(f"no answer within {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def write_scene(folder: Path, body: str, meshes: dict | None = None, name: str = "scene.toml") -> Path:
    """A TOML scene in ``folder`` with ``meshes`` (file name -> text or bytes) beside it."""
    for mesh_name, data in (meshes or {"tri.obj": TRIANGLE_OBJ}).items():
        target = folder / mesh_name
        target.write_bytes(data) if isinstance(data, bytes) else target.write_text(data)
    path = folder / name
    path.write_text(body)
    return path


def one_triangle(folder: Path, material: str = 'brdf = "lambert"', obj_keys: str = "") -> Path:
    return write_scene(
        folder, f'[materials.m]\n{material}\n\n[[objects]]\nmesh = "tri.obj"\nmaterial = "m"\n{obj_keys}\n'
    )


def without_folder(line: str) -> str:
    """``line`` with the test's folder (the working directory, named after the case) replaced by TMP, so
    that the patterns test the message, not the case's name."""
    for folder in {os.getcwd(), os.path.realpath(os.getcwd())}:
        line = line.replace(folder, "TMP")
    return line


def cli(capsys, *argv, seconds: float = 600.0) -> tuple[int, str, str]:
    with deadline(seconds):
        rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def refused_by_cli(capsys, argv, *patterns, before_render: bool = True, seconds: float = 600.0) -> str:
    """Exit 2 with one line ``shadelab: error: ...`` matching every regex of ``patterns`` (within
    ``seconds``: a hang fails the case)."""
    rc, out, err = cli(capsys, *argv, seconds=seconds)
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("shadelab: error: "), (rc, err)
    for pattern in patterns:
        assert re.search(pattern, without_folder(lines[0])), (pattern, lines[0])
    if before_render:
        assert "rendering" not in out, out
    return lines[0]


def refused_by_api(call, *patterns) -> str:
    """``call()`` raises ShadelabError (one line) matching every regex of ``patterns``."""
    with deadline(600.0), pytest.raises(ShadelabError) as info:
        call()
    message = str(info.value)
    assert "\n" not in message
    for pattern in patterns:
        assert re.search(pattern, without_folder(message)), (pattern, message)
    return message


def renders(capsys, argv) -> None:
    rc, out, err = cli(capsys, *argv, seconds=900.0)  # the first render may compile the kernels
    assert rc == 0, err
    output = Path(argv[argv.index("-o") + 1])
    assert output.is_file() and output.stat().st_size > 0


def finite(*arrays) -> None:
    for a in arrays:
        assert np.all(np.isfinite(a)), a[~np.isfinite(a)][:5]


def render_args(scene: Path, tmp_path: Path, *more, output: str = "out.npy") -> list:
    return ["render", scene, "-o", tmp_path / output, *SMALL, *more]


def gltf_doc(camera: dict | None = None, light: dict | None = None, buffer_bytes: int | None = None) -> dict:
    """A one-triangle glTF document, optionally with one camera, one KHR_lights_punctual light, or a
    buffer holding only ``buffer_bytes`` of the 36 bytes its accessor needs."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32).tobytes()
    data = positions if buffer_bytes is None else positions[:buffer_bytes]
    nodes = [{"mesh": 0}]
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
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
        "bufferViews": [{"buffer": 0, "byteLength": len(data)}],
        "buffers": [
            {
                "byteLength": len(data),
                "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode(),
            }
        ],
    }
    if camera is not None:
        nodes.append({"camera": 0, "translation": [0.3, 0.3, 4]})
        doc["cameras"] = [camera]
    if light is not None:
        nodes.append({"extensions": {"KHR_lights_punctual": {"light": 0}}, "translation": [0, 0, 3]})
        doc["extensions"] = {"KHR_lights_punctual": {"lights": [light]}}
        doc["extensionsUsed"] = ["KHR_lights_punctual"]
    doc["nodes"] = nodes
    doc["scenes"] = [{"nodes": list(range(len(nodes)))}]
    return doc


def write_gltf(folder: Path, doc: dict, name: str = "model.gltf") -> Path:
    path = folder / name
    path.write_text(json.dumps(doc))
    return path


# ---- 2. tracebacks instead of exit 2 ---------------------------------------------------------------


@case(2)
def toml_brdf_is_a_list(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path, 'brdf = ["phong"]')
    refused_by_cli(capsys, render_args(scene, tmp_path), r"scene\.toml", r"brdf", r"expected a (name|string)")


@case(2)
def toml_distribution_is_a_list(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path, 'brdf = "microfacet"\ndistribution = ["ggx"]')
    refused_by_cli(capsys, render_args(scene, tmp_path), r"scene\.toml", r"distribution")


@case(2)
def toml_fresnel_type_is_a_table(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path, 'brdf = "microfacet"\nfresnel = {type = {a = 1}}')
    refused_by_cli(capsys, render_args(scene, tmp_path), r"scene\.toml", r"fresnel\.type")


@case(2)
def cli_brdf_json_with_a_list_name(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    refused_by_cli(capsys, render_args(scene, tmp_path, "--brdf", '{"brdf": ["lambert"]}'), r"brdf")


@case(2)
def path_trace_a_scene_without_objects(tmp_path, monkeypatch, capsys):
    scene = write_scene(tmp_path, '[render]\nintegrator = "path"\n', meshes={})
    refused_by_cli(capsys, render_args(scene, tmp_path), r"scene\.toml", r"no (objects|triangles)")


@case(2)
def path_trace_only_degenerate_triangles(tmp_path, monkeypatch, capsys):
    flat = "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n"
    scene = write_scene(tmp_path, '[[objects]]\nmesh = "flat.obj"\n', meshes={"flat.obj": flat})
    with pytest.warns(UserWarning, match="degenerate"):
        refused_by_cli(
            capsys,
            render_args(scene, tmp_path, "--integrator", "path"),
            r"flat\.obj|scene\.toml",
            r"triangle",
        )


@case(2)
def path_trace_40000_squared(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    argv = ["render", scene, "-o", tmp_path / "out.npy", "--integrator", "path"]
    refused_by_cli(capsys, argv + ["--width", "40000", "--height", "40000"], r"40000x40000", r"GiB")


@case(2)
def path_trace_100000_squared(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    argv = ["render", scene, "-o", tmp_path / "out.npy", "--integrator", "whitted"]
    refused_by_cli(capsys, argv + ["--width", "100000", "--height", "100000"], r"100000x100000", r"GiB")


@case(2)
def vertices_near_1e300(tmp_path, monkeypatch, capsys):
    huge = "v 0 0 0\nv 1e300 0 0\nv 0 1e300 0\nf 1 2 3\n"
    scene = write_scene(tmp_path, '[[objects]]\nmesh = "huge.obj"\n', meshes={"huge.obj": huge})
    refused_by_cli(capsys, render_args(scene, tmp_path), r"huge\.obj", r"coordinate|vert")


@case(2)
def scale_near_1e300(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path, obj_keys="scale = 1e300")
    refused_by_cli(capsys, render_args(scene, tmp_path), r"scene\.toml", r"scale")


@case(2)
def toml_nested_100000_deep(tmp_path, monkeypatch, capsys):
    scene = tmp_path / "deep.toml"
    scene.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    refused_by_cli(capsys, render_args(scene, tmp_path), r"deep\.toml", r"nest|deep")


@case(2)
def spp_10_to_the_23(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    refused_by_cli(capsys, render_args(scene, tmp_path, "--spp", str(10**23)), r"--spp|spp")


@case(2)
def api_spp_10_to_the_23(tmp_path, monkeypatch, capsys):
    scene = load_scene(one_triangle(tmp_path))
    refused_by_api(lambda: shadelab.render(scene, spp=10**23, resolution=(8, 8)), r"spp")


# ---- 3. sizes checked before the work starts ---------------------------------------------------------


@case(3)
def raster_spp_4e18_does_not_hang(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    argv = render_args(scene, tmp_path, "--spp", "4000000000000000000")
    refused_by_cli(capsys, argv, r"spp", r"GiB|at most", seconds=60.0)


@case(3)
def path_spp_4e18(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    argv = render_args(scene, tmp_path, "--spp", "4000000000000000000", "--integrator", "path")
    refused_by_cli(capsys, argv, r"spp")


@case(3)
def max_depth_10_to_the_30(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    argv = render_args(scene, tmp_path, "--max-depth", str(10**30), "--integrator", "path")
    refused_by_cli(capsys, argv, r"max.depth")


@case(3)
def raster_100000_squared(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    argv = ["render", scene, "-o", tmp_path / "out.npy", "--width", "100000", "--height", "100000"]
    refused_by_cli(capsys, argv, r"100000x100000", r"GiB")


@case(3)
def triangles_beyond_the_memory(tmp_path, monkeypatch, capsys):
    from shadelab import validate as limits

    monkeypatch.setattr(limits, "available_memory", lambda: 2_000)
    scene = one_triangle(tmp_path)
    argv = render_args(scene, tmp_path, "--integrator", "path")
    refused_by_cli(capsys, argv, r"1 triangles|triangle", r"GiB|MiB|kB|bytes")


@case(3)
def api_resolution_too_large(tmp_path, monkeypatch, capsys):
    scene = load_scene(one_triangle(tmp_path))
    refused_by_api(lambda: shadelab.render(scene, resolution=(40000, 40000), integrator="path"), r"GiB")


# ---- 4. everything about the output checked first ----------------------------------------------------


@case(4)
def tonemap_in_capitals(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    refused_by_cli(capsys, render_args(scene, tmp_path, "--tonemap", "Reinhard", output="o.png"), r"tonemap")


@case(4)
def output_name_of_250_characters(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    argv = render_args(scene, tmp_path, output="a" * 246 + ".png")
    refused_by_cli(capsys, argv, r"-o", r"name|long")


@case(4)
def output_unknown_format(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    refused_by_cli(capsys, render_args(scene, tmp_path, output="out.jpg"), r"-o", r"\.jpg")


@case(4)
def output_folder_missing(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    refused_by_cli(capsys, render_args(scene, tmp_path, output="missing/out.png"), r"-o", r"does not exist")


@case(4)
def output_is_a_folder(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    (tmp_path / "dir.png").mkdir()
    refused_by_cli(capsys, render_args(scene, tmp_path, output="dir.png"), r"-o", r"folder")


@case(4)
def output_folder_not_writable(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    argv = ["render", scene, "-o", "/proc/shadelab-out.png", *SMALL]
    refused_by_cli(capsys, argv, r"-o", r"writ|permi|cannot")


@case(4)
def api_tonemap_in_capitals(tmp_path, monkeypatch, capsys):
    scene = load_scene(one_triangle(tmp_path))
    refused_by_api(lambda: with_overrides(scene, tonemap="Reinhard"), r"tonemap", r"reinhard")


# ---- 5. accepted though invalid ----------------------------------------------------------------------


@case(5)
def max_depth_zero(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    refused_by_cli(
        capsys, render_args(scene, tmp_path, "--max-depth", "0", "--integrator", "path"), r"max.depth"
    )


@case(5)
def max_depth_minus_one(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    refused_by_cli(capsys, render_args(scene, tmp_path, "--max-depth", "-1"), r"max.depth")


@case(5)
def seed_minus_five(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    refused_by_cli(capsys, render_args(scene, tmp_path, "--seed", "-5"), r"seed")


@case(5)
def seed_above_2_to_the_48(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path)
    refused_by_cli(
        capsys, render_args(scene, tmp_path, "--seed", str(2**48 + 5)), r"seed", r"2\^48|281474976710655"
    )


@case(5)
def api_seed_minus_five(tmp_path, monkeypatch, capsys):
    scene = load_scene(one_triangle(tmp_path))
    refused_by_api(lambda: with_overrides(scene, seed=-5), r"seed")


@case(5)
def api_width_zero_and_fractional(tmp_path, monkeypatch, capsys):
    scene = load_scene(one_triangle(tmp_path))
    refused_by_api(lambda: with_overrides(scene, width=0), r"width")
    refused_by_api(lambda: with_overrides(scene, height=2.5), r"height")
    refused_by_api(lambda: with_overrides(scene, spp="4"), r"spp")


@case(5)
def mtl_emission_negative_and_nan(tmp_path, monkeypatch, capsys):
    obj = "mtllib lamp.mtl\nusemtl lamp\n" + TRIANGLE_OBJ
    mtl = "newmtl lamp\nKd 0.5 0.5 0.5\nKe -5 nan 1\n"
    scene = write_scene(
        tmp_path, '[[objects]]\nmesh = "lamp.obj"\n', meshes={"lamp.obj": obj, "lamp.mtl": mtl}
    )
    refused_by_cli(capsys, render_args(scene, tmp_path), r"lamp\.(obj|mtl)", r"Ke|emission")


@case(5)
def gltf_light_of_negative_intensity(tmp_path, monkeypatch, capsys):
    path = write_gltf(tmp_path, gltf_doc(light={"type": "point", "intensity": -5}))
    refused_by_cli(capsys, render_args(path, tmp_path), r"model\.gltf", r"intensity")


@case(5)
def kd_given_as_a_string(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path, 'brdf = "phong"\nkd = "0.5"')
    refused_by_cli(capsys, render_args(scene, tmp_path), r"scene\.toml", r"kd")


@case(5)
def api_albedo_given_as_a_string(tmp_path, monkeypatch, capsys):
    refused_by_api(lambda: from_spec({"brdf": "lambert", "albedo": "0.5"}), r"albedo")


@case(5)
def camera_at_1e308(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path, obj_keys="\n[camera]\nposition = [1e308, 0, 0]\nlook_at = [0, 0, 0]")
    refused_by_cli(capsys, render_args(scene, tmp_path), r"scene\.toml", r"position")


@case(5)
def empty_scene_file(tmp_path, monkeypatch, capsys):
    scene = write_scene(tmp_path, "", meshes={})
    refused_by_cli(capsys, render_args(scene, tmp_path), r"scene\.toml", r"no objects")


# ---- 6. wrongly refused or misreported ---------------------------------------------------------------


@case(6)
def scale_1e_minus_5_renders(tmp_path, monkeypatch, capsys):
    scene = one_triangle(tmp_path, obj_keys="scale = 1e-5")
    renders(capsys, render_args(scene, tmp_path))


@case(6)
def binary_obj(tmp_path, monkeypatch, capsys):
    junk = bytes(np.random.default_rng(1).integers(0, 256, 4096, dtype=np.uint8))
    scene = write_scene(tmp_path, '[[objects]]\nmesh = "junk.obj"\n', meshes={"junk.obj": junk})
    line = refused_by_cli(capsys, render_args(scene, tmp_path), r"junk\.obj")
    assert "charset_normalizer" not in line and "No module" not in line


@case(6)
def binary_stl(tmp_path, monkeypatch, capsys):
    junk = bytes(np.random.default_rng(2).integers(0, 256, 4096, dtype=np.uint8))
    (tmp_path / "junk.stl").write_bytes(junk)
    line = refused_by_cli(capsys, render_args(tmp_path / "junk.stl", tmp_path), r"junk\.stl")
    assert "charset_normalizer" not in line and "No module" not in line


@case(6)
def gltf_short_buffer(tmp_path, monkeypatch, capsys):
    path = write_gltf(tmp_path, gltf_doc(buffer_bytes=20))
    line = refused_by_cli(capsys, render_args(path, tmp_path), r"model\.gltf", r"buffer|bytes|short")
    assert "AssertionError" not in line


@case(6)
def mesh_symlink_loop(tmp_path, monkeypatch, capsys):
    os.symlink(tmp_path / "a.obj", tmp_path / "b.obj")
    os.symlink(tmp_path / "b.obj", tmp_path / "a.obj")
    scene = write_scene(tmp_path, '[[objects]]\nmesh = "a.obj"\n', meshes={})
    refused_by_cli(capsys, render_args(scene, tmp_path), r"a\.obj", r"symbolic link|symlink")


@case(6)
def mesh_is_a_fifo(tmp_path, monkeypatch, capsys):
    os.mkfifo(tmp_path / "pipe.obj")
    scene = write_scene(tmp_path, '[[objects]]\nmesh = "pipe.obj"\n', meshes={})
    refused_by_cli(capsys, render_args(scene, tmp_path), r"pipe\.obj", r"not a regular file")


@case(6)
def mesh_is_a_device(tmp_path, monkeypatch, capsys):
    os.symlink("/dev/null", tmp_path / "null.obj")
    scene = write_scene(tmp_path, '[[objects]]\nmesh = "null.obj"\n', meshes={})
    refused_by_cli(capsys, render_args(scene, tmp_path), r"null\.obj", r"not a regular file")


@case(6)
def mesh_is_a_folder(tmp_path, monkeypatch, capsys):
    (tmp_path / "dir.obj").mkdir()
    scene = write_scene(tmp_path, '[[objects]]\nmesh = "dir.obj"\n', meshes={})
    refused_by_cli(capsys, render_args(scene, tmp_path), r"dir\.obj", r"folder|directory")


@case(6)
def scene_is_a_folder(tmp_path, monkeypatch, capsys):
    (tmp_path / "dir.toml").mkdir()
    refused_by_cli(capsys, render_args(tmp_path / "dir.toml", tmp_path), r"dir\.toml", r"folder|directory")


@case(6)
def gltf_camera_with_a_string_fov(tmp_path, monkeypatch, capsys):
    doc = gltf_doc(camera={"type": "perspective", "perspective": {"yfov": "x", "znear": 0.1}})
    refused_by_cli(capsys, render_args(write_gltf(tmp_path, doc), tmp_path), r"model\.gltf", r"yfov")


@case(6)
def gltf_camera_of_zero_fov(tmp_path, monkeypatch, capsys):
    doc = gltf_doc(camera={"type": "perspective", "perspective": {"yfov": 0, "znear": 0.1}})
    refused_by_cli(capsys, render_args(write_gltf(tmp_path, doc), tmp_path), r"model\.gltf", r"yfov|fov")


@case(6)
def gltf_camera_far_before_near(tmp_path, monkeypatch, capsys):
    doc = gltf_doc(camera={"type": "perspective", "perspective": {"yfov": 1, "znear": 10, "zfar": 1}})
    refused_by_cli(capsys, render_args(write_gltf(tmp_path, doc), tmp_path), r"model\.gltf", r"zfar|far")


# ---- 7. the BRDF API's edges -------------------------------------------------------------------------

SAMPLED = {
    "lambert": {"brdf": "lambert"},
    "phong": {"brdf": "phong", "exponent": 50},
    "blinn-phong": {"brdf": "blinn-phong", "exponent": 50},
    "ggx": {"brdf": "microfacet", "distribution": "ggx", "alpha": 0.3},
    "beckmann": {"brdf": "microfacet", "distribution": "beckmann", "alpha": 0.3},
    "microfacet-blinn-phong": {"brdf": "microfacet", "distribution": "blinn-phong", "alpha": 0.3},
    "anisotropic": {"brdf": "microfacet", "alpha_u": 0.1, "alpha_v": 0.5},
    "plastic": {"brdf": "plastic"},
    "metallic-roughness": {"brdf": "metallic-roughness", "metallic": 0.5},
    "mirror": {"brdf": "mirror"},
    "glass": {"brdf": "dielectric"},
}


@case(7)
def u_equal_to_one(tmp_path, monkeypatch, capsys):
    rng = np.random.default_rng(3)
    wo = rng.normal(size=(64, 3))
    wo[:, 2] = np.abs(wo[:, 2]) + 0.05
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    edges = np.array([[1.0, 1.0], [1.0, 0.5], [0.5, 1.0], [1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    u = edges[np.arange(64) % len(edges)]
    for name, spec in SAMPLED.items():
        wi, weight, pdf = from_spec(spec).sample(wo, u)
        assert np.all(np.isfinite(wi)) and np.all(np.isfinite(weight)) and np.all(np.isfinite(pdf)), name


@case(7)
def non_unit_directions_are_normalised(tmp_path, monkeypatch, capsys):
    wi = np.array([[0.3, 0.2, 0.9]]) / np.linalg.norm([0.3, 0.2, 0.9])
    wo = np.array([[-0.5, 0.1, 0.8]]) / np.linalg.norm([-0.5, 0.1, 0.8])
    for name, spec in SAMPLED.items():
        brdf = from_spec(spec)
        np.testing.assert_allclose(brdf.eval(3.0 * wi, 0.5 * wo), brdf.eval(wi, wo), rtol=1e-12, err_msg=name)
        np.testing.assert_allclose(brdf.pdf(2.0 * wo, 7.0 * wi), brdf.pdf(wo, wi), rtol=1e-12, err_msg=name)
        np.testing.assert_allclose(
            brdf.sample(4.0 * wo, [[0.3, 0.6]])[0], brdf.sample(wo, [[0.3, 0.6]])[0], rtol=1e-12, err_msg=name
        )


@case(7)
def zero_and_non_finite_directions_are_refused(tmp_path, monkeypatch, capsys):
    brdf = from_spec("ggx")
    good = np.array([[0.0, 0.0, 1.0]])
    refused_by_api(lambda: brdf.eval(np.zeros((1, 3)), good), r"wi", r"zero|length")
    refused_by_api(lambda: brdf.eval(good, [[np.nan, 0.0, 1.0]]), r"wo", r"finite")
    refused_by_api(lambda: brdf.sample([[0.0, 0.0, np.inf]], [[0.5, 0.5]]), r"wo", r"finite")
    refused_by_api(lambda: brdf.sample(good, [[0.5, 1.5]]), r"\bu\b", r"\[0, 1\]")


@case(7)
def conductor_of_eta_one_is_never_negative(tmp_path, monkeypatch, capsys):
    brdf = from_spec(
        {"brdf": "microfacet", "alpha": 0.3, "fresnel": {"type": "conductor", "eta": 1.0, "k": 0.0}}
    )
    mu = np.linspace(0.0, 1.0, 2001)
    wi = np.stack([np.sqrt(1 - mu**2), np.zeros_like(mu), mu], axis=1)
    wo = wi * [-1.0, 1.0, 1.0]
    assert brdf.eval(wi, wo).min() >= 0.0
    assert brdf.eval(wi.astype(np.float32), wo.astype(np.float32)).min() >= 0.0
    from shadelab.brdf.fresnel import conductor

    assert min(conductor(float(c), 1.0, 0.0) for c in mu) >= 0.0


@case(7)
def beckmann_with_subnormal_wo_z(tmp_path, monkeypatch, capsys):
    brdf = from_spec({"brdf": "microfacet", "distribution": "beckmann", "alpha": 0.3})
    wo = np.array([[1.0, 0.0, 5e-324], [0.0, 1.0, 1e-310], [0.6, 0.8, 2e-320]])
    wi, weight, pdf = brdf.sample(wo, [[0.3, 0.7]] * 3)
    finite(wi, weight, pdf)


@case(7)
def blinn_phong_pdf_with_subnormal_wo_z(tmp_path, monkeypatch, capsys):
    wo = np.array([[1.0, 0.0, 5e-324]])
    wi = np.array([[0.0, 0.0, 1.0]])
    for spec in ({"brdf": "blinn-phong", "exponent": 50}, SAMPLED["microfacet-blinn-phong"], SAMPLED["ggx"]):
        brdf = from_spec(spec)
        finite(brdf.pdf(wo, wi), brdf.pdf(wi, wo), brdf.eval(wi, wo), *brdf.sample(wo, [[0.2, 0.9]]))


@case(7)
def anisotropic_alpha_with_one_axis_below_the_mirror_limit(tmp_path, monkeypatch, capsys):
    for alpha_u in (1e-4, 1e-3):
        brdf = from_spec({"brdf": "microfacet", "alpha_u": alpha_u, "alpha_v": 1.0})
        assert not brdf.is_delta, alpha_u
        wi = np.array([[0.0, 0.6, 0.8]])
        wo = np.array([[0.0, -0.6, 0.8]])
        assert brdf.eval(wi, wo).max() > 0.0
    assert from_spec({"brdf": "microfacet", "alpha_u": 1e-4, "alpha_v": 1e-4}).is_delta


@case(7)
def exponent_10_to_the_400(tmp_path, monkeypatch, capsys):
    refused_by_api(lambda: from_spec({"brdf": "phong", "exponent": 10**400}), r"exponent")


@case(7)
def conductor_file_is_a_number(tmp_path, monkeypatch, capsys):
    spec = {"brdf": "microfacet", "fresnel": {"type": "conductor", "file": 5}}
    refused_by_api(lambda: from_spec(spec), r"fresnel\.file|file")


@case(7)
def unhashable_names_in_the_api(tmp_path, monkeypatch, capsys):
    refused_by_api(lambda: from_spec({"brdf": ["phong"]}), r"brdf")
    refused_by_api(lambda: from_spec({"brdf": "microfacet", "distribution": ["ggx"]}), r"distribution")
    refused_by_api(lambda: from_spec({"brdf": "microfacet", "shadowing": {"a": 1}}), r"shadowing")
    refused_by_api(lambda: from_spec({"brdf": "microfacet", "fresnel": {"type": {"a": 1}}}), r"fresnel\.type")
    refused_by_api(lambda: from_spec({"brdf": "dielectric", "eta": ["water"]}), r"eta")


@case(7)
def complex_object_and_none_arrays_are_refused(tmp_path, monkeypatch, capsys):
    brdf = from_spec("ggx")
    good = np.array([[0.0, 0.0, 1.0]])
    refused_by_api(lambda: brdf.eval(good.astype(complex), good), r"wi", r"real|complex")
    refused_by_api(
        lambda: brdf.eval(good, np.array([[0.0, 0.0, 1.0]], dtype=object)), r"wo", r"number|object"
    )
    refused_by_api(lambda: brdf.pdf(None, good), r"wo")
    refused_by_api(lambda: brdf.sample(good, np.array([[0.5, 0.5j]])), r"\bu\b")


@pytest.mark.parametrize("run", CASES)
def test_corpus(run, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    run(tmp_path, monkeypatch, capsys)


# ---- 1. Ctrl-C: a real SIGINT to a real shadelab render ----------------------------------------------

SHADELAB = Path(sys.executable).with_name("shadelab")
COMPILE_NOTICES = (f"shadelab: {FIRST_RUN_MESSAGE}", "shadelab: compiled ")  # first run only, not errors
OLD_BYTES = b"the user's previous render\n"


def _big_obj(path: Path, n: int = 300) -> None:
    """An (n x n)-vertex grid of 2 (n-1)^2 triangles: a mesh that takes a while to read."""
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    v = np.stack([i.ravel() / n, j.ravel() / n, np.zeros(n * n)], axis=1)
    a = (i[:-1, :-1] * n + j[:-1, :-1]).ravel() + 1
    faces = np.concatenate([np.stack([a, a + n, a + 1], 1), np.stack([a + 1, a + n, a + n + 1], 1)])
    lines = [f"v {x:.6f} {y:.6f} 0" for x, y, _ in v] + [f"f {a} {b} {c}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def _open_files(pid: int) -> set[str]:
    try:
        return {os.readlink(f"/proc/{pid}/fd/{fd}") for fd in os.listdir(f"/proc/{pid}/fd")}
    except OSError:
        return set()


def interrupted(tmp_path: Path, moment: str) -> None:
    """Start ``shadelab render`` on a path-traced scene over a big mesh, send SIGINT at ``moment``, and
    check the class: exit 130, one stderr line, no traceback, the old output untouched."""
    mesh = tmp_path / "grid.obj"
    _big_obj(mesh)
    scene = write_scene(
        tmp_path,
        '[[objects]]\nmesh = "grid.obj"\n[render]\nintegrator = "path"\nspp = 4096\n',
        meshes={},
    )
    output = tmp_path / "render.png"
    output.write_bytes(OLD_BYTES)
    argv = [str(SHADELAB), "render", str(scene), "-o", str(output), "--width", "64", "--height", "64"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path)
    try:
        if moment == "start":
            time.sleep(0.2)
        elif moment == "loading":
            stop = time.monotonic() + 60
            while str(mesh) not in _open_files(proc.pid) and proc.poll() is None and time.monotonic() < stop:
                time.sleep(0.001)
        else:  # "first pass": once the progress bar is up, the passes (compiling or running) are under way
            line = proc.stdout.readline()
            assert line.startswith(b"rendering"), line
            seen = b""
            while b"trace" not in seen and proc.poll() is None:
                seen += proc.stderr.read(1)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    text = err.decode()
    lines = [line.rsplit("\r", 1)[-1] for line in text.strip().split("\n")]  # after the progress bar's \r
    lines = [line for line in lines if not line.startswith(COMPILE_NOTICES)]
    assert proc.returncode == 130, (proc.returncode, text[-2000:])
    assert len(lines) == 1 and lines[0].startswith("shadelab: interrupted"), text[-2000:]
    assert "Traceback" not in text
    assert output.read_bytes() == OLD_BYTES
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".render.png")] == []


@pytest.mark.parametrize("moment", ["start", "loading", "first pass"])
def test_ctrl_c(moment, tmp_path):
    if not SHADELAB.is_file():
        pytest.fail(f"the shadelab command is not installed beside {sys.executable}")
    interrupted(tmp_path, moment)
