"""Big scenes: time to the first sample and peak memory, side by side with Mitsuba 3 when it is installed.

    python benchmarks/scale.py               # 0.1M, 1.3M and 10M triangles
    python benchmarks/scale.py --skip-10m    # without the 10M case (minutes and gigabytes)
    python benchmarks/scale.py --sizes 10M   # one size

A unit sphere (written to a PLY in a temporary folder) scaled 0.4 and placed where benchmarks/path.py
puts its scale test's icosphere, inside the shipped Cornell box with its area lamp: trimesh icospheres
of subdivisions 6 (81,920 triangles) and 8 (1,310,720), and for 10M a latitude-longitude sphere of 2048
columns and 2561 bands (10,485,760 triangles; an icosphere has 5.2M or 21M). All are closed and convex.

Each figure comes from a fresh process (the kernels already compiled on disk: an untimed first round
on the smallest size makes sure of it, for both renderers):

- shadelab path: importing shadelab's scene and trace modules (and through them NumPy and Numba),
  ``load_scene`` of the scene file (trimesh imported and reading the box's OBJ files, plyfile the
  PLY), the preparation for the tracers (the BVH; a 64 x 64 1-spp image is too few samples a face
  for the culling structures, ``shadelab.trace.prepare.CULLING_SAMPLES_PER_FACE``) and the first
  64 x 64, 1-spp path-traced image; three
  times: a first process, whose mesh file and preparation are computed and written to a store
  folder of the benchmark's own (:mod:`shadelab.preparation_store`), a second that reads them there,
  and ("new mesh") one whose store holds only the box's files, read by an earlier render of the
  shipped box (the PLY is then read without importing trimesh, :mod:`shadelab.scene.ply`);
- shadelab raster: the imports, ``load_scene`` and the first 64 x 64 rasterized frame; with the
  store off (trimesh reads the box's files), with only the box's files stored ("new mesh"), and
  reading the mesh file's entry that "path" wrote;
- Mitsuba 3 (llvm_ad_rgb): ``import mitsuba`` and ``set_variant``, ``load_dict`` of its own Cornell box
  plus the same PLY with the same transform (reads the PLY, builds its acceleration structure) and
  its first 64 x 64, 1-spp render;

with wall seconds, CPU seconds (user + sys of all threads) and the peak resident memory (ru_maxrss).
The totals count from the end of the imports (``load_scene`` / ``load_dict`` to the first image);
"with imports" adds them.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from path import ICOSPHERE_CENTRE, SCENES, mitsuba_module  # noqa: E402

SCALE = 0.4
RESOLUTION = 64
SIZES = {"0.1M": ("ico", 6), "1.3M": ("ico", 8), "10M": ("latlong", 2048, 2561)}
WARM_UP = "0.1M"  # the size of the untimed first round


def icosphere_arrays(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """(positions (V, 3), faces (F, 3)) of trimesh's unit icosphere (20 4^subdivisions faces)."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    return np.asarray(sphere.vertices), np.asarray(sphere.faces, np.int64)


def latlong_arrays(columns: int, bands: int) -> tuple[np.ndarray, np.ndarray]:
    """(positions (V, 3), faces (F, 3)) of a unit sphere from ``bands`` rings of latitude (the poles
    one vertex each) and ``columns`` meridians: 2 columns (bands - 1) faces, wound outward."""
    theta = np.pi * np.arange(1, bands) / bands
    phi = 2.0 * np.pi * np.arange(columns) / columns
    ring = np.stack(
        [np.sin(theta)[:, None] * np.cos(phi), np.broadcast_to(np.cos(theta)[:, None], (bands - 1, columns)),
         np.sin(theta)[:, None] * np.sin(phi)], axis=-1,
    )  # fmt: skip
    positions = np.concatenate([[[0.0, 1.0, 0.0]], ring.reshape(-1, 3), [[0.0, -1.0, 0.0]]])
    south = len(positions) - 1
    c = np.arange(columns)
    r = np.arange(bands - 2)[:, None]
    a, b = 1 + r * columns + c, 1 + r * columns + (c + 1) % columns
    d, e = a + columns, b + columns
    last = 1 + (bands - 2) * columns
    faces = np.concatenate([
        np.stack([np.zeros(columns, np.int64), 1 + c, 1 + (c + 1) % columns], axis=1),
        np.stack([a, b, e], axis=-1).reshape(-1, 3), np.stack([a, e, d], axis=-1).reshape(-1, 3),
        np.stack([np.full(columns, south), last + (c + 1) % columns, last + c], axis=1),
    ])  # fmt: skip
    p0, p1, p2 = (positions[faces[:, k]] for k in range(3))
    inward = np.einsum("ij,ij->i", np.cross(p1 - p0, p2 - p0), p0 + p1 + p2) < 0
    faces[inward] = faces[inward][:, [0, 2, 1]]
    return positions, faces


def write_ply(path: str, positions: np.ndarray, faces: np.ndarray) -> None:
    """A binary little-endian PLY with float64 positions and float32 unit vertex normals (radial, of a
    unit sphere centred at the origin)."""
    normals = positions / np.linalg.norm(positions, axis=1, keepdims=True)
    vertex = np.empty(len(positions), [("p", "<f8", 3), ("n", "<f4", 3)])
    vertex["p"], vertex["n"] = positions, normals
    face = np.empty(len(faces), [("k", "u1"), ("i", "<i4", 3)])
    face["k"], face["i"] = 3, faces
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(positions)}\nproperty double x\nproperty double y\nproperty double z\n"
        "property float nx\nproperty float ny\nproperty float nz\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    with open(path, "wb") as out:
        out.write(header.encode())
        out.write(vertex.tobytes())
        out.write(face.tobytes())


def scene_folder(folder: str, ply: str) -> str:
    """The shipped Cornell box copied into ``folder`` with the icosphere PLY as one more object;
    returns the scene file's path."""
    box = next(p for p in SCENES if p.exists()).parent
    shutil.copytree(box, folder, dirs_exist_ok=True)
    scene = os.path.join(folder, "scene.toml")
    with open(scene, "a") as f:
        f.write(
            f'\n[[objects]]\nmesh = "{os.path.basename(ply)}"\nmaterial = "white"\nscale = {SCALE}\n'
            f"translate = [{', '.join(str(c) for c in ICOSPHERE_CENTRE)}]\n"
        )
    return scene


def _clock() -> tuple[float, float]:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return time.perf_counter(), usage.ru_utime + usage.ru_stime


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure_shadelab(scene_file: str, integrator: str) -> dict:
    """One fresh process's figures: imports, load, preparation (path only) and first image, wall and CPU."""
    start = _clock()
    import shadelab
    import shadelab.scene
    import shadelab.trace  # noqa: F401
    from shadelab.api import with_overrides

    marks = [_clock()]
    scene = shadelab.load_scene(scene_file)
    marks.append(_clock())
    scene = with_overrides(scene, integrator=integrator, resolution=(RESOLUTION, RESOLUTION), spp=1)
    if integrator == "path":
        from shadelab.trace import render_trace
        from shadelab.trace.prepare import prepare_scene

        prepared = prepare_scene(scene)
        marks.append(_clock())
        image = render_trace(scene, prepared=prepared).image
    else:
        image = shadelab.render(scene)
    marks.append(_clock())
    assert np.asarray(image).mean() > 0
    return _figures(start, marks)


def measure_mitsuba(ply: str) -> dict:
    """One fresh process's figures for Mitsuba 3 LLVM: import, load_dict (PLY read and build), first
    render."""
    start = _clock()
    mi = mitsuba_module()
    mi.set_variant("llvm_ad_rgb")
    from path import mitsuba_cornell

    marks = [_clock()]
    d = mitsuba_cornell(mi, RESOLUTION, 1, 8)
    d["icosphere"] = {
        "type": "ply",
        "filename": ply,
        "bsdf": {"type": "ref", "id": "white"},
        "to_world": mi.ScalarTransform4f().translate(list(ICOSPHERE_CENTRE)).scale(SCALE),
    }
    scene = mi.load_dict(d)
    marks.append(_clock())
    image = np.array(mi.render(scene, spp=1))
    marks.append(_clock())
    assert image.mean() > 0
    return _figures(start, marks)


def _figures(start, marks) -> dict:
    steps = [(b[0] - a[0], b[1] - a[1]) for a, b in zip(marks, marks[1:], strict=False)]
    return {
        "import": (marks[0][0] - start[0], marks[0][1] - start[1]),
        "steps": steps,
        "wall": marks[-1][0] - marks[0][0],
        "cpu": marks[-1][1] - marks[0][1],
        "peak_mb": _peak_mb(),
    }


def run_fresh(kind: str, target: str, store: str | None = None) -> dict | None:
    """Run one measurement in a fresh interpreter (shadelab's preparations kept in the folder
    ``store``, else not kept); None when it failed (its error is printed)."""
    env = {**os.environ, "SHADELAB_PREPARATION_STORE": store or "0"}
    done = subprocess.run(
        [sys.executable, __file__, "--measure", kind, target],
        capture_output=True,
        text=True,
        check=False,
        env=env,
    )
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if done.returncode != 0 or not lines:
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
        print(f"  {kind}: failed ({tail[0]})")
        return None
    return json.loads(lines[-1])


def _cell(fig: dict | None) -> str:
    if fig is None:
        return "-"
    iw, ic = fig["import"]
    return (
        f"{fig['wall']:.2f} s ({fig['cpu']:.2f} CPU), {fig['peak_mb']:.0f} MB; with imports"
        f" {fig['wall'] + iw:.2f} s (import {iw:.2f} s, {ic:.2f} CPU)"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-10m", action="store_true", help="leave out the 10M-triangle case")
    parser.add_argument("--sizes", default=",".join(SIZES), help=f"some of {', '.join(SIZES)}")
    parser.add_argument("--no-mitsuba", action="store_true")
    parser.add_argument("--measure", nargs=2, metavar=("KIND", "TARGET"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.measure:
        kind, target = args.measure
        if kind == "ply":
            size, ply = target.split(":", 1)
            kind, *shape = SIZES[size]
            write_ply(ply, *(icosphere_arrays(*shape) if kind == "ico" else latlong_arrays(*shape)))
            return 0
        fig = measure_mitsuba(target) if kind == "mitsuba" else measure_shadelab(target, kind)
        print(json.dumps(fig))
        return 0
    mitsuba = not args.no_mitsuba and mitsuba_module() is not None
    if not args.no_mitsuba and not mitsuba:
        print("mitsuba: not installed (pip install mitsuba); shadelab alone")
    sizes = [s for s in args.sizes.split(",") if not (args.skip_10m and s == "10M")]
    unknown = [s for s in sizes if s not in SIZES]
    if unknown:
        parser.error(f"--sizes: {', '.join(unknown)}: expected some of {', '.join(SIZES)}")
    kinds = ["path", "raster"] + (["mitsuba"] if mitsuba else [])
    with tempfile.TemporaryDirectory(prefix="shadelab-scale-") as tmp:
        cases = {}
        for size in dict.fromkeys([WARM_UP] + sizes):
            folder = os.path.join(tmp, size)
            ply = os.path.join(folder, "icosphere.ply")
            os.makedirs(folder)
            # written by a child process: a parent's peak memory would be its children's ru_maxrss floor
            subprocess.run([sys.executable, __file__, "--measure", "ply", f"{size}:{ply}"], check=True)
            n = (
                20 * 4 ** SIZES[size][1]
                if SIZES[size][0] == "ico"
                else 2 * SIZES[size][1] * (SIZES[size][2] - 1)
            )
            cases[size] = (n, ply, scene_folder(folder, ply))
        _, ply, scene = cases[WARM_UP]
        for kind in kinds:  # compiled kernels on disk for both renderers before anything is timed
            run_fresh(kind, ply if kind == "mitsuba" else scene)
        stores = {size: os.path.join(tmp, size, "store") for size in sizes}
        # a store that has read the shipped box's files once (as after rendering the shipped example),
        # for the icosphere added to a scene whose other files were read before
        box_stores = {
            (size, kind): os.path.join(tmp, size, f"box-store-{kind}") for size in sizes for kind in kinds
        }
        box_scene = str(next(p for p in SCENES if p.exists()))
        for size in sizes:
            for kind in ("path", "raster"):
                run_fresh("path", box_scene, box_stores[size, kind])
        load = os.getloadavg()[0]
        print(f"{os.cpu_count()} CPUs, load average {load:.1f}; {RESOLUTION} x {RESOLUTION}, 1 spp")
        print("wall s (CPU s), peak MB; each a fresh process, load_scene / load_dict to the first image")
        for size in sizes:
            n, ply, scene = cases[size]
            figs = {
                # store off for raster: its first frame as a new file's, the mesh read by trimesh
                kind: run_fresh(
                    kind, ply if kind == "mitsuba" else scene, stores[size] if kind == "path" else None
                )
                for kind in kinds
            }
            figs["path, new mesh"] = run_fresh(
                "path", scene, box_stores[size, "path"]
            )  # the box's files stored
            figs["raster, new mesh"] = run_fresh("raster", scene, box_stores[size, "raster"])
            figs["path, stored"] = run_fresh("path", scene, stores[size])  # reads what "path" wrote
            figs["raster, stored"] = run_fresh("raster", scene, stores[size])  # the mesh file's part of it
            print(f"{size} ({n:,} triangles + the box's 36)")
            for name in ("path", "path, new mesh", "path, stored"):
                path = figs[name]
                if path is not None:
                    (lw, lc), (pw, pc), (rw, rc) = path["steps"]
                    print(
                        f"  shadelab {name:16s} {_cell(path)}: load {lw:.2f} ({lc:.2f}), prepare {pw:.2f}"
                        f" ({pc:.2f}), first image {rw:.2f} ({rc:.2f})"
                    )
            for name in ("raster", "raster, new mesh", "raster, stored"):
                print(f"  shadelab {name:16s} {_cell(figs[name])}")
            if mitsuba:
                mit = figs["mitsuba"]
                line = f"  mitsuba llvm              {_cell(mit)}"
                if mit is not None:
                    (bw, bc), (rw, rc) = mit["steps"]
                    line += f": load + build {bw:.2f} ({bc:.2f}), first image {rw:.2f} ({rc:.2f})"
                    for name in ("path", "path, new mesh", "path, stored"):
                        if figs[name] is not None:
                            line += f"; shadelab {name} / mitsuba {figs[name]['wall'] / mit['wall']:.1f}x"
                print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
