"""Where compiled kernels are kept on disk, and when a kept kernel is still valid.

Numba keeps a compiled function beside a stamp of its source and finds it again by signature, CPU and
bytecode. A shadelab kernel calls kernels of other modules, which Numba compiles into it, so a stamp of
its own file alone would keep a stale copy of an edited callee. Here a module's stamp hashes its own
source and that of every shadelab module it imports, directly or through others (read from the import
statements, wherever they stand in the file), and of the modules that decide how kernels are compiled
(:data:`COMPILER_MODULES`).

The folder of a module's kernels is named after the module and its stamp, never after the install path:

    ROOT/kernels/<python>-numba<version>/<module>/<stamp>/   (Numba's .nbi index and .nbc data files)

so a second clone or virtual environment of the same sources on the same CPU loads the kernels the first
one compiled, and an edit of one module recompiles only the kernels of the modules that import it.
ROOT is ``$SHADELAB_CACHE_DIR``, else ``$NUMBA_CACHE_DIR``, else ``$XDG_CACHE_HOME/shadelab``
(``~/.cache/shadelab``). Kernels defined outside the package are left to Numba's own locators.

:func:`install` puts the locator first in Numba's list; :mod:`shadelab.brdf.jit` calls it once, before
any kernel of the package is defined. Nothing is deleted automatically: :func:`stale_folders` lists the
stamp folders no current source matches, for ``shadelab warmup --prune``.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import sys
from pathlib import Path

import numba
from numba.core.caching import CacheImpl, _CacheLocator

PACKAGE_ROOT = Path(__file__).resolve().parent
PACKAGE = PACKAGE_ROOT.name
COMPILER_MODULES = ("shadelab.brdf.jit", "shadelab.brdf.specialize", "shadelab.kernel_cache")
"""Modules whose source changes how every kernel is compiled (options, variants, this locator)."""
STAMP_LENGTH = 20  # hex digits of the sha256 stamp in a folder name


def cache_root() -> Path:
    """The folder that holds the package's compiled kernels (see the module docstring)."""
    for variable in ("SHADELAB_CACHE_DIR", "NUMBA_CACHE_DIR"):
        if os.environ.get(variable):
            return Path(os.environ[variable])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "shadelab"


def kernels_root() -> Path:
    """``cache_root()/kernels/<python>-numba<version>``: the folders of this interpreter and Numba."""
    tag = f"py{sys.version_info[0]}{sys.version_info[1]}-numba{numba.__version__}"
    return cache_root() / "kernels" / tag


@functools.cache
def package_modules() -> dict[str, Path]:
    """Every module of the package: dotted name -> source file."""
    modules = {}
    for path in sorted(PACKAGE_ROOT.rglob("*.py")):
        parts = path.relative_to(PACKAGE_ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join((PACKAGE, *parts))] = path
    return modules


_IMPORT = re.compile(
    rb"^[ \t]*(?:from[ \t]+(\.*)([\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#;]*)|import[ \t]+([^\n#;]*))", re.M
)


def _names(clause: bytes) -> list[str]:
    """``a, b as c, (d,\n e)`` -> ["a", "b", "d", "e"]."""
    words = clause.decode().strip("() \t").replace("\n", " ").split(",")
    return [w.split()[0] for w in words if w.strip() and w.strip() != "\\"]


@functools.cache
def _imported_modules(name: str, path: Path) -> frozenset[str]:
    """The package's modules that the source of module ``name`` imports (not transitively), read from
    every import statement in the file (a text match: an import written in a docstring counts too,
    which can only add a dependency). ``from package import module`` counts the module, not the
    package's ``__init__``."""
    modules = package_modules()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for dots, module, clause, plain in _IMPORT.findall(path.read_bytes()):
        if plain:
            found.update(n for n in _names(plain) if n in modules)
            continue
        if dots:
            base = package.split(".")
            base = base[: len(base) - (len(dots) - 1)]
            target = ".".join([*base, module.decode()] if module else base)
        else:
            target = module.decode()
        if target not in modules:
            continue
        names = _names(clause)
        submodules = {f"{target}.{n}" for n in names} & modules.keys()
        found.update(submodules)
        if len(submodules) < len(names):  # names defined in the module itself
            found.add(target)
    return frozenset(found)


@functools.cache
def module_stamp(name: str) -> str:
    """sha256 (hex) of the sources of module ``name``, of every package module it imports, directly or
    through others, and of :data:`COMPILER_MODULES`."""
    modules = package_modules()
    closure, pending = set(COMPILER_MODULES), [name, *COMPILER_MODULES]
    closure.add(name)
    while pending:
        current = pending.pop()
        for imported in _imported_modules(current, modules[current]):
            if imported not in closure:
                closure.add(imported)
                pending.append(imported)
    digest = hashlib.sha256()
    for module in sorted(closure):
        digest.update(module.encode() + b"\0" + modules[module].read_bytes() + b"\0")
    return digest.hexdigest()


def module_of(py_file: str) -> str | None:
    """The dotted name of the package module defined in ``py_file``, or None for any other file."""
    try:
        relative = Path(py_file).resolve().relative_to(PACKAGE_ROOT)
    except (OSError, ValueError):
        return None
    parts = relative.with_suffix("").parts
    if parts and parts[-1] == "__init__":
        parts = parts[:-1]
    name = ".".join((PACKAGE, *parts))
    return name if name in package_modules() else None


def module_folder(name: str) -> Path:
    """The folder of module ``name``'s compiled kernels for its current sources."""
    return kernels_root() / name / module_stamp(name)[:STAMP_LENGTH]


class ModuleStampLocator(_CacheLocator):
    """Numba cache locator for the package's kernels: folder and stamp from :func:`module_stamp`."""

    def __init__(self, py_func, module: str):
        self._lineno = py_func.__code__.co_firstlineno
        self._stamp = module_stamp(module)
        self._path = str(module_folder(module))

    def get_cache_path(self) -> str:
        return self._path

    def get_source_stamp(self) -> str:
        return self._stamp

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        module = module_of(py_file)
        if module is None:
            return None
        locator = cls(py_func, module)
        try:
            locator.ensure_cache_path()
        except OSError:
            return None  # an unwritable cache: the kernel compiles in memory
        return locator


def install() -> None:
    """Put :class:`ModuleStampLocator` first among Numba's cache locators (once; idempotent)."""
    if ModuleStampLocator not in CacheImpl._locator_classes:
        CacheImpl._locator_classes.insert(0, ModuleStampLocator)


def stale_folders() -> list[Path]:
    """Stamp folders under :func:`kernels_root` that no current module's sources match, and folders of
    other Python or Numba versions."""
    root = cache_root() / "kernels"
    if not root.is_dir():
        return []
    current = kernels_root()
    stale = [tag for tag in root.iterdir() if tag.is_dir() and tag != current]
    if current.is_dir():
        for module in current.iterdir():
            if not module.is_dir():
                continue
            keep = module_folder(module.name).name if module.name in package_modules() else None
            stale.extend(f for f in module.iterdir() if f.is_dir() and f.name != keep)
    return sorted(stale)
