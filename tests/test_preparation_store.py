"""A geometry's preparation kept on disk is read back by the next process as the arrays it computed:
same bytes, same sharing of memory, same image, nothing computed again."""

import dataclasses
import json
import os
import subprocess
import sys
import threading
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from shadelab import preparation_store
from shadelab.errors import ShadelabError
from shadelab.scene import load_scene
from shadelab.trace import preparation_cache, render_trace
from shadelab.trace import prepare as prepare_module
from shadelab.trace.prepare import prepare_scene
from test_preparation_cache import assert_same_kernel

HERE = Path(__file__).resolve().parent
CORNELL = HERE / "data" / "trace" / "cornell-box" / "scene.toml"
PREPARE = "shadelab.trace.prepare"  # the module whose entries these tests read


class Pair(NamedTuple):
    rows: np.ndarray
    links: np.ndarray


@dataclasses.dataclass(frozen=True)
class Holder:
    pair: Pair
    again: np.ndarray
    parts: list
    depth: int
    scale: float
    name: str | None


KINDS = {"Pair": Pair, "Holder": Holder}


def _holder():
    raw = np.empty(7 * 16 + 16, np.float32)
    rows = raw[3 : 3 + 7 * 16].reshape(7, 16)  # not 64-byte aligned on purpose
    rows[:] = np.arange(rows.size).reshape(rows.shape)
    lone = np.arange(5, dtype=np.int8)
    return Holder(Pair(rows, rows.view(np.int32)), rows, [lone, (np.zeros((0, 3)), 2.5)], 12, 0.25, None)


@pytest.fixture
def store(tmp_path, monkeypatch):
    """The store on, in a folder of the test's own."""
    monkeypatch.setenv("SHADELAB_PREPARATION_STORE", "1")
    monkeypatch.setenv("SHADELAB_CACHE_DIR", str(tmp_path))
    return tmp_path


def test_a_value_reads_back_with_its_kinds_bytes_and_shared_memory(tmp_path):
    value = _holder()
    preparation_store.write(tmp_path / "v.prep", value)
    back = preparation_store.read(tmp_path / "v.prep", KINDS)
    assert type(back) is Holder and type(back.pair) is Pair
    assert (back.depth, back.scale, back.name) == (12, 0.25, None)
    for a, b in (
        (value.pair.rows, back.pair.rows),
        (value.pair.links, back.pair.links),
        (value.parts[0], back.parts[0]),
    ):
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)
        assert b.flags.c_contiguous and b.flags.writeable
    assert back.pair.rows.ctypes.data % 64 == 0 and back.parts[0].ctypes.data % 64 == 0
    assert np.shares_memory(back.pair.rows, back.pair.links)  # a view stays a view
    assert back.again is back.pair.rows  # the same object stays the same object
    assert isinstance(back.parts[1], tuple) and back.parts[1][0].shape == (0, 3) and back.parts[1][1] == 2.5


def test_arrays_of_a_base_value_are_references_to_it_not_copies(tmp_path):
    base = _holder()
    extra = np.arange(1000.0)
    value = Pair(base.pair.rows, extra)
    preparation_store.write(tmp_path / "base.prep", base)
    preparation_store.write(tmp_path / "v.prep", value, base)
    alone = tmp_path / "alone.prep"
    preparation_store.write(alone, value)
    assert (tmp_path / "v.prep").stat().st_size < alone.stat().st_size - base.pair.rows.nbytes + 64
    base_back = preparation_store.read(tmp_path / "base.prep", KINDS)
    back = preparation_store.read(tmp_path / "v.prep", KINDS, base_back)
    assert back.rows is base_back.pair.rows
    np.testing.assert_array_equal(back.links, extra)
    assert preparation_store.read(tmp_path / "v.prep", KINDS) is None  # without its base it is not read


def test_a_damaged_or_foreign_file_reads_as_absent(tmp_path):
    path = tmp_path / "v.prep"
    preparation_store.write(path, _holder())
    whole = path.read_bytes()
    path.write_bytes(whole[:-1])
    assert preparation_store.read(path, KINDS) is None
    path.write_bytes(b"PK\x03\x04" + whole[4:])
    assert preparation_store.read(path, KINDS) is None
    assert preparation_store.read(tmp_path / "absent.prep", KINDS) is None
    with pytest.raises(ValueError, match="cannot keep a set"):
        preparation_store.write(
            path, Holder(Pair(np.zeros(1), np.zeros(1)), np.zeros(1), [{1}], 0, 0.0, None)
        )
    assert path.read_bytes()[:4] == b"PK\x03\x04"  # a value it cannot keep leaves the file as it was


@pytest.mark.skipif(not os.path.exists("/proc/self/maps"), reason="reads Linux's /proc/self/maps")
def test_an_array_let_go_of_leaves_its_memory_whatever_else_of_the_file_is_kept(tmp_path):
    import gc

    path = tmp_path / "two.prep"
    preparation_store.write(
        path, Pair(np.arange(1 << 20, dtype=np.float64), np.arange(1 << 19, dtype=np.int64))
    )

    def maps_of_the_file():
        with open("/proc/self/maps") as maps:
            return sum(str(path) in line for line in maps)

    value = preparation_store.read(path, KINDS)
    assert maps_of_the_file() == 2 and value.links.ctypes.data % 64 == 0
    rows = value.rows
    del value
    gc.collect()
    assert maps_of_the_file() == 1 and rows[12345] == 12345.0


def _refusing(*_args, **_kwargs):
    raise AssertionError("computed again, not read from the store")


def test_a_new_process_reads_the_preparation_and_renders_the_same_image(store, monkeypatch):
    monkeypatch.setattr(preparation_store, "MIN_FACES", 0)
    scene = load_scene(str(CORNELL))
    first = prepare_scene(scene)
    preparation_store.wait()
    files = sorted(p.name for p in preparation_store.store_folder(PREPARE).glob("*.prep"))
    assert len(files) == 2  # the geometry, and its occluders for the scene's emitters
    image = render_trace(scene, prepared=first).image
    preparation_cache.clear()  # as a new process finds it
    monkeypatch.setattr(prepare_module, "prepare_geometry", _refusing)
    monkeypatch.setattr(prepare_module, "prepare_lights", _refusing)
    second = prepare_scene(scene)
    assert_same_kernel(first.kernel, second.kernel)
    assert second.stack_size == first.stack_size
    agg = second.kernel.aggregate
    assert np.shares_memory(agg.nodes, agg.links) and agg.groups.ctypes.data % 64 == 0
    assert agg.groups is second.bvh.groups  # the occluders' file refers to the geometry's groups
    np.testing.assert_array_equal(render_trace(scene, prepared=second).image, image)


def test_the_bvh_s_groups_are_kept_once_and_a_small_render_reads_the_culling_structures(store, monkeypatch):
    from test_occluders import cornell_with_sphere

    monkeypatch.setattr(preparation_store, "MIN_FACES", 0)
    scene = cornell_with_sphere()
    first = prepare_scene(scene, culling=True)
    preparation_store.wait()
    preparation_cache.clear()
    monkeypatch.setattr(prepare_module, "prepare_geometry", _refusing)
    monkeypatch.setattr(prepare_module, "prepare_lights", _refusing)
    second = prepare_scene(scene, samples=1)  # too few samples to build them, but they are stored
    assert_same_kernel(first.kernel, second.kernel)
    agg = second.kernel.aggregate
    assert len(agg.convex.face_part) > 0 and agg.shadow_groups is agg.groups

    def big_arrays(path):
        with open(path, "rb") as f:
            f.read(len(preparation_store.MAGIC))
            header = json.loads(f.read(int.from_bytes(f.read(8), "little")))
        return [s for _, _, s in header["arrays"] if len(s) == 3 and s[0] >= len(second.bvh.groups)]

    files = list(preparation_store.store_folder(PREPARE).glob("*.prep"))
    (geometry,) = [p for p in files if "-" not in p.stem]
    (lights,) = [p for p in files if "-" in p.stem]
    assert big_arrays(geometry) == [list(agg.groups.shape)]  # the BVH's groups, written once
    assert big_arrays(lights) == []  # the light part's file refers to the geometry's groups
    np.testing.assert_array_equal(
        render_trace(scene, prepared=second).image, render_trace(scene, prepared=first).image
    )


def test_another_process_reads_what_one_wrote(store):
    code = (
        "import sys; from shadelab.scene import load_scene; from shadelab import preparation_store;"
        "from shadelab.trace.prepare import prepare_scene; preparation_store.MIN_FACES = 0;"
        "prepare_scene(load_scene(sys.argv[1]))"
    )
    env = {**os.environ, "SHADELAB_CACHE_DIR": str(store), "SHADELAB_PREPARATION_STORE": "1"}
    subprocess.run([sys.executable, "-c", code, str(CORNELL)], env=env, check=True, timeout=300)
    written = list(preparation_store.store_folder(PREPARE).glob("*.prep"))
    assert len(written) == 2
    name = written[0].stem.split("-")[0]
    kinds = prepare_module.STORED_KINDS
    geometry = preparation_store.read(preparation_store.store_folder(PREPARE) / f"{name}.prep", kinds)
    expected = prepare_module.prepare_geometry(load_scene(str(CORNELL)).meshes)
    for field in ("positions", "faces", "face_normals", "order"):
        np.testing.assert_array_equal(getattr(geometry, field), getattr(expected, field))
    np.testing.assert_array_equal(geometry.bvh.groups, expected.bvh.groups)


def test_the_files_are_written_while_the_render_goes_on(store, monkeypatch):
    monkeypatch.setattr(preparation_store, "MIN_FACES", 0)
    started, release = threading.Event(), threading.Event()
    write = preparation_store.write

    def slow_write(*args):
        started.set()
        release.wait(60)
        write(*args)

    monkeypatch.setattr(preparation_store, "write", slow_write)
    scene = load_scene(str(CORNELL))
    prepare_scene(scene)  # returns with its files still being written
    assert started.wait(60) and not list(preparation_store.store_folder(PREPARE).glob("*.prep"))
    release.set()
    preparation_store.wait()
    assert len(list(preparation_store.store_folder(PREPARE).glob("*.prep"))) == 2


def test_the_files_are_written_after_the_preparation_not_during_it(store, monkeypatch):
    monkeypatch.setattr(preparation_store, "MIN_FACES", 0)
    preparation_store.wait()
    writing_while_lights_prepared = []
    prepare_lights = prepare_module.prepare_lights

    def watched(*args):
        writing_while_lights_prepared.append(len(preparation_store._writing))  # the geometry's is kept
        return prepare_lights(*args)

    monkeypatch.setattr(prepare_module, "prepare_lights", watched)
    scene = load_scene(str(CORNELL))
    assert len(preparation_store._writing) == 1  # the scene's eight mesh files, in one thread
    preparation_store.wait()
    prepare_scene(scene)
    assert writing_while_lights_prepared == [0] and len(preparation_store._writing) == 1  # one thread, both
    preparation_store.wait()
    assert len(list(preparation_store.store_folder(PREPARE).glob("*.prep"))) == 2


def test_small_geometry_and_a_store_turned_off_write_nothing(store, monkeypatch):
    monkeypatch.setenv("SHADELAB_PREPARATION_STORE", "0")
    scene = load_scene(str(CORNELL))  # its mesh files: not kept either
    monkeypatch.setenv("SHADELAB_PREPARATION_STORE", "1")
    prepare_scene(scene)  # 36 faces: below MIN_FACES
    assert not preparation_store.store_root().exists()
    monkeypatch.setattr(preparation_store, "MIN_FACES", 0)
    monkeypatch.setenv("SHADELAB_PREPARATION_STORE", "0")
    preparation_cache.clear()
    prepare_scene(scene)
    assert not preparation_store.store_root().exists()
    monkeypatch.setenv("SHADELAB_PREPARATION_STORE", str(store / "elsewhere"))
    preparation_cache.clear()
    prepare_scene(scene)
    preparation_store.wait()
    assert preparation_store.store_root() == store / "elsewhere" / "preparations"
    assert len(list(preparation_store.store_folder(PREPARE).glob("*.prep"))) == 2


def test_the_least_recently_used_files_go_beyond_the_byte_bound(store):
    folder = preparation_store.store_folder(PREPARE)
    folder.mkdir(parents=True)
    old_folder = preparation_store.store_root() / ("0" * 20)
    old_folder.mkdir()
    paths = [old_folder / "a.prep", folder / "b.prep", folder / "c.prep"]
    for k, path in enumerate(paths):
        path.write_bytes(b"x" * 1000)
        os.utime(path, (1000.0 + k, 1000.0 + k))
    (folder / ".c.prep.tmp.prep").write_bytes(b"x" * 5000)  # being written: not counted, kept
    left = folder / ".d.prep.tmp.prep"  # left by a process that died writing it
    left.write_bytes(b"x")
    os.utime(left, (1000.0, 1000.0))
    preparation_store.trim(2000)
    assert [p.exists() for p in paths] == [False, True, True]
    preparation_store.trim(1000)
    assert [p.exists() for p in paths] == [False, False, True]
    assert (folder / ".c.prep.tmp.prep").exists() and not left.exists()


def _trimesh_refused(*_args, **_kwargs):
    raise RuntimeError("read by trimesh again")


def _plyfile_refused(*_args, **_kwargs):
    raise ShadelabError("read by plyfile again")


def _sphere_file(folder: Path, ext: str, extra: bytes = b"") -> Path:
    """An icosphere of 81,920 faces written by trimesh as ``ext`` (plus ``extra``
    bytes at the end of the file)."""
    import trimesh

    path = folder / f"sphere{ext}"
    trimesh.creation.icosphere(subdivisions=6).export(path)
    with open(path, "ab") as f:
        f.write(extra)
    return path


@pytest.mark.parametrize("ext", [".ply", ".stl", ".obj"])
def test_a_large_mesh_file_is_read_once_then_mapped_without_trimesh(store, monkeypatch, tmp_path, ext):
    import trimesh

    from shadelab.scene import meshfile
    from shadelab.scene.meshfile import load_mesh_file
    from shadelab.scene.schema import Where

    path = str(_sphere_file(tmp_path, ext))
    first = load_mesh_file(path, Where("scene.toml", "[[objects]] #1"))
    preparation_store.wait()
    assert len(list(preparation_store.store_folder("shadelab.scene.meshfile").glob("*.prep"))) == 1
    monkeypatch.setattr(trimesh, "load", _trimesh_refused)
    monkeypatch.setattr(meshfile, "read_triangle_ply", _plyfile_refused)  # a binary PLY's reader
    second = load_mesh_file(path, Where("scene.toml", "[[objects]] #1"))
    assert second.path == path and len(second.parts) == len(first.parts) == 1
    a, b = first.parts[0], second.parts[0]
    assert b.name == a.name and b.material is None and (b.uvs is None) == (a.uvs is None)
    for name in ("positions", "faces", "normals"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None)
        if x is not None:
            assert y.dtype == x.dtype and y.flags.c_contiguous
            np.testing.assert_array_equal(y, x)
    with open(path, "ab") as f:  # other bytes: read by trimesh again
        f.write(b"\n" if ext != ".stl" else b"")
    if ext != ".stl":
        with pytest.raises(ShadelabError, match="read by (trimesh|plyfile) again"):
            load_mesh_file(path, Where("scene.toml", "[[objects]] #1"))


def test_a_mesh_file_that_refers_to_other_files_is_not_kept(store, tmp_path):
    from shadelab.scene.meshfile import load_mesh_file
    from shadelab.scene.schema import Where

    path = _sphere_file(tmp_path, ".obj", b"\nmtllib absent.mtl\n")  # the MTL may appear later
    load_mesh_file(str(path), Where("scene.toml", "[[objects]] #1"))
    preparation_store.wait()
    assert not preparation_store.store_root().exists()


def test_a_process_that_finds_the_mesh_stored_does_not_import_trimesh(tmp_path):
    path = _sphere_file(tmp_path, ".stl")  # a format only trimesh reads (a binary PLY: tests/test_ply.py)
    code = (
        "import sys; from shadelab.scene import load_scene; from shadelab import preparation_store;"
        "scene = load_scene(sys.argv[1]); preparation_store.wait();"
        "print(len(scene.meshes[0].faces), 'trimesh' in sys.modules)"
    )
    scene = tmp_path / "scene.toml"
    scene.write_text(
        f'[[objects]]\nmesh = "{path.name}"\n'
        '[[lights]]\ntype = "point"\nposition = [0, 3, 3]\nintensity = 10.0\n'
    )
    env = {**os.environ, "SHADELAB_PREPARATION_STORE": str(tmp_path / "store")}  # the kernels as they are
    runs = [
        subprocess.run(
            [sys.executable, "-c", code, str(scene)],
            env=env,
            check=True,
            timeout=300,
            capture_output=True,
            text=True,
        ).stdout.split()
        for _ in range(2)
    ]
    assert runs == [["81920", "True"], ["81920", "False"]]
