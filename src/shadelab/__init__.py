"""shadelab: reflectance models, local and global illumination."""

__version__ = "0.1.0"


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
        import importlib

        return importlib.import_module(".sweep", __name__)
    raise AttributeError(f"module 'shadelab' has no attribute {name!r}")


__all__ = ["load_scene", "render", "save_image", "sweep", "__version__"]
