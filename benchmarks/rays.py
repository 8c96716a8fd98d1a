"""Ray throughput of shadelab's BVH, side by side with Embree (through embreex, a dependency).

    python benchmarks/rays.py [--rays N] [--runs R]

Scenes: the Cornell box, and the box with the 1.31M-triangle icosphere of benchmarks/path.py. Ray sets:
rays from random points inside the box in uniform random directions, and cosine-distributed rays
leaving the icosphere's surface (the expensive ones: every box around the origin is entered). Prints
closest-hit and shadow-query throughput (million rays per second, median of R runs after a warm-up;
shadelab on all Numba threads, float64) and Embree's closest hits on the same rays (embreex's
``run``, one thread, float32, ids only and with t / u / v), with the fraction of rays on which the two
agree about the face hit. In the Cornell box they disagree only where two coplanar faces overlap (the
boxes stand on the floor), at the same t to 1e-7: a tie either answer is right for.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numba
import numpy as np

from shadelab.brdf import from_spec

sys.path.insert(0, str(Path(__file__).resolve().parent))
import path as path_benchmark  # noqa: E402  (the same scenes as the path-tracer benchmark)
from brdf import median_seconds  # noqa: E402


def ray_sets(positions: np.ndarray, n: int, seed: int = 0) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{name: (origins (n, 3), unit directions (n, 3))}, world space, metres."""
    rng = np.random.default_rng(seed)
    lo, hi = positions.min(0), positions.max(0)
    inside = lo + (hi - lo) * (0.05 + 0.9 * rng.random((n, 3)))
    d_inside = rng.normal(size=(n, 3))
    d_inside /= np.linalg.norm(d_inside, axis=1, keepdims=True)
    normal = rng.normal(size=(n, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    centre, radius = np.asarray(path_benchmark.ICOSPHERE_CENTRE), path_benchmark.ICOSPHERE_RADIUS
    on_sphere = centre + normal * (radius + 1e-5)
    # cosine-distributed around the normal: Lambert's own sampling, local frame -> world
    local, _, _ = from_spec("lambert").sample(np.tile([0.0, 0.0, 1.0], (n, 1)), rng.random((n, 2)))
    helper = np.where(np.abs(normal[:, :1]) > 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    tangent = np.cross(normal, helper)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    bitangent = np.cross(normal, tangent)
    d_out = local[:, :1] * tangent + local[:, 1:2] * bitangent + local[:, 2:] * normal
    return {"inside the box": (inside, d_inside), "leaving the sphere": (on_sphere, d_out)}


def measure(bvh, embree, o: np.ndarray, d: np.ndarray, runs: int) -> tuple[list[float], float]:
    """Million rays per second for shadelab's closest hits and shadow queries (up to just before the
    closest hit, 3 m where there is none) and Embree's closest hits (ids only, then t, u, v), and the
    fraction of rays on which shadelab and Embree hit the same face."""
    from shadelab.trace import intersect, occluded

    o32, d32 = o.astype(np.float32), d.astype(np.float32)
    t, face, _ = intersect(bvh, o, d)
    shadow_t = np.where(np.isfinite(t), 0.999 * t, 3.0)
    seconds = (
        median_seconds(lambda: intersect(bvh, o, d), runs),
        median_seconds(lambda: occluded(bvh, o, d, shadow_t), runs),
        median_seconds(lambda: embree.run(o32, d32), runs),
        median_seconds(lambda: embree.run(o32, d32, output=1), runs),
    )
    agree = float(np.mean(embree.run(o32, d32) == face))
    return [len(o) / s / 1e6 for s in seconds], agree


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rays", type=int, default=500_000)
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args(argv)
    if args.rays < 1 or args.runs < 1:
        parser.error("--rays and --runs must be at least 1")

    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    from shadelab.scene.geometry import merge_meshes
    from shadelab.trace import build_bvh

    box = path_benchmark.cornell_scene(64, 1, 8)
    scenes = {"Cornell box": box, "box + icosphere": path_benchmark.with_icosphere(box)}
    threads = numba.get_num_threads()
    print(f"{args.rays} rays per set, median of {args.runs} runs; shadelab on {threads} threads")
    header = f"{'scene':<18}{'rays':<20}{'closest':>9}{'shadow':>9}"
    print(header + f"{'embree ids':>12}{'embree t,u,v':>14}{'agree':>8}")
    for scene_name, scene in scenes.items():
        merged = merge_meshes(scene)
        positions, faces = np.asarray(merged.positions, float), np.asarray(merged.faces)
        bvh = build_bvh(positions, faces)
        embree = rtcs.EmbreeScene()
        TriangleMesh(embree, positions.astype(np.float32), faces.astype(np.int32))
        for set_name, (o, d) in ray_sets(positions, args.rays).items():
            if scene_name == "Cornell box" and set_name == "leaving the sphere":
                continue
            rates, agree = measure(bvh, embree, o, d, args.runs)
            print(
                f"{scene_name:<18}{set_name:<20}{rates[0]:9.2f}{rates[1]:9.2f}{rates[2]:12.2f}{rates[3]:14.2f}"
                f"{agree:8.4f}",
                flush=True,
            )
    print("million rays per second; embreex traces on one thread, shadelab on all of them")
    return 0


if __name__ == "__main__":
    sys.exit(main())
