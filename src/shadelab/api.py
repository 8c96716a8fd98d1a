"""``shadelab.render``: apply overrides to a scene and hand it to the integrator it names."""

from __future__ import annotations

import dataclasses

import numpy as np

from . import validate
from .errors import ShadelabError
from .scene.types import Camera, RenderSettings, Scene
from .validate import RENDER_CHOICES

_RENDER_KEYS = {f.name for f in dataclasses.fields(RenderSettings)}
_CAMERA_KEYS = {f.name for f in dataclasses.fields(Camera)}
INTEGRATORS = RENDER_CHOICES["integrator"]
SAMPLERS = RENDER_CHOICES["sampler"]  # shadelab.trace.sampler.SAMPLERS, without importing the tracer


def with_overrides(scene: Scene, **overrides) -> Scene:
    """A copy of ``scene`` with any ``[render]`` or ``[camera]`` key replaced.

    ``resolution=(w, h)`` (or ``width=`` / ``height=``) changes the camera; ``brdf=`` replaces every
    material's BRDF with ``shadelab.brdf.from_spec(value)`` (a spec dict or a preset/model name).
    Every value is checked by :func:`shadelab.validate.render_value` (ShadelabError naming the key).
    """
    render_kw, camera_kw = {}, {}
    materials = scene.materials
    for key, value in overrides.items():
        if value is None:
            continue
        value = validate.render_value(key, value, f"[{'render' if key in _RENDER_KEYS else 'camera'}] {key}")
        if key in ("width", "height"):
            w, h = camera_kw.get("resolution", scene.camera.resolution)
            camera_kw["resolution"] = (value, h) if key == "width" else (w, value)
        elif key == "brdf":
            from .brdf import from_spec

            brdf = from_spec(value if isinstance(value, dict) else {"brdf": value})
            materials = tuple(dataclasses.replace(m, brdf=brdf) for m in materials)
        elif key in _RENDER_KEYS:
            render_kw[key] = value
        elif key in _CAMERA_KEYS:
            camera_kw[key] = value
        else:
            import difflib

            known = sorted(_RENDER_KEYS | _CAMERA_KEYS | {"width", "height", "brdf"})
            near = difflib.get_close_matches(key, known, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise ShadelabError(f"unknown render override {key!r}{hint}; known: {', '.join(known)}")
    settings = dataclasses.replace(scene.render, **render_kw)
    validate.render_settings(settings)
    camera = dataclasses.replace(scene.camera, **camera_kw)
    return dataclasses.replace(scene, render=settings, camera=camera, materials=materials)


def render_outputs(scene: Scene, progress: bool = False, aux: bool = False, **overrides):
    """Render and return the integrator's full result object: the image, and its auxiliary buffers
    (the rasterizer's always; the tracers' variance, albedo and normal when ``aux``). The scene and
    its sizes are checked first (:func:`shadelab.validate.scene_contents` and ``render_budget``).
    ``progress`` shows a progress bar, and says on stderr when kernels are compiled (first run only)."""
    from .compilation import compile_notice

    scene = with_overrides(scene, **overrides)
    validate.scene_contents(scene)
    validate.render_budget(scene, aux=aux)
    with compile_notice(enabled=progress):
        if scene.render.integrator == "raster":
            from .raster import render_raster

            return render_raster(scene, progress=progress)
        from .trace import render_trace

        return render_trace(scene, progress=progress, aux=aux)


def render(scene: Scene, **overrides) -> np.ndarray:
    """float32 (H, W, 3) linear radiance, row 0 at the top. See :func:`with_overrides`."""
    return render_outputs(scene, **overrides).image
