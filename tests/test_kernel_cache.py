"""The on-disk kernel cache: keyed on the sources a kernel depends on, never on the install path."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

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
