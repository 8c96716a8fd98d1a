"""``shadelab render`` and ``shadelab compare``: files are produced; bad input exits 2 with one line."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from shadelab.cli import main

HERE = Path(__file__).parent
SHARED = next((p for p in (HERE.parent.parent / "shared", Path("/work/shared")) if p.is_dir()), None)
needs_shared = pytest.mark.skipif(SHARED is None, reason="../shared (the test scenes) is not there")


def _sphere_scene() -> str:
    return str(SHARED / "scenes" / "shading-modes" / "scene.toml")


@needs_shared
def test_render_writes_the_image_and_reports_what_it_rendered(tmp_path, capsys):
    out = tmp_path / "sphere.npy"
    rc = main(
        ["render", _sphere_scene(), "-o", str(out), "--width", "40", "--height", "30", "--shading", "phong"]
    )
    assert rc == 0
    image = np.load(out)
    assert image.shape == (30, 40, 3) and image.max() > 0.1
    text = capsys.readouterr().out
    assert "40x30" in text and "raster" in text and "phong" in text and "224 triangles" in text
    assert " s " in text or text.rstrip().endswith(str(out))


@needs_shared
def test_render_a_bare_mesh_file_to_png(tmp_path):
    out = tmp_path / "teapot.png"
    mesh = SHARED / "data" / "meshes" / "sphere_114v.obj"
    assert main(["render", str(mesh), "-o", str(out), "--width", "32", "--height", "32", "--spp", "4"]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"


@needs_shared
def test_compare_writes_a_labelled_grid(tmp_path):
    out = tmp_path / "grid.png"
    rc = main(
        [
            "compare",
            _sphere_scene(),
            "--shading",
            "flat,gouraud,phong",
            "--brdf",
            "phong,lambert",
            "-o",
            str(out),
            "--width",
            "24",
            "--height",
            "24",
        ]
    )
    assert rc == 0
    from PIL import Image

    w, h = Image.open(out).size
    assert w > 3 * 24 and h > 2 * 24


@needs_shared
def test_compare_terms_strip_adds_up_to_the_full_render(tmp_path):
    out = tmp_path / "terms.png"
    assert (
        main(
            [
                "compare",
                _sphere_scene(),
                "--terms",
                "--shading",
                "phong",
                "-o",
                str(out),
                "--width",
                "24",
                "--height",
                "24",
            ]
        )
        == 0
    )
    from shadelab.api import render
    from shadelab.commands import _terms_variants
    from shadelab.scene import load_scene

    scene = load_scene(_sphere_scene())
    parts = [render(s, width=24, height=24, shading="phong") for _, s in _terms_variants(scene)]
    np.testing.assert_allclose(parts[0] + parts[1] + parts[2], parts[3], rtol=1e-5, atol=1e-6)
    assert all(p.max() > 0.01 for p in parts)


def _run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "shadelab.cli", *args], capture_output=True, text=True, cwd=cwd
    )


@needs_shared
@pytest.mark.parametrize(
    "args, needle",
    [
        (["render", "missing.toml", "-o", "{tmp}/x.png"], "missing.toml"),
        (["render", "{scene}", "-o", "{tmp}/no/such/dir/x.png"], "does not exist"),
        (["render", "{scene}", "-o", "{tmp}/x.gif"], ".gif"),
        (["render", "{scene}", "-o", "{tmp}/x.png", "--shading", "smooth"], "shading"),
        (["render", "{scene}", "-o", "{tmp}/x.png", "--sampler", "sobol"], "sampler = 'sobol'"),
        (["render", "{scene}", "-o", "{tmp}/x.png", "--width", "300000", "--height", "300000"], "bytes"),
        (["compare", "{scene}", "-o", "{tmp}/x.png", "--shading", "flat,wobbly"], "wobbly"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_no_output(tmp_path, args, needle):
    args = [a.format(tmp=tmp_path, scene=_sphere_scene()) for a in args]
    result = _run(*args)
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("shadelab: error:") and needle in lines[0], result.stderr
    assert not any(p.name.startswith("x") for p in tmp_path.iterdir())


@needs_shared
def test_unwritable_output_is_refused_before_rendering(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    os.chmod(folder, 0o500)
    try:
        if os.access(folder, os.W_OK):  # running as root: permissions do not stop us
            pytest.skip("cannot make an unwritable folder here")
        result = _run("render", _sphere_scene(), "-o", str(folder / "x.png"))
        assert result.returncode == 2 and "not writable" in result.stderr
    finally:
        os.chmod(folder, 0o700)


@needs_shared
def test_output_path_that_is_a_folder_is_refused(tmp_path):
    (tmp_path / "d.png").mkdir()
    result = _run("render", _sphere_scene(), "-o", str(tmp_path / "d.png"))
    assert result.returncode == 2 and "is a folder" in result.stderr and len(result.stderr.splitlines()) == 1


def test_render_aux_writes_the_auxiliary_buffers(tmp_path):
    """--aux: depth, normal and face id of a raster render as EXR layers, read back."""
    import OpenEXR

    from shadelab.cli import main

    out = tmp_path / "sphere.png"
    scene = Path(__file__).parent.parent / "examples" / "scenes" / "shading-modes" / "scene.toml"
    assert main(["render", str(scene), "-o", str(out), "--width", "32", "--height", "32", "--aux"]) == 0
    with OpenEXR.File(str(tmp_path / "sphere.aux.exr")) as f:
        channels = f.channels()
        names = set(channels)
        face_id = np.asarray(channels["face_id"].pixels)
        depth = np.asarray(channels["depth"].pixels)
    assert {"depth", "face_id"} <= names
    assert (face_id >= 0).sum() > 100 and (face_id == -1).sum() > 100
    covered = face_id >= 0
    # the unit sphere seen from 4 m: depths between 3 and 4 where covered, 0 (was inf) elsewhere
    assert np.all((depth[covered] > 2.9) & (depth[covered] < 4.0)) and np.all(depth[~covered] == 0)


def test_traced_render_writes_variance_albedo_and_normal_only_with_aux(tmp_path):
    """--aux with the path tracer: the variance, albedo and normal layers, read back; none without it."""
    import OpenEXR

    from shadelab.cli import main

    scene = Path(__file__).parent.parent / "examples" / "scenes" / "cornell-box" / "scene.toml"
    size = ["--width", "16", "--height", "16", "--spp", "4", "--integrator", "path"]
    assert main(["render", str(scene), "-o", str(tmp_path / "plain.png"), *size]) == 0
    assert not (tmp_path / "plain.aux.exr").exists()
    assert main(["render", str(scene), "-o", str(tmp_path / "box.png"), *size, "--aux"]) == 0
    with OpenEXR.File(str(tmp_path / "box.aux.exr")) as f:
        channels = f.channels()
        variance = np.asarray(channels["variance"].pixels)
        albedo = np.asarray(channels["albedo"].pixels)
    assert variance.shape == albedo.shape == (16, 16, 3)
    assert variance.min() >= 0.0 and variance.max() > 0.0
    assert 0.0 < albedo.min() and albedo.max() < 1.0


EXAMPLE_SPHERE = str(HERE.parent / "examples" / "scenes" / "shading-modes" / "scene.toml")


def test_shading_with_a_tracer_says_that_it_does_not_apply(tmp_path, capsys):
    out = tmp_path / "p.npy"
    args = ["render", EXAMPLE_SPHERE, "-o", str(out), "--integrator", "whitted", "--shading", "flat"]
    assert main(args + ["--width", "8", "--height", "8"]) == 0
    err = capsys.readouterr().err
    assert "--shading flat applies to the rasterizer only" in err and "whitted" in err
    assert main(["render", EXAMPLE_SPHERE, "-o", str(out), "--width", "8", "--height", "8"]) == 0
    assert "applies to the rasterizer only" not in capsys.readouterr().err


def test_compare_labels_no_shading_column_on_tracer_rows(tmp_path, monkeypatch, capsys):
    import shadelab.image

    grids = []
    real = shadelab.image.labelled_grid

    def capture(rows, **kw):
        grids.append((rows, kw))
        return real(rows, **kw)

    monkeypatch.setattr(shadelab.image, "labelled_grid", capture)
    common = ["-o", str(tmp_path / "g.png"), "--width", "8", "--height", "8", "--spp", "1"]
    assert (
        main(
            ["compare", EXAMPLE_SPHERE, "--integrator", "raster,whitted", "--shading", "flat,phong", *common]
        )
        == 0
    )
    rows, kw = grids[-1]
    assert kw["col_labels"] == ["flat (raster)", "phong (raster)"]
    assert kw["row_labels"] == ["raster", "whitted"]
    assert rows[0][0] is not None and rows[0][1] is not None
    assert rows[1][0] is not None and rows[1][1] is None  # one traced image, not one per shading
    assert (
        main(["compare", EXAMPLE_SPHERE, "--integrator", "whitted", "--shading", "flat,phong", *common]) == 0
    )
    rows, kw = grids[-1]
    assert kw["col_labels"] == ["shaded per hit point"] and len(rows[0]) == 1
    assert "applies to the rasterizer only" in capsys.readouterr().err


def test_python_dash_m_shadelab_is_the_shadelab_command():
    result = subprocess.run(
        [sys.executable, "-m", "shadelab", "render", "--help"], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("usage: shadelab render")


def test_the_subcommand_modules_do_not_import_the_cli_back():
    # cli builds its parser from the subcommand modules; none of them may import cli (an import cycle)
    import ast

    package = Path(__file__).resolve().parents[1] / "src" / "shadelab"
    for path in [package / "commands.py", package / "warmup.py", *package.glob("*/command.py")]:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                names = {node.module or ""} | {a.name for a in node.names}
                assert not ({"cli", "shadelab.cli"} & names), f"{path.name} imports the cli"
