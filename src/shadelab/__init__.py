"""shadelab: reflectance models, local and global illumination."""

import hashlib
import os
from pathlib import Path

__version__ = "0.1.0"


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
    numba.config.CACHE_DIR = str(base / f"numba-{digest.hexdigest()[:16]}")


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


__all__ = ["load_scene", "render", "save_image", "__version__"]
