"""The ``shadelab render`` and ``shadelab compare`` subcommands.

``render`` renders one scene (a TOML scene or a bare mesh file) with any integrator and writes one image;
``compare`` renders every combination of shading modes, BRDFs and integrators into one labelled grid, or
(``--terms``) the lecture's strip "ambient + diffuse + specular = Phong".
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import numpy as np

from . import interrupts, validate
from .errors import ShadelabError
from .interrupts import Interrupted

SHADINGS = validate.RENDER_CHOICES["shading"]
INTEGRATORS = validate.RENDER_CHOICES["integrator"]


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", help="a .toml scene or a mesh file (.obj, .ply, .stl, .off, .gltf, .glb)")
    p.add_argument("-o", "--output", required=True, help="output image (.png, .exr or .npy)")
    p.add_argument("--spp", type=int, help="samples per pixel (raster: supersampling)")
    p.add_argument("--width", type=int, help="image width in pixels")
    p.add_argument("--height", type=int, help="image height in pixels")
    p.add_argument("--max-depth", type=int, dest="max_depth", help="path segments (tracers)")
    p.add_argument("--seed", type=int, help="random seed (tracers)")
    p.add_argument("--sampler", help="stratified | independent (tracers)")
    p.add_argument("--tonemap", help="clamp | reinhard | aces (PNG output only)")
    p.add_argument("--shadows", action="store_true", default=None, help="raster: shadow rays to each light")


def add_render_parser(sub) -> None:
    """Register ``shadelab render``."""
    p = sub.add_parser("render", help="render a scene to an image", description="Render a scene to an image.")
    _add_common(p)
    p.add_argument("--shading", help="flat | gouraud | phong (raster only)")
    p.add_argument("--brdf", help="replace every material's BRDF: a model or preset name, or a JSON spec")
    p.add_argument("--integrator", help="raster | whitted | path")
    p.add_argument(
        "--aux",
        action="store_true",
        help="also write OUT's auxiliary buffers to STEM.aux.exr: depth, normal, face id (raster); "
        "variance, albedo, normal (tracers)",
    )
    from .sweep.split import add_split_arguments

    add_split_arguments(p)
    p.set_defaults(func=run_render)


def add_compare_parser(sub) -> None:
    """Register ``shadelab compare``."""
    p = sub.add_parser(
        "compare",
        help="render combinations of shading / BRDF / integrator into a labelled grid",
        description="Render every combination of the given shading modes, BRDFs and integrators into one "
        "labelled grid (rows: BRDF x integrator, columns: shading), or with --terms the strip "
        "ambient + diffuse + specular = Phong (one row per shading mode).",
    )
    _add_common(p)
    p.add_argument(
        "--shading", help="comma-separated list, e.g. flat,gouraud,phong (raster rows; default: the scene's)"
    )
    p.add_argument("--brdf", help="comma-separated BRDF model or preset names (default: the scene's)")
    p.add_argument("--integrator", default="raster", help="comma-separated list, e.g. raster,path")
    p.add_argument(
        "--terms", action="store_true", help="ambient | diffuse | specular | their sum, per shading"
    )
    p.set_defaults(func=run_compare)


def _split(value: str | None, option: str, choices=None) -> list:
    if value is None:
        return [None]
    items = [v.strip() for v in value.split(",") if v.strip()]
    if not items:
        raise ShadelabError(f"{option} = {value!r}: expected a comma-separated list")
    for item in items:
        if choices is not None and item not in choices:
            raise ShadelabError(f"{option} = {item!r}: expected one of {', '.join(choices)}")
    return items


def _brdf_value(value: str | None):
    if value is None or not value.lstrip().startswith("{"):
        return value
    try:
        spec = json.loads(value)
    except json.JSONDecodeError as e:
        raise ShadelabError(f"--brdf {value!r}: not valid JSON ({e.msg})") from None
    except RecursionError:
        raise ShadelabError("--brdf: JSON nested too deeply") from None
    if not isinstance(spec, dict):
        raise ShadelabError(f"--brdf {value!r}: expected a JSON object")
    return spec


def check_output_path(path: str, tonemap: str | None = None) -> None:
    """Refuse an output path that cannot be written, before spending time on rendering."""
    from .validate import output_path

    output_path(path, "-o", tonemap)


OPTION_NAMES = {"max_depth": "--max-depth"}


def check_options(overrides: dict) -> None:
    """The numeric and name options, each checked and named as given (``--spp``), before loading."""
    from .validate import render_value

    for key, value in overrides.items():
        if value is not None:
            render_value(key, value, OPTION_NAMES.get(key, f"--{key}"))


def _common_overrides(args) -> dict:
    return {
        "spp": args.spp,
        "width": args.width,
        "height": args.height,
        "max_depth": args.max_depth,
        "seed": args.seed,
        "sampler": args.sampler,
        "tonemap": args.tonemap,
        "shadows": args.shadows,
    }


def _load(path: str):
    from .scene import load_scene

    return load_scene(path)


def run_render(args) -> int:
    """``shadelab render``: returns the exit code (errors raise ShadelabError)."""
    from .api import render_outputs, with_overrides
    from .image import save_image

    check_output_path(args.output, args.tonemap)
    overrides = dict(_common_overrides(args), shading=args.shading, integrator=args.integrator)
    check_options(overrides)
    overrides["brdf"] = _brdf_value(args.brdf)
    scene = _load(args.scene)
    final = with_overrides(scene, **overrides)
    validate.scene_contents(final)
    validate.render_budget(final, aux=bool(args.aux))
    if args.split or args.workers or args.scheduler:
        from .sweep.split import run_split_render

        return run_split_render(args, overrides, final.render.tonemap)
    width, height = final.camera.resolution
    triangles = sum(len(m.faces) for m in final.meshes)
    settings = final.render
    what = f"integrator {settings.integrator}"
    what += (
        f", shading {settings.shading}"
        if settings.integrator == "raster"
        else f", max depth {settings.max_depth}"
    )
    print(
        f"rendering {args.scene}: {width}x{height}, {settings.spp} spp, {what}, {triangles} triangles",
        flush=True,
    )
    if args.shading is not None and settings.integrator != "raster":
        print(
            f"note: --shading {args.shading} applies to the rasterizer only; the {settings.integrator} "
            "tracer shades every hit point with its interpolated normal",
            file=sys.stderr,
        )
    start = time.perf_counter()
    result = render_outputs(scene, progress=True, aux=bool(args.aux), **overrides)
    seconds = time.perf_counter() - start
    if getattr(result, "interrupted", False):
        raise Interrupted(
            f"after {result.spp} of {settings.spp} samples per pixel; {args.output} not written"
        )
    interrupts.check()
    save_image(args.output, result.image, tonemap=settings.tonemap)
    print(f"rendered in {seconds:.2f} s -> {args.output}")
    if args.aux:
        print(f"auxiliary buffers -> {write_aux(args.output, result)}")
    return 0


def aux_path(output: str) -> str:
    """``out.png`` -> ``out.aux.exr``."""
    return os.path.splitext(output)[0] + ".aux.exr"


def write_aux(output: str, result) -> str:
    """Write a render result's auxiliary buffers as EXR layers beside ``output``; returns the path.

    Raster: depth (metres along the view axis; background written as 0), normal, face_id (-1 =
    background). Tracers: variance of the pixel mean, first-hit albedo and normal.
    """
    from .image import save_channels

    channels = {"RGB": result.image}
    for name in ("depth", "normal", "face_id", "variance", "albedo"):
        value = getattr(result, name, None)
        if value is not None:
            value = np.asarray(value, dtype=np.float32)
            channels[name] = np.where(np.isfinite(value), value, 0.0)
    path = aux_path(output)
    save_channels(path, channels)
    return path


def _terms_variants(scene):
    """The scene split into its ambient, diffuse and specular terms: (label, scene) pairs, then the sum."""
    from .brdf import from_spec

    ambient_lights = tuple(light for light in scene.lights if light.kind == "ambient")
    direct_lights = tuple(light for light in scene.lights if light.kind != "ambient")

    def part(keep: str):
        materials = []
        for m in scene.materials:
            name, params = m.brdf.name, {k: v for k, v in m.brdf.params.items()}
            params["brdf"] = name
            if name in ("phong", "blinn-phong"):
                zero = "ks" if keep == "diffuse" else "kd"
                params[zero] = 0.0
            elif name == "lambert":
                if keep == "specular":
                    params["albedo"] = 0.0
            else:
                raise ShadelabError(
                    f"--terms: material {m.name!r} has brdf {name!r}; "
                    "the terms need phong, blinn-phong or lambert materials"
                )
            materials.append(dataclasses.replace(m, brdf=from_spec(params), emission=np.zeros(3)))
        return dataclasses.replace(scene, materials=tuple(materials), lights=direct_lights)

    return [
        ("ambient", dataclasses.replace(scene, lights=ambient_lights)),
        ("diffuse", part("diffuse")),
        ("specular", part("specular")),
        ("= sum", scene),
    ]


def run_compare(args) -> int:
    """``shadelab compare``: render the combinations and write the labelled grid."""
    from tqdm import tqdm

    from .api import render_outputs, with_overrides
    from .image import labelled_grid, save_image
    from .image.srgb import srgb_decode

    check_output_path(args.output, args.tonemap)
    shadings = _split(args.shading, "--shading", SHADINGS)
    integrators = _split(args.integrator, "--integrator", INTEGRATORS)
    brdfs = _split(args.brdf, "--brdf")
    common = _common_overrides(args)
    check_options(common)
    scene = _load(args.scene)
    for integrator in integrators:
        final = with_overrides(scene, integrator=integrator, **common)
        validate.scene_contents(final)
        validate.render_budget(final)
    tonemap = with_overrides(scene, **common).render.tonemap
    start = time.perf_counter()
    if args.terms:
        variants = _terms_variants(with_overrides(scene, brdf=brdfs[0], **common))
        rows, row_labels = [], []
        for shading in tqdm(shadings, desc="compare", leave=False, delay=1.0):
            rows.append([render_outputs(s, shading=shading, integrator="raster").image for _, s in variants])
            row_labels.append(shading or scene.render.shading)
        col_labels = [label for label, _ in variants]
    else:
        combos = [(b, i) for b in brdfs for i in integrators]
        traced = {i: with_overrides(scene, integrator=i).render.integrator != "raster" for i in integrators}
        if all(traced.values()):  # shading applies to the rasterizer only: one column
            if args.shading is not None:
                print(
                    f"note: --shading {args.shading} applies to the rasterizer only; the tracers shade "
                    "every hit point with its interpolated normal",
                    file=sys.stderr,
                )
            shadings = [None]
        rows, row_labels = [], []
        bar = tqdm(total=len(combos), desc="compare", unit="row", leave=False, delay=1.0)
        for brdf, integrator in combos:
            # a tracer row holds one image, in the first column; its other cells stay empty
            row = [
                render_outputs(scene, shading=shading, integrator=integrator, brdf=brdf, **common).image
                if not traced[integrator] or k == 0
                else None
                for k, shading in enumerate(shadings)
            ]
            bar.update(1)
            rows.append(row)
            label = " / ".join(x for x in (brdf, integrator) if x is not None)
            row_labels.append(label or "scene")
        bar.close()
        if all(traced.values()):
            col_labels = ["shaded per hit point"]
        elif any(traced.values()):
            col_labels = [f"{s or scene.render.shading} (raster)" for s in shadings]
        else:
            col_labels = [s or scene.render.shading for s in shadings]
    grid = labelled_grid(rows, row_labels=row_labels, col_labels=col_labels, tonemap=tonemap)
    interrupts.check()
    save_image(args.output, srgb_decode(grid / 255.0))
    cells = sum(c is not None for r in rows for c in r)
    print(f"compared {cells} images of {args.scene} in {time.perf_counter() - start:.2f} s -> {args.output}")
    return 0
