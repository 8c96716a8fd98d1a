"""Path tracer speed and noise on the Cornell box, side by side with Mitsuba 3 when it is installed.

    python benchmarks/path.py                 # 256 x 256, 64 spp, max_depth 8
    python benchmarks/path.py --ref-spp 4096  # spp of the cached high-sample reference (first run)
    python benchmarks/path.py --make-test-reference   # writes tests/data/trace/cornell-32x32-8192spp.npy
    python benchmarks/path.py --depths        # only the time per max_depth 1, 2, 3, 4, 5, 8, both renderers
    python benchmarks/path.py --rounds 8      # only the samplers of both renderers, 8 alternating rounds

Prints the render time after a first (compiling) run, samples per second, the RMSE against a
high-sample reference image (cached under benchmarks/.cache/; rendered by Mitsuba's LLVM variant when
available, else by shadelab) and time x MSE (the time to a given noise, up to a constant), for both
of shadelab's samplers and for Mitsuba's independent (its default), ldsampler (the construction of
shadelab's stratified sampler) and multijitter samplers; the fewest stratified samples per pixel that
reach the noise of Mitsuba LLVM's independent render (equal-noise time); then the cost ratio of the box plus a
1.3M-triangle icosphere (subdivisions 8) over the plain box, with Mitsuba's own ratio for the same
icosphere in its box when it is installed.
Mitsuba runs with a box pixel filter so that both estimate the same image.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "benchmarks" / ".cache"
SCENES = (
    ROOT.parent / "shared" / "scenes" / "cornell-box" / "scene.toml",
    ROOT / "tests" / "data" / "trace" / "cornell-box" / "scene.toml",
)
# the newest libLLVM first; Mitsuba 3.9's LLVM variant needs LLVM 17 or newer ("Cannot select" fminimum
# with Debian 12's LLVM 15 and 16), Mitsuba 3.8 runs on 15 and 16
LLVM_CANDIDATES = tuple(
    f"/usr/lib/x86_64-linux-gnu/{name}"
    for version in (19, 18, 17, 16, 15)
    for name in (f"libLLVM-{version}.so.1", f"libLLVM-{version}.so", f"libLLVM.so.{version}.1")
)


def cornell_scene(resolution: int, spp: int, max_depth: int, seed: int = 0):
    from shadelab.api import with_overrides
    from shadelab.scene import load_scene

    path = next(p for p in SCENES if p.exists())
    return with_overrides(
        load_scene(str(path)), resolution=(resolution, resolution), spp=spp, max_depth=max_depth, seed=seed
    )


ICOSPHERE_CENTRE = (0.33, -0.1, 0.38)  # resting on the small box (the same [-1, 1] box as Mitsuba's)
ICOSPHERE_RADIUS = 0.3


def icosphere(subdivisions: int = 8):
    """The scale test's icosphere (20 4^s triangles) in place, as a trimesh."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=ICOSPHERE_RADIUS)
    sphere.vertices += np.array(ICOSPHERE_CENTRE)
    return sphere


def with_icosphere(scene, subdivisions: int = 8):
    """The box plus a white icosphere (20 4^s triangles) resting on the small box."""
    from shadelab.scene.types import Mesh

    sphere = icosphere(subdivisions)
    white = next(i for i, m in enumerate(scene.materials) if m.name == "white")
    mesh = Mesh(
        "icosphere",
        np.asarray(sphere.vertices),
        np.asarray(sphere.vertex_normals),
        np.asarray(sphere.faces),
        np.full(len(sphere.faces), white, np.int32),
    )
    return dataclasses.replace(scene, meshes=scene.meshes + (mesh,))


def timed_render(scene, repeats: int = 1, prepared=None):
    from shadelab.trace import render_trace

    best, result = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = render_trace(scene, prepared=prepared)
        best = min(best, time.perf_counter() - t0)
    return result, best


def mitsuba_module():
    if "DRJIT_LIBLLVM_PATH" not in os.environ:
        for candidate in LLVM_CANDIDATES:
            if os.path.exists(candidate):
                os.environ["DRJIT_LIBLLVM_PATH"] = candidate
                break
    try:
        import mitsuba as mi
    except ImportError:
        return None
    return mi


def mitsuba_llvm(mi):
    """``mi`` with its llvm_ad_rgb variant set, or None (no Mitsuba, or no LLVM variant: then it says so)."""
    if mi is not None and "llvm_ad_rgb" not in mi.variants():
        print("mitsuba: no llvm_ad_rgb variant; shadelab alone")
        mi = None
    if mi is not None:
        mi.set_variant("llvm_ad_rgb")
    return mi


def mitsuba_cornell(mi, resolution: int, spp: int, max_depth: int, sampler: str = "independent") -> dict:
    """Mitsuba's own Cornell box as a scene dict, set up like ours (box pixel filter) for the current
    variant; sampler : Mitsuba's sampler plugin ("independent" is its default, "ldsampler" the
    construction of shadelab's stratified sampler, a padded (0, 2)-sequence)."""
    scene_dict = mi.cornell_box()
    scene_dict["sensor"]["film"]["width"] = resolution
    scene_dict["sensor"]["film"]["height"] = resolution
    scene_dict["sensor"]["film"]["rfilter"] = {"type": "box"}
    scene_dict["sensor"]["sampler"] = {"type": sampler, "sample_count": spp}
    scene_dict["integrator"]["max_depth"] = max_depth
    return scene_dict


def mitsuba_render(
    mi,
    variant: str,
    resolution: int,
    spp: int,
    max_depth: int,
    seed: int = 0,
    sampler: str = "independent",
    renders: int = 2,
):
    """(image (H, W, 3) float32, seconds of the last of ``renders`` renders) for Mitsuba's own Cornell
    box (the first of two compiles its kernels)."""
    mi.set_variant(variant)
    scene = mi.load_dict(mitsuba_cornell(mi, resolution, spp, max_depth, sampler))
    times = []
    for _ in range(renders):
        t0 = time.perf_counter()
        image = np.array(mi.render(scene, spp=spp, seed=seed))
        times.append(time.perf_counter() - t0)
    return image[..., :3].astype(np.float32), times[-1]


def mitsuba_scale_ratio(mi, args, pairs: int) -> tuple[np.ndarray, float, float] | None:
    """Mitsuba LLVM's own cost of the same addition: its Cornell box (the same [-1, 1] box as ours) with the
    icosphere of :func:`with_icosphere` (same centre and radius, white), over the plain box. Returns the
    ratios of alternating pairs and the median seconds of each scene, or None without the LLVM variant."""
    import tempfile

    if "llvm_ad_rgb" not in mi.variants():
        return None
    mi.set_variant("llvm_ad_rgb")

    def load(with_sphere: bool, folder: str):
        d = mitsuba_cornell(mi, args.resolution, args.spp, args.max_depth)
        if with_sphere:
            path = os.path.join(folder, "icosphere.ply")
            icosphere().export(path)
            d["icosphere"] = {"type": "ply", "filename": path, "bsdf": {"type": "ref", "id": "white"}}
        return mi.load_dict(d)

    def seconds(scene) -> float:
        t0 = time.perf_counter()
        np.array(mi.render(scene, spp=args.spp))
        return time.perf_counter() - t0

    with tempfile.TemporaryDirectory() as folder:
        box, big = load(False, folder), load(True, folder)
        seconds(box), seconds(big)  # compile both kernels first
        box_times, big_times = [], []
        for _ in range(pairs):
            box_times.append(seconds(box))
            big_times.append(seconds(big))
    return np.array(big_times) / np.array(box_times), float(np.median(box_times)), float(np.median(big_times))


def reference_image(args, mi):
    """High-sample reference at the benchmark resolution, cached."""
    CACHE.mkdir(parents=True, exist_ok=True)
    (CACHE / ".gitignore").write_text("*\n")  # cached images stay out of the repository
    tag = "mitsuba" if mi is not None else "shadelab"
    path = CACHE / f"cornell-{args.resolution}-{args.max_depth}-{args.ref_spp}spp-{tag}.npy"
    if path.exists():
        return np.load(path), path
    print(f"rendering the {args.ref_spp}-spp reference with {tag} (cached in {path}) ...", flush=True)
    if mi is not None:
        variant = "llvm_ad_rgb" if "llvm_ad_rgb" in mi.variants() else "scalar_rgb"
        image, _ = mitsuba_render(
            mi, variant, args.resolution, args.ref_spp, args.max_depth, seed=987, renders=1
        )
    else:
        image = timed_render(cornell_scene(args.resolution, args.ref_spp, args.max_depth, seed=987))[0].image
    tmp = path.with_suffix(".tmp.npy")
    np.save(tmp, image.astype(np.float32))
    os.replace(tmp, path)
    return image, path


def rmse(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2)))


def make_test_reference() -> None:
    target = ROOT / "tests" / "data" / "trace" / "cornell-32x32-8192spp.npy"
    result, seconds = timed_render(cornell_scene(32, 8192, 8, seed=12345))
    tmp = target.with_suffix(".tmp.npy")
    np.save(tmp, result.image.astype(np.float32))
    os.replace(tmp, target)
    print(f"wrote {target} ({seconds:.1f} s)")


def depth_breakdown(mi, args, depths=(1, 2, 3, 4, 5, 8), rounds: int = 6) -> None:
    """Where the time goes along a path: the render time at several max_depth (independent samplers,
    shadelab and Mitsuba LLVM alternating, minima of ``rounds``) and what each depth adds. max_depth 1 is
    the camera rays and the emitters they see; each further depth adds a light sample, a BRDF sample
    and the next segment's closest hit, for the paths still alive."""
    from shadelab.trace.prepare import prepare_scene

    ours, theirs = {}, {}
    mi = mitsuba_llvm(mi)
    for depth in depths:
        scene = cornell_scene(args.resolution, args.spp, depth)
        scene = dataclasses.replace(scene, render=dataclasses.replace(scene.render, sampler="independent"))
        ours[depth] = (scene, prepare_scene(scene))
        if mi is not None:
            theirs[depth] = mi.load_dict(mitsuba_cornell(mi, args.resolution, args.spp, depth))
            np.array(mi.render(theirs[depth], spp=args.spp))
    best = {}
    for r in range(rounds):
        for depth in depths:
            scene, prepared = ours[depth]
            t = timed_render(scene, 1, prepared=prepared)[1]
            best[("shadelab", depth)] = min(best.get(("shadelab", depth), np.inf), t)
            if depth in theirs:
                t0 = time.perf_counter()
                np.array(mi.render(theirs[depth], spp=args.spp, seed=r))
                t = time.perf_counter() - t0
                best[("mitsuba", depth)] = min(best.get(("mitsuba", depth), np.inf), t)
    print(
        f"time by max_depth ({args.resolution}x{args.resolution}, {args.spp} spp, independent samplers, "
        f"minima of {rounds} alternating rounds; in brackets what the depth adds):"
    )
    previous = {}
    for depth in depths:
        cells = []
        for who in ("shadelab", "mitsuba"):
            if (who, depth) not in best:
                continue
            t = best[(who, depth)]
            added = f" ({t - previous[who]:+.3f})" if who in previous else ""
            cells.append(f"{who} {t:.3f} s{added}")
            previous[who] = t
        ratio = ""
        if ("mitsuba", depth) in best:
            ratio = f"  ratio {best[('shadelab', depth)] / best[('mitsuba', depth)]:.2f}"
        print(f"  max_depth {depth}: " + ",  ".join(cells) + ratio)


def alternating_rounds(mi, args, rounds: int) -> None:
    """Both renderers in alternating rounds in one process, seeds 1 .. rounds: shadelab's two samplers
    and Mitsuba LLVM's independent, ldsampler and multijitter samplers, each once per round, so that a
    slow phase of the machine lands on all of them. Prints medians and minima of the times and the
    RMSE (mean +- sd over the seeds) against the reference."""
    from shadelab.trace import render_trace
    from shadelab.trace.prepare import prepare_scene

    reference, ref_path = reference_image(args, mi)
    runs = {}
    for sampler in ("stratified", "independent"):
        scene = cornell_scene(args.resolution, args.spp, args.max_depth)
        scene = dataclasses.replace(scene, render=dataclasses.replace(scene.render, sampler=sampler))
        runs[f"shadelab, {sampler}"] = ("shadelab", scene)
    mi = mitsuba_llvm(mi)
    for sampler in ("independent", "ldsampler", "multijitter") if mi is not None else ():
        loaded = mi.load_dict(mitsuba_cornell(mi, args.resolution, args.spp, args.max_depth, sampler))
        np.array(mi.render(loaded, spp=args.spp))  # compiles the kernels
        runs[f"mitsuba llvm, {sampler}"] = ("mitsuba", loaded)
    timed_render(cornell_scene(8, 1, args.max_depth))
    times = {name: [] for name in runs}
    errors = {name: [] for name in runs}
    names = list(runs)
    for r in range(rounds):
        for name in names if r % 2 == 0 else names[::-1]:
            who, scene = runs[name]
            t0 = time.perf_counter()
            if who == "shadelab":
                seeded = dataclasses.replace(scene, render=dataclasses.replace(scene.render, seed=r + 1))
                image = render_trace(seeded, prepared=prepare_scene(seeded)).image
            else:
                image = np.array(mi.render(scene, spp=args.spp, seed=r + 1))[..., :3]
            times[name].append(time.perf_counter() - t0)
            errors[name].append(rmse(image, reference))
    print(
        f"{rounds} alternating rounds, seeds 1 - {rounds}, {args.resolution}x{args.resolution}, "
        f"{args.spp} spp, max_depth {args.max_depth}; reference {ref_path.name}; "
        "time: median (min); RMSE: mean +- sd"
    )
    for name in names:
        t, e = np.array(times[name]), np.array(errors[name])
        print(f"  {name:28s} {np.median(t):6.3f} s ({t.min():.3f})  RMSE {e.mean():.5f} +- {e.std():.5f}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=int, default=256)
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--max-depth", type=int, default=8)
    parser.add_argument("--ref-spp", type=int, default=8192)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--no-mitsuba", action="store_true")
    parser.add_argument("--no-scale", action="store_true", help="skip the 1.3M-triangle icosphere")
    parser.add_argument("--make-test-reference", action="store_true")
    parser.add_argument("--depths", action="store_true", help="only the time by max_depth, both renderers")
    parser.add_argument(
        "--rounds", type=int, default=0, help="only the samplers of both renderers, in alternating rounds"
    )
    args = parser.parse_args(argv)
    if args.make_test_reference:
        make_test_reference()
        return 0
    if args.rounds > 0:
        alternating_rounds(None if args.no_mitsuba else mitsuba_module(), args, args.rounds)
        return 0
    if args.depths:
        timed_render(cornell_scene(8, 1, args.max_depth))
        depth_breakdown(None if args.no_mitsuba else mitsuba_module(), args)
        return 0

    import numba

    print(f"threads: {numba.get_num_threads()}  cpus: {os.cpu_count()}")
    mi = None if args.no_mitsuba else mitsuba_module()
    scene = cornell_scene(args.resolution, args.spp, args.max_depth)
    t0 = time.perf_counter()
    timed_render(cornell_scene(8, 1, args.max_depth))
    print(f"first run (compile or cache load): {time.perf_counter() - t0:.2f} s")
    samples = args.resolution**2 * args.spp
    print(f"Cornell box {args.resolution}x{args.resolution}, {args.spp} spp, max_depth {args.max_depth}")
    reference, ref_path = reference_image(args, mi)
    print(f"reference: {ref_path.name}; time x MSE (1e-4 s): lower is better, equal noise in less time")

    def row(name: str, image, t: float, spp: int = args.spp) -> float:
        e = rmse(image, reference)
        print(
            f"{name:34s} {t:6.3f} s  {samples * spp / args.spp / t / 1e6:5.2f} Msamples/s  RMSE {e:.4f}  "
            f"time x MSE {t * e * e * 1e4:.3f}  mean {image.mean():.4f} vs {reference.mean():.4f}"
        )
        return e

    seconds = None  # the default sampler's time, the scale ratio's denominator with the preparation
    target = None  # (name, RMSE, seconds) of the independent render the equal-noise search matches
    for sampler in ("stratified", "independent"):
        run = dataclasses.replace(scene, render=dataclasses.replace(scene.render, sampler=sampler))
        result, t = timed_render(run, args.repeats)
        e = row(f"shadelab path, {sampler}", result.image, t)
        if sampler == scene.render.sampler:
            seconds = t
        if sampler == "independent":
            target = ("shadelab independent", e, t)

    if mi is not None:
        runs = [("llvm_ad_rgb", s) for s in ("independent", "ldsampler", "multijitter")]
        for variant, sampler in runs + [("scalar_rgb", "independent")]:
            if variant not in mi.variants():
                continue
            try:
                image, t_mi = mitsuba_render(
                    mi, variant, args.resolution, args.spp, args.max_depth, sampler=sampler
                )
            except Exception as e:  # noqa: BLE001 - Mitsuba's LLVM backend may be unavailable
                print(f"mitsuba {variant}: failed ({str(e).splitlines()[0]})")
                continue
            e = row(f"mitsuba {variant}, {sampler}", image, t_mi)
            if (variant, sampler) == ("llvm_ad_rgb", "independent"):
                target = (f"mitsuba {variant} independent", e, t_mi)
    else:
        print("mitsuba: not installed (pip install mitsuba)")

    # equal noise: the fewest stratified samples per pixel (of a few counts) whose RMSE is at most the
    # independent render's at args.spp (Mitsuba LLVM's, the peer figure, when it ran)
    name, goal, goal_seconds = target
    for spp in (8, 12, 16, 20, 24, 32, 48, 64, 96, 128):
        if spp > args.spp:
            break
        result, t = timed_render(cornell_scene(args.resolution, spp, args.max_depth), args.repeats)
        e = row(f"shadelab stratified, {spp} spp", result.image, t, spp)
        if e <= goal:
            print(
                f"equal noise: shadelab stratified at {spp} spp, {t:.3f} s, RMSE {e:.4f}, against "
                f"{name} at {args.spp} spp, {goal_seconds:.3f} s, RMSE {goal:.4f}: "
                f"{t / goal_seconds:.2f}x the time"
            )
            break

    if not args.no_scale:
        from shadelab.trace.bvh import build_bvh, bvh_stats
        from shadelab.trace.prepare import prepare_scene

        big = with_icosphere(scene)
        n_tris = sum(len(m.faces) for m in big.meshes)
        t0 = time.perf_counter()
        prepared = prepare_scene(big, culling=True)  # (its renders are timed again and again)
        t_prepare = time.perf_counter() - t0
        t0 = time.perf_counter()
        stats = bvh_stats(build_bvh(prepared.kernel.positions, prepared.kernel.faces))
        t_build = time.perf_counter() - t0
        print(f"BVH: {stats}")
        box_prepared = prepare_scene(scene)
        # box and big scene alternate, and the ratio is the median of the pairs' ratios, so that a drift
        # in the machine's speed during the run does not land on one side
        box_times, big_times = [], []
        for _ in range(max(args.repeats, 3)):
            box_times.append(timed_render(scene, 1, prepared=box_prepared)[1])
            big_times.append(timed_render(big, 1, prepared=prepared)[1])
        box_render, big_render = float(np.median(box_times)), float(np.median(big_times))
        ratios = np.array(big_times) / np.array(box_times)
        print(
            f"box + icosphere ({n_tris} triangles): BVH build {t_build:.2f} s (whole scene prep "
            f"{t_prepare:.2f} s); render {big_render:.3f} s vs {box_render:.3f} s for the plain box "
            "(medians): "
            f"ratio {np.median(ratios):.2f} (pairs {', '.join(f'{r:.2f}' for r in ratios)}; "
            f"with the prep: {(big_render + t_prepare) / seconds:.2f})"
        )
        theirs = mitsuba_scale_ratio(mi, args, max(args.repeats, 3)) if mi is not None else None
        if theirs is not None:
            ratios, box_s, big_s = theirs
            print(
                f"mitsuba llvm_ad_rgb, the same icosphere in its box: {big_s:.3f} s vs {box_s:.3f} s: "
                f"ratio {np.median(ratios):.2f} (pairs {', '.join(f'{r:.2f}' for r in ratios)})"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
