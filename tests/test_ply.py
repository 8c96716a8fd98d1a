"""The binary triangle PLY reader (plyfile) against trimesh's reader, and the PLYs it leaves to trimesh."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from shadelab.scene import load_scene, meshfile
from shadelab.scene.meshfile import load_mesh_file
from shadelab.scene.ply import read_triangle_ply
from shadelab.scene.schema import Where

DATA = Path(__file__).resolve().parent / "data"
WHERE = Where("scene.toml", "[[objects]] #1")


def _write_ply(path: Path, vertex: np.ndarray, faces: np.ndarray, fmt="binary_little_endian", list_len=None):
    """A PLY of the structured vertex records and the (F, k) faces, each face a uchar count and
    int32 indices (``list_len`` (F,) overrides the counts written)."""
    import plyfile

    count = np.full(len(faces), faces.shape[1], "u1") if list_len is None else np.asarray(list_len, "u1")
    face = np.empty(len(faces), [("vertex_indices", "O")])
    face["vertex_indices"] = [np.asarray(f[:k], "i4") for f, k in zip(faces, count, strict=True)]
    elements = [plyfile.PlyElement.describe(vertex, "vertex"), plyfile.PlyElement.describe(face, "face")]
    data = plyfile.PlyData(elements, text=fmt == "ascii", byte_order=">" if "big" in fmt else "<")
    data.write(str(path))
    return path


def _sphere(subdivisions=3):
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.asarray(sphere.vertices), np.asarray(sphere.faces)


def _records(positions, fields=(("x", "<f8"), ("y", "<f8"), ("z", "<f8")), normals=False, extra=()):
    dtype = list(fields) + ([("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")] if normals else []) + list(extra)
    vertex = np.zeros(len(positions), dtype)
    for k, c in enumerate("xyz"):
        vertex[c] = positions[:, k]
    if normals:
        n = positions / np.linalg.norm(positions, axis=1, keepdims=True)
        for k, c in enumerate(("nx", "ny", "nz")):
            vertex[c] = n[:, k]
    for name, _ in extra:
        vertex[name] = np.arange(len(positions))
    return vertex


def _by_trimesh(path: Path):
    return meshfile._read_with_trimesh(str(path), ".ply", WHERE, "mesh").parts


def _assert_same_parts(ours, theirs):
    assert len(ours) == len(theirs) == 1
    (a,), (b,) = ours, theirs
    assert a.name == b.name
    for field in ("positions", "faces", "normals", "uvs"):
        x, y = getattr(a, field), getattr(b, field)
        assert (x is None) == (y is None), field
        if x is not None:
            assert x.dtype == y.dtype and x.shape == y.shape, field
            if field == "normals":  # trimesh makes them unit length once more: the last bit may differ
                np.testing.assert_allclose(x, y, rtol=0, atol=4e-16, err_msg=field)
            else:
                np.testing.assert_array_equal(x, y, err_msg=field)
    assert a.material is None and b.material is None


@pytest.mark.parametrize(
    "fmt, fields, normals, extra",
    [
        ("binary_little_endian", (("x", "<f8"), ("y", "<f8"), ("z", "<f8")), True, ()),
        ("binary_little_endian", (("x", "<f4"), ("y", "<f4"), ("z", "<f4")), False, ()),
        ("binary_big_endian", (("x", ">f4"), ("y", ">f4"), ("z", ">f4")), True, ()),
        ("binary_little_endian", (("x", "<f4"), ("y", "<f4"), ("z", "<f4")), False, (("confidence", "<f4"),)),
    ],
)
def test_binary_triangle_plys_read_as_trimesh_reads_them(tmp_path, fmt, fields, normals, extra):
    positions, faces = _sphere()
    path = _write_ply(tmp_path / "sphere.ply", _records(positions, fields, normals, extra), faces, fmt)
    assert read_triangle_ply(str(path)) is not None
    ours = load_mesh_file(str(path), WHERE).parts
    _assert_same_parts(ours, _by_trimesh(path))
    assert (ours[0].normals is not None) == normals


def test_a_ply_written_by_trimesh_reads_the_same(tmp_path):
    import trimesh

    path = tmp_path / "box.ply"
    trimesh.creation.box(extents=(1, 2, 3)).export(path)
    _assert_same_parts(load_mesh_file(str(path), WHERE).parts, _by_trimesh(path))


def test_a_scene_of_a_binary_ply_loads_without_importing_trimesh(tmp_path):
    positions, faces = _sphere()
    path = _write_ply(tmp_path / "sphere.ply", _records(positions, normals=True), faces)
    code = (
        "import sys; from shadelab import load_scene; "
        f"scene = load_scene({str(path)!r}); "
        "print(len(scene.meshes[0].faces), 'trimesh' in sys.modules)"
    )
    env = {**os.environ, "SHADELAB_PREPARATION_STORE": "0"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.split() == [str(len(faces)), "False"]


def _uv_records(positions):
    return _records(positions, extra=(("s", "<f4"), ("t", "<f4")))


@pytest.mark.parametrize(
    "case",
    ["ascii", "quads", "uv", "index out of range", "negative index", "truncated", "edge element", "no faces"],
)
def test_plys_it_leaves_to_trimesh(tmp_path, case):
    positions, faces = _sphere(1)
    path = tmp_path / "mesh.ply"
    vertex = _uv_records(positions) if case == "uv" else _records(positions)
    if case == "quads":
        faces = np.concatenate([faces, faces[:, :1]], axis=1)
        _write_ply(path, vertex, faces, list_len=[3] * (len(faces) - 1) + [4])
    elif case in ("index out of range", "negative index"):
        faces = faces.copy()
        faces[5, 1] = len(positions) if case == "index out of range" else -1
        _write_ply(path, vertex, faces)
    elif case == "edge element":
        import plyfile

        edge = np.array([(0, 1)], [("vertex1", "<i4"), ("vertex2", "<i4")])
        face = np.empty(len(faces), [("vertex_indices", "O")])
        face["vertex_indices"] = list(faces.astype("i4"))
        described = [
            plyfile.PlyElement.describe(a, n) for a, n in ((vertex, "vertex"), (face, "face"), (edge, "edge"))
        ]
        plyfile.PlyData(described).write(str(path))
    elif case == "no faces":
        import plyfile

        plyfile.PlyData([plyfile.PlyElement.describe(vertex, "vertex")]).write(str(path))
    else:
        _write_ply(path, vertex, faces, "ascii" if case == "ascii" else "binary_little_endian")
        if case == "truncated":
            os.truncate(path, os.path.getsize(path) - 7)
    assert read_triangle_ply(str(path)) is None


def test_quads_and_uvs_still_come_through_trimesh(tmp_path):
    positions, faces = _sphere(1)
    path = _write_ply(tmp_path / "uv.ply", _uv_records(positions), faces)
    (part,) = load_mesh_file(str(path), WHERE).parts
    np.testing.assert_array_equal(part.uvs[:, 0], np.arange(len(positions)))  # the s column as written
    quads = np.array([[0, 1, 2, 3]])
    square = _records(np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]))
    (part,) = load_mesh_file(str(_write_ply(tmp_path / "quad.ply", square, quads)), WHERE).parts
    assert part.faces.shape == (2, 3)  # trimesh's triangulation of the quad


def test_a_truncated_binary_ply_is_refused_with_its_name(tmp_path):
    positions, faces = _sphere(1)
    path = _write_ply(tmp_path / "cut.ply", _records(positions), faces)
    os.truncate(path, os.path.getsize(path) - 7)
    with pytest.raises(Exception, match="cut.ply") as caught:
        load_scene(path)
    assert type(caught.value).__name__ == "ShadelabError"


def test_the_bunny_reads_the_same_in_binary(tmp_path):
    import plyfile

    ascii_ply = plyfile.PlyData.read(str(DATA / "meshes" / "bun_zipper_res4.ply"))
    binary = tmp_path / "bunny.ply"
    plyfile.PlyData(ascii_ply.elements, text=False).write(str(binary))
    assert read_triangle_ply(str(binary)) is not None
    (ascii_mesh,) = load_scene(DATA / "meshes" / "bun_zipper_res4.ply").meshes  # through trimesh
    (binary_mesh,) = load_scene(binary).meshes
    np.testing.assert_array_equal(binary_mesh.faces, ascii_mesh.faces)
    np.testing.assert_allclose(binary_mesh.positions, ascii_mesh.positions, rtol=1e-6)  # text to float32
