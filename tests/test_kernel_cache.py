"""The on-disk kernel cache: keyed on the sources a kernel depends on, never on the install path."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import shadelab.brdf.jit  # noqa: F401  (as every kernel module does first: it sets Numba's CPU features)
from shadelab import kernel_cache

SOURCES = Path(kernel_cache.__file__).parent

PROBE = """
import json
from shadelab.brdf.fresnel import schlick
from shadelab.brdf.frame import orthonormal_basis
schlick(0.04, 0.5)
orthonormal_basis(0.0, 0.0, 1.0)
print(json.dumps({
    name: [sum(kernel.stats.cache_hits.values()), sum(kernel.stats.cache_misses.values())]
    for name, kernel in (("schlick", schlick), ("frame", orthonormal_basis))
}))
"""


def _closure(name: str) -> set[str]:
    modules = kernel_cache.package_modules()
    seen, pending = {name}, [name]
    while pending:
        for imported in kernel_cache._imported_modules(pending[-1], modules[pending.pop()]):
            if imported not in seen:
                seen.add(imported)
                pending.append(imported)
    return seen


def test_a_kernel_depends_on_the_modules_it_imports_and_not_on_the_front_ends():
    closure = _closure("shadelab.brdf.kernels")
    assert {"shadelab.brdf.microfacet", "shadelab.brdf.fresnel", "shadelab.brdf.record"} <= closure
    assert "shadelab.scene.loader" not in closure and "shadelab.cli" not in closure
    assert "shadelab.brdf" not in closure  # `from . import record` counts record, not the package
    tracer = _closure("shadelab.trace.render")
    assert {"shadelab.trace.bvh", "shadelab.brdf.kernels", "shadelab.scene.lights"} <= tracer
    assert "shadelab.commands" not in tracer


def test_the_folder_is_named_after_the_module_and_its_stamp(tmp_path, monkeypatch):
    monkeypatch.setenv("SHADELAB_CACHE_DIR", str(tmp_path))
    folder = kernel_cache.module_folder("shadelab.brdf.fresnel")
    assert folder.parent.name == "shadelab.brdf.fresnel"
    assert folder.name == kernel_cache.module_stamp("shadelab.brdf.fresnel")[: kernel_cache.STAMP_LENGTH]
    assert str(tmp_path) in str(folder) and str(SOURCES.parent) not in str(folder)


def _probe(sources: Path, cache: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(sources), "SHADELAB_CACHE_DIR": str(cache)}
    env.pop("NUMBA_CACHE_DIR", None)
    out = subprocess.run(
        [sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=300, cwd=sources
    )
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_second_copy_of_the_sources_loads_what_the_first_compiled_and_an_edit_recompiles_its_dependents(
    tmp_path,
):
    cache = tmp_path / "cache"
    copies = []
    for name in ("clone-a", "clone-b"):
        root = tmp_path / name
        shutil.copytree(SOURCES, root / "shadelab", ignore=shutil.ignore_patterns("__pycache__"))
        copies.append(root)
    first = _probe(copies[0], cache)
    assert first == {"schlick": [0, 1], "frame": [0, 1]}  # compiled
    second = _probe(copies[1], cache)
    assert second == {"schlick": [1, 0], "frame": [1, 0]}  # another path, the same sources: loaded
    fresnel = copies[1] / "shadelab" / "brdf" / "fresnel.py"
    fresnel.write_text(fresnel.read_text() + "\nEDITED = 1.0\n")
    edited = _probe(copies[1], cache)
    assert edited["schlick"] == [0, 1]  # its module changed: compiled again
    assert edited["frame"] == [1, 0]  # brdf.frame does not import brdf.fresnel: still loaded
    again = _probe(copies[0], cache)
    assert again == {"schlick": [1, 0], "frame": [1, 0]}  # both versions are kept side by side


def test_compilation_is_announced_once_and_timed_and_a_cached_kernel_is_not():
    import io

    import numba

    from shadelab.compilation import FIRST_RUN_MESSAGE, compile_notice

    @numba.njit(cache=False)
    def triple(x):
        return 3.0 * x

    stream = io.StringIO()
    with compile_notice(stream=stream) as listener:
        triple(1.0)
        triple(2.0)  # compiled already: no event
    lines = stream.getvalue().splitlines()
    assert lines[0] == f"shadelab: {FIRST_RUN_MESSAGE} ..."
    assert lines[1].startswith("shadelab: compiled 1 kernels in ") and len(lines) == 2
    assert listener.kernels == 1 and listener.seconds > 0.0
    quiet = io.StringIO()
    with compile_notice(stream=quiet) as listener:
        triple(3.0)
    assert quiet.getvalue() == "" and listener.kernels == 0


def test_warmup_runs_its_jobs_in_processes_and_refuses_a_bad_job_count():
    from shadelab.cli import main
    from shadelab.warmup import JOBS, warmup

    assert "path tracer" in JOBS and "rasterizer" in JOBS
    seconds = warmup(jobs=1, names=["BRDF evaluation and analysis"], progress=False)
    assert list(seconds) == ["BRDF evaluation and analysis"] and seconds["BRDF evaluation and analysis"] > 0.0
    assert main(["warmup", "--jobs", "0"]) == 2


def test_the_warmup_scene_is_a_closed_room_lit_by_its_ceiling_patch():
    import numpy as np

    from shadelab.scene.normals import face_geometry
    from shadelab.warmup import warmup_scene

    scene = warmup_scene()
    room, cube, lamp = scene.meshes
    normals, _ = face_geometry(room.positions, room.faces)
    centres = room.positions[room.faces].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", normals, -centres) > 0.0)  # every wall faces the inside
    normals, _ = face_geometry(cube.positions, cube.faces)
    assert np.all(np.einsum("ij,ij->i", normals, cube.positions[cube.faces].mean(axis=1) - [0, -0.7, 0]) > 0)
    normals, _ = face_geometry(lamp.positions, lamp.faces)
    assert np.allclose(normals, [0.0, -1.0, 0.0]) and scene.materials[1].emission.max() > 0.0


def test_an_interactive_process_runs_the_generic_kernel_while_a_variant_compiles_elsewhere(
    tmp_path, monkeypatch
):
    """With prefer_ready_kernels, a variant neither compiled here nor on disk is not waited for: a
    background process compiles it into the disk cache, and from then on it loads from there."""
    import time

    import numpy as np

    from shadelab import compilation
    from shadelab.brdf import batch, from_spec, specialize

    monkeypatch.setenv("SHADELAB_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(specialize, "_variants", {})  # new dispatchers, located under tmp_path
    monkeypatch.setattr(compilation, "_pending", {})
    record = from_spec({"brdf": "lambert", "albedo": 0.5}).record.astype(np.float32)
    kernel = specialize.variant(batch.eval_batch_soa, np.float32, batch.fixed_ids(record))
    dirs = np.tile(np.array([[0.0], [0.6], [0.8]], np.float32), (1, 64))
    out = np.zeros((3, 64), np.float32)
    args = (record, np.zeros(1, np.float32), dirs, dirs, out)
    assert compilation.runnable(kernel, args)  # a batch process waits
    compilation.prefer_ready_kernels(True)
    try:
        assert not compilation.runnable(kernel, args)
        (process,) = compilation._pending.values()
        assert not compilation.runnable(kernel, args) and len(compilation._pending) == 1  # started once
        assert process.wait(timeout=600) == 0
        assert compilation.runnable(kernel, args)  # now in the disk cache
    finally:
        compilation.prefer_ready_kernels(False)
    started = time.perf_counter()
    kernel(*args)
    assert sum(kernel.stats.cache_hits.values()) == 1 and time.perf_counter() - started < 30
    np.testing.assert_allclose(out, 0.5 / np.pi, rtol=1e-6)
