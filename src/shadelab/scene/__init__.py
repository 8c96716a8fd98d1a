"""Scenes: the TOML scene format and mesh files -> :class:`Scene` (world space, SI units, linear RGB)."""

from .geometry import MergedGeometry, merge_meshes
from .loader import load_scene
from .types import Camera, Light, Material, Mesh, RenderSettings, Scene

__all__ = [
    "Camera",
    "Light",
    "Material",
    "Mesh",
    "MergedGeometry",
    "RenderSettings",
    "Scene",
    "load_scene",
    "merge_meshes",
]
