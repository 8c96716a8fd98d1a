"""shadelab: reflectance models, local and global illumination."""

import hashlib
import os
import shutil
import time
from pathlib import Path

__version__ = "0.1.0"
STALE_CACHE_DAYS = 30  # cache folders of other source versions unused this long are deleted


def _configure_numba_cache() -> None:
    """Point Numba's on-disk cache at a folder keyed by a hash of this package's sources.

    Numba only checks the timestamp of the file that defines a cached function, not of the functions it
    calls in other modules; keying the folder on every source file makes any change recompile.
    ``NUMBA_CACHE_DIR`` set by the user wins.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    import numba

    root = Path(__file__).parent
    digest = hashlib.sha1(__version__.encode())
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "shadelab"
    current = base / f"numba-{digest.hexdigest()[:16]}"
    numba.config.CACHE_DIR = str(current)
    prune_stale_caches(base, current)


def prune_stale_caches(base: Path, current: Path, max_age_days: float = STALE_CACHE_DAYS) -> list[Path]:
    """Delete the ``numba-*`` folders in ``base`` other than ``current`` that were last used more than
    ``max_age_days`` ago, and mark ``current`` as used now (its modification time).

    Every edit of the sources makes a new folder (tens of MB each), so a working copy would otherwise
    pile them up. Errors are ignored: the cache is never worth failing an import for. Returns the
    folders deleted.
    """
    removed = []
    try:
        if current.is_dir():
            os.utime(current)
        limit = time.time() - max_age_days * 86400.0
        for folder in base.glob("numba-*"):
            if folder != current and folder.is_dir() and folder.stat().st_mtime < limit:
                shutil.rmtree(folder, ignore_errors=True)
                removed.append(folder)
    except OSError:
        pass
    return removed


_configure_numba_cache()


def load_scene(path, **kw):
    """A :class:`~shadelab.scene.types.Scene` from a TOML scene or a mesh file (OBJ, PLY, STL, OFF, glTF)."""
    from .scene import load_scene as _load

    return _load(path, **kw)


def render(scene, **overrides):
    """Render a scene -> float32 (H, W, 3) linear radiance. Overrides: any [render] or [camera] key."""
    from .api import render as _render

    return _render(scene, **overrides)


def save_image(path, image, **kw):
    """Write PNG (sRGB, tone mapped), EXR (linear float) or NPY by extension, atomically."""
    from .image import save_image as _save

    return _save(path, image, **kw)


def __getattr__(name: str):
    """``shadelab.sweep``, imported on first use: the package :mod:`shadelab.sweep`, which is callable,
    ``shadelab.sweep(sweep_file, out_dir, ...)`` (see :func:`shadelab.sweep.run.sweep`)."""
    if name == "sweep":
        from . import sweep

        return sweep
    raise AttributeError(f"module 'shadelab' has no attribute {name!r}")


__all__ = ["load_scene", "render", "save_image", "sweep", "__version__"]
