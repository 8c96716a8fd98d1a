"""BRDF evaluation throughput and start-up latency.

Prints evaluations per second (median of several runs after a warm-up) for 1e6 random direction pairs:

- a GGX conductor (alpha 0.3) with the exact conductor Fresnel and with Schlick's approximation;
- Lambert;

each through ``BRDF.eval`` (float64 (N, 3) arrays in and out, allocates), through the batch kernel
compiled for the model (``shadelab.brdf.batch.rows_kernel``) with preallocated float64 arrays, and
through ``BRDF.eval_soa`` on float32 (3, N) structure-of-arrays, the precision and layout Mitsuba's
LLVM variant works in, with a preallocated output. Then the time a fresh Python process needs
to import ``shadelab.brdf`` and evaluate a BRDF once (the Numba cache being warm), and, when Mitsuba 3 is
importable, Mitsuba's ``bsdf.eval`` on the same pairs (LLVM variant, else scalar_rgb) side by side.

Goal: Mitsuba 3's LLVM backend does about 358 million GGX-conductor and 1.5 billion
diffuse evaluations per second on the 2-core reference machine; a second process evaluates within 2 s.

Usage: python benchmarks/brdf.py [--pairs N] [--runs R] [--no-mitsuba]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

import numpy as np

from shadelab.brdf import batch, from_spec

GGX_CONDUCTOR = {
    "brdf": "microfacet",
    "distribution": "ggx",
    "alpha": 0.3,
    "fresnel": {"type": "conductor", "eta": [0.143, 0.374, 1.442], "k": [3.983, 2.385, 1.603]},  # gold
}
GGX_SCHLICK = {
    "brdf": "microfacet",
    "distribution": "ggx",
    "alpha": 0.3,
    "fresnel": {"type": "schlick", "f0": [1.0, 0.71, 0.29]},
}
LAMBERT = {"brdf": "lambert", "albedo": [0.8, 0.6, 0.4]}

SECOND_PROCESS = (
    "import numpy as np, shadelab.brdf as b; "
    "print(b.from_spec('lambert').eval(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.6, 0.8]))[0])"
)


def random_pairs(n: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """n direction pairs (wi, wo), each (n, 3) float64, uniform on the upper hemisphere (local frame)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(2):
        z = rng.random(n)
        phi = rng.random(n) * 2 * np.pi
        s = np.sqrt(1 - z * z)
        out.append(np.ascontiguousarray(np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=-1)))
    return out[0], out[1]


def median_seconds(fn, runs: int) -> float:
    """Median wall time of fn() over ``runs`` calls, after one warm-up call."""
    fn()
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_shadelab(wi: np.ndarray, wo: np.ndarray, runs: int) -> dict[str, tuple[float, float, float]]:
    """{name: evals/s through BRDF.eval (float64, (N, 3), allocates), through the batch kernel with
    preallocated arrays (float64, (N, 3)), and through BRDF.eval_soa in float32 structure-of-arrays
    (3, N) with a preallocated output, Mitsuba's precision and layout}."""
    n = wi.shape[0]
    out = np.empty((n, 3))
    wi_soa, wo_soa = (np.ascontiguousarray(w.T, dtype=np.float32) for w in (wi, wo))
    out_soa = np.empty((3, n), np.float32)
    results = {}
    for name, spec in (("ggx conductor", GGX_CONDUCTOR), ("ggx schlick", GGX_SCHLICK), ("lambert", LAMBERT)):
        brdf = from_spec(spec)
        rec, blob = brdf.record, brdf._blob()
        kernel = batch.rows_kernel(batch.eval_batch, rec, np.float64, n)
        t_api = median_seconds(lambda b=brdf: b.eval(wi, wo), runs)
        t_batch = median_seconds(lambda k=kernel, r=rec, bl=blob: k(r, bl, wi, wo, out), runs)
        t_soa = median_seconds(lambda b=brdf: b.eval_soa(wi_soa, wo_soa, out=out_soa), runs)
        results[name] = (n / t_api, n / t_batch, n / t_soa)
    return results


def bench_second_process(runs: int) -> float:
    """Median wall time (s) of a fresh interpreter that imports shadelab.brdf and evaluates once."""
    subprocess.run([sys.executable, "-c", SECOND_PROCESS], check=True, capture_output=True)  # warm the cache
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", SECOND_PROCESS], check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_mitsuba(wi: np.ndarray, wo: np.ndarray, runs: int) -> tuple[str, dict[str, float]] | None:
    """(variant, {name: evals/s}) of Mitsuba 3's bsdf.eval on the same pairs, or None if not importable."""
    from path import mitsuba_module  # finds the libLLVM that Mitsuba's LLVM variant needs

    mi = mitsuba_module()
    if mi is None:
        return None
    import drjit as dr

    variant = None
    for candidate in ("llvm_ad_rgb", "scalar_rgb"):
        try:
            mi.set_variant(candidate)
            variant = candidate
            break
        except Exception:  # noqa: BLE001 - a variant whose backend (libLLVM) is missing
            continue
    if variant is None:
        return None
    bsdfs = {
        "ggx conductor": mi.load_dict(
            {"type": "roughconductor", "distribution": "ggx", "alpha": 0.3, "material": "Au"}
        ),
        "ggx schlick": None,  # Mitsuba's conductors use the exact Fresnel only
        "lambert": mi.load_dict(
            {"type": "diffuse", "reflectance": {"type": "rgb", "value": LAMBERT["albedo"]}}
        ),
    }
    ctx = mi.BSDFContext()
    results = {}
    if variant.startswith("scalar"):
        n = min(wi.shape[0], 20000)  # one Python call per pair: keep it short
        for name, bsdf in bsdfs.items():
            if bsdf is None:
                continue
            si = mi.SurfaceInteraction3f()

            def run(b=bsdf, si=si, n=n):
                for k in range(n):
                    si.wi = mi.Vector3f(*wo[k])
                    b.eval(ctx, si, mi.Vector3f(*wi[k]))

            results[name] = n / median_seconds(run, max(1, runs // 2))
        return variant, results
    n = wi.shape[0]
    # Mitsuba: si.wi points toward the viewer (our wo), the eval argument toward the light (our wi)
    view = mi.Vector3f(wo[:, 0].astype(np.float32), wo[:, 1].astype(np.float32), wo[:, 2].astype(np.float32))
    light = mi.Vector3f(wi[:, 0].astype(np.float32), wi[:, 1].astype(np.float32), wi[:, 2].astype(np.float32))
    dr.eval(view, light)
    for name, bsdf in bsdfs.items():
        if bsdf is None:
            continue
        si = dr.zeros(mi.SurfaceInteraction3f, n)
        si.wi = view
        dr.eval(si)

        def run(b=bsdf, si=si):
            value = b.eval(ctx, si, light)
            dr.eval(value)
            dr.sync_thread()

        results[name] = n / median_seconds(run, runs)
    return variant, results


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=1_000_000, help="direction pairs per evaluation")
    parser.add_argument("--runs", type=int, default=7, help="timed runs (median reported)")
    parser.add_argument("--no-mitsuba", action="store_true", help="skip the Mitsuba 3 comparison")
    args = parser.parse_args(argv)

    import numba

    threads = numba.get_num_threads()
    from shadelab.brdf.jit import WIDE_VECTORS

    vectors = "512-bit vectors" if WIDE_VECTORS else "LLVM's default vector width"
    print(f"{args.pairs:.0e} direction pairs, median of {args.runs} runs, numba threads {threads}, {vectors}")
    wi, wo = random_pairs(args.pairs)
    ours = bench_shadelab(wi, wo, args.runs)
    theirs = None if args.no_mitsuba else bench_mitsuba(wi, wo, args.runs)
    header = f"{'model':<16} {'BRDF.eval f64':>14} {'batch f64':>14} {'eval_soa f32':>14}"
    if theirs is not None:
        header += f" {'mitsuba ' + theirs[0]:>22}"
    print(header + "   (evaluations per second)")
    for name, figures in ours.items():
        line = f"{name:<16}" + "".join(f" {value / 1e6:>12.1f} M" for value in figures)
        if theirs is not None:
            value = theirs[1].get(name)
            line += f" {value / 1e6:>20.1f} M" if value is not None else f" {'n/a':>22}"
        print(line)
    if theirs is None and not args.no_mitsuba:
        print("mitsuba: not importable (pip install mitsuba), comparison skipped")
    print("goal: Mitsuba 3 LLVM ~358 M/s GGX conductor, ~1500 M/s diffuse on the 2-core machine")
    seconds = bench_second_process(3)
    verdict = "ok" if seconds < 2.0 else "SLOWER than the 2 s goal"
    print(f"second process: import shadelab.brdf + from_spec('lambert').eval in {seconds:.2f} s ({verdict})")


if __name__ == "__main__":
    main()
