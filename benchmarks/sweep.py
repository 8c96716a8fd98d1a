"""Sweep and split-render throughput: a 64-image sweep (256 x 256; half rasterized, half path traced at
16 spp) in this process, on 2 local worker processes and on a 2-worker Dask LocalCluster, and one
path-traced image split into tasks against its single-process render.

    python benchmarks/sweep.py [--images 64] [--size 256] [--spp 16] [--split 4x2] [--split-spp 64]

Per executor it prints images per second and the per-task overhead beyond the render itself,
(workers x wall time - sum of the renders' own times) / images: scene building, sending the job and
the image, encoding PNG + EXR, the client's writing of them and of the manifest, and idle workers
at the end (worker ms: the part on the worker, scene build and encoding; worker CPU ms: its CPU time,
which the machine's load does not inflate). Each executor first runs
the sweep once untimed (process start, kernels loaded from the cache). It also prints a worker's cost
to encode an image and the client's to write it, and the rate of empty tasks through each executor
(the scheduler's own limit): the inputs of the scaling model in docs/sweep.md.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import os
import shutil
import sys
import tempfile
import time

import numpy as np

import shadelab
from shadelab.sweep.executors import InProcessExecutor, local_processes
from shadelab.sweep.split import parse_split, render_split

HERE = os.path.dirname(os.path.abspath(__file__))
SCENE = os.path.join(HERE, "..", "examples", "scenes", "shading-modes", "scene.toml")
BOX = os.path.join(HERE, "..", "examples", "scenes", "cornell-box", "scene.toml")


def sweep_file(folder: str, images: int, size: int, spp: int) -> str:
    orbits = [round(360.0 * k / (images // 2), 3) for k in range(images // 2)]
    path = os.path.join(folder, "bench.toml")
    with open(path, "w") as f:
        f.write(
            f'scene = "{os.path.relpath(SCENE, folder)}"\n'
            f'[set]\n"camera.resolution" = [{size}, {size}]\n"render.spp" = {spp}\n'
            f'[axes]\n"render.integrator" = ["raster", "path"]\n"camera.orbit" = {orbits}\n'
        )
    return path


def timed_sweep(path: str, executor: cf.Executor, workers: int) -> dict:
    out = tempfile.mkdtemp(prefix="sweep-bench-")
    try:
        shadelab.sweep(path, out, executor=executor)  # warm: processes started, kernels loaded
        shutil.rmtree(out)
        start = time.perf_counter()
        manifest = shadelab.sweep(path, out, executor=executor)
        wall = time.perf_counter() - start
    finally:
        shutil.rmtree(out, ignore_errors=True)
    images = manifest["images"]
    renders = sum(e["render_seconds"] for e in images)
    tasks = sum(e["task_seconds"] for e in images)
    n = len(images)
    return {
        "images/s": n / wall,
        "wall": wall,
        "overhead_ms": 1e3 * (workers * wall - renders) / n,
        "worker_ms": 1e3 * (tasks - renders) / n,
        "render_ms": 1e3 * renders / n,
        "worker_cpu_ms": 1e3 * sum(e["overhead_cpu_seconds"] for e in images) / n,
    }


def _nothing(i: int) -> int:
    return i


def empty_task_rate(executor: cf.Executor, count: int = 500) -> float:
    list(executor.map(_nothing, range(20)))
    start = time.perf_counter()
    futures = [executor.submit(_nothing, i) for i in range(count)]
    for f in futures:
        f.result()
    return count / (time.perf_counter() - start)


def write_costs(size: int) -> tuple[float, float]:
    """Seconds a worker takes to encode one rendered image (PNG + EXR), and the client to write the
    two files' bytes atomically."""
    from shadelab.atomic import write_bytes_atomically
    from shadelab.sweep.task import _encoded

    scene = shadelab.load_scene(SCENE)
    image = shadelab.render(scene, width=size, height=size)
    folder = tempfile.mkdtemp(prefix="sweep-bench-")
    try:
        start = time.perf_counter()
        for _ in range(10):
            png, exr = _encoded(image, "clamp", "exr")
        encode = (time.perf_counter() - start) / 10
        start = time.perf_counter()
        for k in range(10):
            write_bytes_atomically(os.path.join(folder, f"{k}.exr"), exr)
            write_bytes_atomically(os.path.join(folder, f"{k}.png"), png)
        return encode, (time.perf_counter() - start) / 10
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def split_times(executors: dict, split: str, size: int, spp: int) -> dict:
    tiles, ranges = parse_split(split)
    overrides = {"width": size, "height": size, "spp": spp}
    scene = shadelab.load_scene(BOX)
    shadelab.render(scene, **overrides)  # compiled and cached
    start = time.perf_counter()
    single = shadelab.render(scene, **overrides)
    times = {"single process": time.perf_counter() - start}
    for name, executor in executors.items():
        render_split(BOX, tiles, ranges, executor, **overrides)
        start = time.perf_counter()
        image = render_split(BOX, tiles, ranges, executor, **overrides)
        times[f"split {split}, {name}"] = time.perf_counter() - start
        err = float(np.abs(image - single).max() / max(float(single.max()), 1e-30))
        assert err < 1e-6, (name, err)
    return times


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--images", type=int, default=64)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--split", default="4x2")
    p.add_argument("--split-spp", type=int, default=64)
    args = p.parse_args()
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        print("Dask is not installed: pip install 'shadelab[dask]'", file=sys.stderr)
        return 1
    folder = tempfile.mkdtemp(prefix="sweep-bench-")
    path = sweep_file(folder, args.images, args.size, args.spp)
    print(
        f"{args.images} images {args.size} x {args.size} (half raster, half path at {args.spp} spp), "
        f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}"
    )
    pool = local_processes(2)
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None)
    client = Client(cluster)
    try:
        executors = {
            "in process": (InProcessExecutor(), 1),
            "2 local workers": (pool, 2),
            "Dask LocalCluster, 2 workers": (client.get_executor(pure=False), 2),
        }
        print(
            f"{'executor':32s} {'images/s':>9s} {'wall s':>8s} {'render ms':>10s} "
            f"{'overhead ms':>12s} {'worker ms':>10s} {'worker CPU ms':>14s} {'empty tasks/s':>14s}"
        )
        for name, (executor, workers) in executors.items():
            r = timed_sweep(path, executor, workers)
            rate = empty_task_rate(executor) if workers > 1 else float("nan")
            print(
                f"{name:32s} {r['images/s']:9.2f} {r['wall']:8.2f} {r['render_ms']:10.1f} "
                f"{r['overhead_ms']:12.1f} {r['worker_ms']:10.1f} {r['worker_cpu_ms']:14.1f} {rate:14.0f}",
                flush=True,
            )
        encode, write = write_costs(args.size)
        print(
            f"one {args.size} x {args.size} image: a worker encodes PNG + EXR in {1e3 * encode:.1f} ms, "
            f"the client writes them in {1e3 * write:.1f} ms"
        )
        split_executors = {name: ex for name, (ex, _) in executors.items()}
        print(f"Cornell box {args.size} x {args.size}, {args.split_spp} spp, path:")
        for name, seconds in split_times(split_executors, args.split, args.size, args.split_spp).items():
            print(f"  {name:44s} {seconds:7.3f} s")
        print(f"load average at the end {os.getloadavg()[0]:.1f}")
    finally:
        pool.shutdown()
        client.close()
        cluster.close()
        shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
