"""A second preparation of the same geometry reuses what depends on the geometry alone, and gives the
arrays a preparation from scratch gives."""

import dataclasses
from pathlib import Path

import numpy as np

from shadelab.brdf import from_spec
from shadelab.scene import load_scene
from shadelab.scene.types import Mesh
from shadelab.trace import preparation_cache
from shadelab.trace.prepare import prepare_scene

HERE = Path(__file__).resolve().parent
CORNELL = HERE / "data" / "trace" / "cornell-box" / "scene.toml"
GEOMETRIC = ("positions", "normals", "uvs", "faces", "face_normals", "face_flat")
AGGREGATE = ("nodes", "groups", "shadow_nodes", "shadow_groups", "lane_face")


def with_material(scene, name, **changes):
    materials = tuple(dataclasses.replace(m, **changes) if m.name == name else m for m in scene.materials)
    return dataclasses.replace(scene, materials=materials)


def assert_same_kernel(a, b, where="KernelScene"):
    """Equal named tuples of arrays (KernelScene, its Aggregate, the convex parts), field by field."""
    assert type(a) is type(b), where
    for field in a._fields:
        x, y = getattr(a, field), getattr(b, field)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, f"{where}.{field}"
            np.testing.assert_array_equal(x, y, err_msg=f"{where}.{field}")
        elif isinstance(x, tuple):
            assert_same_kernel(x, y, f"{where}.{field}")
        else:
            assert x == y, f"{where}.{field}"


def test_another_brdf_reuses_the_geometry_and_matches_a_fresh_preparation():
    scene = load_scene(str(CORNELL))
    first = prepare_scene(scene)
    assert preparation_cache.counts() == {"hits": 0, "misses": 1, "light_hits": 0, "light_misses": 1}
    phong = from_spec({"brdf": "phong", "kd": [0.5, 0.4, 0.3], "ks": [0.2, 0.2, 0.2], "exponent": 30})
    other = with_material(scene, "white", brdf=phong)
    second = prepare_scene(other)
    assert preparation_cache.counts() == {"hits": 1, "misses": 1, "light_hits": 1, "light_misses": 1}
    for field in GEOMETRIC:
        assert getattr(second.kernel, field) is getattr(first.kernel, field), field
    for field in AGGREGATE:
        assert getattr(second.kernel.aggregate, field) is getattr(first.kernel.aggregate, field), field
    assert second.bvh is first.bvh
    assert not np.array_equal(second.kernel.records, first.kernel.records)
    preparation_cache.clear()
    assert_same_kernel(second.kernel, prepare_scene(other).kernel)
    assert preparation_cache.counts()["misses"] == 1


def test_other_emitters_reuse_the_geometry_and_find_their_own_occluders():
    scene = load_scene(str(CORNELL))
    light = next(m.name for m in scene.materials if np.any(m.emission > 0))
    first = prepare_scene(scene)
    two_sided = with_material(scene, light, two_sided=True)
    second = prepare_scene(two_sided)
    assert preparation_cache.counts() == {"hits": 1, "misses": 1, "light_hits": 0, "light_misses": 2}
    assert second.kernel.positions is first.kernel.positions
    # two-sided, the light's own triangles and the ceiling behind it may block a light sample again
    assert len(second.kernel.aggregate.shadow_groups) >= len(first.kernel.aggregate.shadow_groups)
    preparation_cache.clear()
    assert_same_kernel(second.kernel, prepare_scene(two_sided).kernel)


def test_moved_geometry_is_prepared_again():
    scene = load_scene(str(CORNELL))
    first = prepare_scene(scene)
    mesh = scene.meshes[0]
    moved = dataclasses.replace(mesh, positions=mesh.positions + [0.0, 0.0, 1e-3])
    second = prepare_scene(dataclasses.replace(scene, meshes=(moved,) + scene.meshes[1:]))
    assert preparation_cache.counts()["misses"] == 2
    assert not np.array_equal(second.kernel.positions, first.kernel.positions)
    copied = tuple(dataclasses.replace(m, positions=m.positions.copy()) for m in scene.meshes)
    prepare_scene(dataclasses.replace(scene, meshes=copied))  # the same bytes: the same geometry
    assert preparation_cache.counts()["hits"] == 1


def test_the_key_covers_every_array_the_tracers_read():
    mesh = load_scene(str(CORNELL)).meshes[0]
    key = preparation_cache.mesh_key(mesh)
    assert preparation_cache.mesh_key(mesh) == key
    for field, value in (
        ("normals", -mesh.normals),
        ("faces", mesh.faces[:, [0, 2, 1]]),
        ("uvs", np.zeros((len(mesh.positions), 2))),
    ):
        assert preparation_cache.mesh_key(dataclasses.replace(mesh, **{field: value})) != key, field
    split = Mesh("a", mesh.positions, mesh.normals, mesh.faces[:1], mesh.face_material[:1])
    rest = Mesh("b", mesh.positions, mesh.normals, mesh.faces[1:], mesh.face_material[1:])
    assert preparation_cache.geometry_key([split, rest]) != preparation_cache.geometry_key([mesh])


def test_the_least_recently_used_geometry_goes_first_beyond_the_byte_bound(monkeypatch):
    scene = load_scene(str(CORNELL))
    scenes = [scene]
    for k in range(1, 3):
        mesh = scene.meshes[0]
        moved = dataclasses.replace(mesh, positions=mesh.positions + [0.0, 0.0, k * 1e-3])
        scenes.append(dataclasses.replace(scene, meshes=(moved,) + scene.meshes[1:]))
    prepare_scene(scenes[0])
    entry_bytes = preparation_cache.nbytes(list(preparation_cache._entries.values())[0].geometry)
    assert entry_bytes > 0
    monkeypatch.setattr(preparation_cache, "MAX_BYTES", 0)
    for s in scenes[1:]:
        prepare_scene(s)
    assert len(preparation_cache._entries) == 1  # the last one stays, whatever its size
    prepare_scene(scenes[-1])
    assert preparation_cache.counts()["hits"] == 1
    monkeypatch.setattr(preparation_cache, "MAX_BYTES", 1 << 40)
    prepare_scene(scenes[0])
    prepare_scene(scenes[1])
    prepare_scene(scenes[0])
    assert preparation_cache.counts() == {"hits": 2, "misses": 5, "light_hits": 2, "light_misses": 5}


def test_taken_is_np_take_in_chunks(monkeypatch):
    from shadelab.trace import prepare

    monkeypatch.setattr(prepare, "TAKE_CHUNK", 7)
    rng = np.random.default_rng(3)
    values = rng.integers(0, 100, 50).astype(np.int32)
    index = rng.integers(0, 50, 40).astype(np.int32)
    out = prepare.taken(values, index)
    assert out.dtype == np.int32
    np.testing.assert_array_equal(out, np.take(values, index))
