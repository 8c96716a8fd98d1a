"""Sweeps and split renders: the sweep file, the manifest, resume, the executors (this process, a
process pool, Dask: a LocalCluster, and a scheduler and workers in their own processes), a killed
worker, and the split render's merge."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import shadelab
from shadelab.cli import main
from shadelab.errors import ShadelabError
from shadelab.image import load_image
from shadelab.sweep.executors import InProcessExecutor, local_processes
from shadelab.sweep.jobs import content_key, plan_jobs
from shadelab.sweep.spec import read_sweep
from shadelab.sweep.split import parse_split, plan_parts, render_split

EXAMPLES = Path(__file__).parent.parent / "examples" / "scenes"
SPHERE = EXAMPLES / "shading-modes" / "scene.toml"
BOX = EXAMPLES / "cornell-box" / "scene.toml"
BIN = Path(sys.executable).parent


def _sweep_file(folder: Path, body: str, scene: Path = SPHERE, name: str = "sweep.toml") -> Path:
    path = folder / name
    relative = os.path.relpath(scene, folder)
    path.write_text(f'scene = "{relative}"\n{body}')
    return path


SMALL = """
[set]
"camera.resolution" = [32, 24]
"render.spp" = 4
[axes]
"materials.plastic.exponent" = [10.0, 80.0]
"render.integrator" = ["raster", "path"]
"""


def _images(out: Path, manifest: dict) -> list[np.ndarray]:
    return [load_image(out / e["linear"]) for e in manifest["images"]]


@pytest.fixture(scope="module")
def cluster():
    import dask.distributed as distributed

    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=":0"
        ) as c,  # a free port: each test process may start one (None drops the dashboard, not port 8787)
        distributed.Client(c) as client,
    ):
        yield client


# ---- the sweep file -------------------------------------------------------------------------------
def test_axes_make_a_product_and_zip_advances_together(tmp_path):
    path = _sweep_file(
        tmp_path,
        """
[axes]
"render.shading" = ["flat", "phong"]
[zip]
"lights.0.irradiance" = [0.5, 1.0, 2.0]
"camera.fov_y" = [30.0, 35.0, 40.0]
""",
    )
    jobs = plan_jobs(read_sweep(path))
    assert len(jobs) == 6
    assert [j.params["render.shading"] for j in jobs] == ["flat"] * 3 + ["phong"] * 3
    assert [(j.params["lights.0.irradiance"], j.params["camera.fov_y"]) for j in jobs[:3]] == [
        (0.5, 30.0),
        (1.0, 35.0),
        (2.0, 40.0),
    ]
    doc = jobs[4].document
    assert doc["lights"][0]["irradiance"] == 1.0 and doc["render"]["shading"] == "phong"
    assert doc["camera"]["fov_y"] == 35.0 and doc["lights"][0]["type"] == "directional"
    scene = shadelab.load_scene(jobs[4].scene_path, document=doc)
    assert np.allclose(scene.lights[0].value, 1.0) and scene.camera.fov_y == 35.0
    assert len({j.key for j in jobs}) == 6


def test_camera_orbit_turns_the_position_about_look_at(tmp_path):
    path = _sweep_file(tmp_path, '[axes]\n"camera.orbit" = [0.0, 90.0]\n')
    a, b = plan_jobs(read_sweep(path))
    assert np.allclose(a.document["camera"]["position"], [0.0, 0.0, 4.0])
    assert np.allclose(b.document["camera"]["position"], [4.0, 0.0, 0.0])


def test_shadelab_sweep_is_callable_in_a_fresh_process():
    code = "import shadelab, sys; sys.exit(0 if callable(shadelab.sweep) and shadelab.sweep.run else 1)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True).returncode == 0


def test_content_key_names_scene_values_and_seed():
    base = content_key(b"scene", {"render.spp": 4}, 0)
    assert base == content_key(b"scene", {"render.spp": 4}, 0) and len(base) == 16
    assert base != content_key(b"scene ", {"render.spp": 4}, 0)
    assert base != content_key(b"scene", {"render.spp": 5}, 0)
    assert base != content_key(b"scene", {"render.spp": 4}, 1)


@pytest.mark.parametrize(
    "body, expected",
    [
        ('[axes]\n"materials.plastik.exponent" = [1.0]\n', "unknown key 'materials.plastik.exponent'"),
        ('[axes]\n"render.shadng" = ["flat"]\n', "unknown key 'shadng'"),
        ('[axes]\n"lights.7.irradiance" = [1.0]\n', "lights has entries 0 .. 1, not '7'"),
        ('[axes]\n"render.shading" = []\n', "empty axis"),
        ('[axes]\n"render.shading" = ["flat", "toon"]\n', "image 1 (render.shading = 'toon')"),
        ('[axes]\n"materials.plastic.exponent" = [10.0, -3.0]\n', "exponent"),
        ('[axes]\n"render.spp" = [4, 0]\n', "spp"),
        ('[zip]\n"render.spp" = [1, 2]\n"render.seed" = [1]\n', "same length"),
        ('[axis]\n"render.spp" = [1]\n', "unknown key 'axis'"),
    ],
)
def test_a_bad_sweep_file_gets_one_line_and_nothing_is_written(tmp_path, capsys, body, expected):
    path = _sweep_file(tmp_path, body)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("shadelab: error: ") and "\n" not in err
    assert str(path) in err and expected in err, err
    assert not out.exists()


def test_a_missing_scene_is_named(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text('scene = "nowhere/scene.toml"\n')
    with pytest.raises(ShadelabError, match=r"sweep.toml: scene = 'nowhere/scene.toml': no such file"):
        shadelab.sweep(path, tmp_path / "out")


# ---- running a sweep ------------------------------------------------------------------------------
def test_sweep_writes_images_manifest_and_sheet(tmp_path):
    path = _sweep_file(tmp_path, SMALL)
    out = tmp_path / "out"
    manifest = shadelab.sweep(path, out)
    assert manifest == json.loads((out / "manifest.json").read_text())
    images = manifest["images"]
    assert len(images) == 4 and all(e["status"] == "done" for e in images)
    assert images[1]["params"] == {"materials.plastic.exponent": 10.0, "render.integrator": "path"}
    assert all(e["seed"] == 0 and e["render_seconds"] > 0 for e in images)
    for entry in images:
        assert (out / entry["file"]).is_file() and entry["file"].endswith(".png")
        assert entry["file"] == f"images/{entry['key']}.png"
    assert not [p for p in (out / "images").iterdir() if p.name.startswith(".")]  # no temp files left
    # each image is the public API's render of the job's scene, bit for bit
    job = plan_jobs(read_sweep(path))[1]
    expected = shadelab.render(shadelab.load_scene(job.scene_path, document=job.document))
    assert np.array_equal(load_image(out / images[1]["linear"]), expected)
    assert load_image(out / images[1]["linear"]).shape == (24, 32, 3)
    sheet = load_image(out / manifest["sheet"])
    assert sheet.shape[0] > 2 * 24 and sheet.shape[1] > 2 * 32  # 2 x 2 cells and labels


def test_resume_renders_only_what_is_missing(tmp_path):
    path = _sweep_file(tmp_path, SMALL)
    out = tmp_path / "out"
    first = shadelab.sweep(path, out)
    gone = first["images"][2]
    os.remove(out / gone["file"])
    (out / "images" / f".{gone['key']}.png.tmp.png").write_bytes(b"half")  # a write cut short

    class Counting(InProcessExecutor):
        calls: list = []

        def submit(self, fn, /, *args, **kwargs):
            self.calls.append(args[0].index)
            return super().submit(fn, *args, **kwargs)

    again = shadelab.sweep(path, out, executor=Counting(), resume=True)
    assert Counting.calls == [2]
    assert all(e["status"] == "done" for e in again["images"])
    assert again["images"][0]["render_seconds"] == first["images"][0]["render_seconds"]
    # a changed value is a new content key: that image is rendered again, the others kept
    path.write_text(path.read_text().replace("80.0", "81.0"))
    Counting.calls.clear()
    shadelab.sweep(path, out, executor=Counting(), resume=True)
    assert Counting.calls == [2, 3]


def test_ctrl_c_keeps_the_finished_images_and_resume_renders_the_rest(tmp_path):
    body = """
[set]
"camera.resolution" = [64, 64]
"render.spp" = 64
"render.integrator" = "path"
[axes]
"render.seed" = [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16]
"""
    path = _sweep_file(tmp_path, body)
    out = tmp_path / "out"
    command = [str(BIN / "shadelab"), "sweep", str(path), "-o", str(out)]
    sweeper = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and sweeper.poll() is None:
            images = list((out / "images").iterdir()) if (out / "images").is_dir() else []
            if any(p.suffix == ".png" and not p.name.startswith(".") for p in images):
                break
            time.sleep(0.02)
        sweeper.send_signal(signal.SIGINT)
        _, err = sweeper.communicate(timeout=60)
    finally:
        if sweeper.poll() is None:
            sweeper.kill()
            sweeper.wait()
    assert sweeper.returncode == 130 and "interrupted" in err, err
    manifest = json.loads((out / "manifest.json").read_text())
    done = [e for e in manifest["images"] if e["status"] == "done"]
    pending = [e for e in manifest["images"] if e["status"] == "pending"]
    assert done and pending and len(done) + len(pending) == 16
    names = {p.name for p in (out / "images").iterdir()}
    assert not [n for n in names if n.startswith(".")]  # no temporary (partial) file is left
    assert names >= {Path(e[f]).name for e in done for f in ("file", "linear")}
    assert not names & {Path(e["file"]).name for e in pending}

    class Counting(InProcessExecutor):
        calls: list = []

        def submit(self, fn, /, *args, **kwargs):
            self.calls.append(args[0].index)
            return super().submit(fn, *args, **kwargs)

    again = shadelab.sweep(path, out, executor=Counting(), resume=True)
    assert sorted(Counting.calls) == sorted(e["index"] for e in pending)
    assert all(e["status"] == "done" for e in again["images"])


def test_sweep_command_and_the_shipped_example_parse(tmp_path, capsys):
    path = _sweep_file(tmp_path, SMALL.replace('"render.integrator" = ["raster", "path"]', ""))
    assert main(["sweep", str(path), "-o", str(tmp_path / "out")]) == 0
    assert "swept 2 of 2 images" in capsys.readouterr().out
    example = Path(__file__).parent.parent / "examples" / "sweeps" / "bunny-shading.toml"
    jobs = plan_jobs(read_sweep(example))
    assert len(jobs) == 9 and jobs[0].document["camera"]["resolution"] == [160, 160]


def test_executors_give_the_same_images_bit_for_bit(tmp_path, cluster):
    path = _sweep_file(tmp_path, SMALL)
    here = shadelab.sweep(path, tmp_path / "here")
    pool = shadelab.sweep(path, tmp_path / "pool", workers=2)
    dask = shadelab.sweep(path, tmp_path / "dask", executor=cluster.get_executor())
    workers = {e["worker"] for e in pool["images"]} | {e["worker"] for e in dask["images"]}
    assert len(workers) >= 3  # not this process
    reference = _images(tmp_path / "here", here)
    for out, manifest in ((tmp_path / "pool", pool), (tmp_path / "dask", dask)):
        assert [e["key"] for e in manifest["images"]] == [e["key"] for e in here["images"]]
        for a, b in zip(reference, _images(out, manifest), strict=True):
            assert np.array_equal(a, b)


def _threads_of_a_task() -> tuple[int, int]:
    import numba

    from shadelab.sweep.executors import use_task_threads

    before = numba.get_num_threads()
    use_task_threads()
    return before, numba.get_num_threads()


def test_a_dask_task_gets_its_share_of_the_hosts_cores(cluster):
    """Two one-thread workers on one host: each task runs Numba on half the cores (at least 1), as a
    local pool's workers do; outside a Dask worker the count is left alone."""
    import numba

    cores = len(os.sched_getaffinity(0))
    _, after = cluster.submit(_threads_of_a_task, pure=False).result()
    assert after == min(max(1, cores // 2), numba.config.NUMBA_NUM_THREADS)
    assert _threads_of_a_task() == (numba.get_num_threads(), numba.get_num_threads())


def test_the_manifest_has_a_line_per_image(tmp_path):
    path = _sweep_file(tmp_path, SMALL)
    manifest = shadelab.sweep(path, tmp_path / "out")
    lines = (tmp_path / "out" / "manifest.json").read_text().splitlines()
    image_lines = [line for line in lines if line.lstrip().startswith('{"index"')]
    assert [json.loads(line.rstrip(",")) for line in image_lines] == manifest["images"]


# ---- a worker killed mid-sweep ----------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(processes: list[subprocess.Popen]) -> None:
    for p in processes:
        if p.poll() is None:
            p.terminate()
    for p in processes:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def test_a_worker_killed_mid_sweep_loses_no_image(tmp_path):
    import dask.distributed as distributed

    address = f"tcp://127.0.0.1:{_free_port()}"
    common = ["--no-dashboard"]
    processes = []
    try:
        processes.append(
            subprocess.Popen(
                [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1]]
                + common,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        for _ in range(2):
            processes.append(
                subprocess.Popen(
                    [str(BIN / "dask"), "worker", address, "--host", "127.0.0.1", "--nthreads", "1"]
                    + ["--no-nanny"]
                    + common,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        with distributed.Client(address, timeout=30) as watcher:
            watcher.wait_for_workers(2, timeout=60)
            pids = watcher.run(os.getpid)
            body = SMALL.replace("[10.0, 80.0]", "[10.0, 20.0, 40.0, 80.0]")
            path = _sweep_file(tmp_path, body)
            out = tmp_path / "out"
            outcome: dict = {}

            def run():
                try:
                    outcome["manifest"] = shadelab.sweep(path, out, scheduler=address)
                except BaseException as e:  # noqa: BLE001 - reported by the assertion below
                    outcome["error"] = e

            sweeper = threading.Thread(target=run)
            sweeper.start()
            killed = None
            deadline = time.monotonic() + 60
            while killed is None and time.monotonic() < deadline and sweeper.is_alive():
                busy = [w for w, tasks in watcher.processing().items() if tasks]
                if busy:
                    killed = pids[busy[0]]
                    os.kill(killed, signal.SIGKILL)
                time.sleep(0.01)
            sweeper.join(timeout=120)
        assert killed is not None, "no worker was seen rendering"
        assert not sweeper.is_alive() and "error" not in outcome, outcome
        manifest = outcome["manifest"]
        assert len(manifest["images"]) == 8 and all(e["status"] == "done" for e in manifest["images"])
        assert all(not e["worker"].endswith(f":{killed}") for e in manifest["images"])
        reference = shadelab.sweep(path, tmp_path / "here")
        for a, b in zip(_images(tmp_path / "here", reference), _images(out, manifest), strict=True):
            assert np.array_equal(a, b)
    finally:
        _stop(processes)


def test_a_local_worker_killed_mid_sweep_loses_no_image(tmp_path):
    import multiprocessing

    path = _sweep_file(tmp_path, SMALL.replace("[10.0, 80.0]", "[10.0, 20.0, 40.0, 80.0]"))
    out = tmp_path / "out"
    before = set(multiprocessing.active_children())
    outcome: dict = {}

    def run():
        try:
            outcome["manifest"] = shadelab.sweep(path, out, workers=2)
        except BaseException as e:  # noqa: BLE001 - reported by the assertion below
            outcome["error"] = e

    sweeper = threading.Thread(target=run)
    sweeper.start()
    killed = None
    deadline = time.monotonic() + 120
    while killed is None and time.monotonic() < deadline and sweeper.is_alive():
        started = (out / "manifest.json").is_file()
        pool = [p for p in multiprocessing.active_children() if p not in before and p.pid]
        if started and len(pool) == 2:
            killed = pool[0].pid
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.01)
    sweeper.join(timeout=180)
    assert killed is not None, "no worker process was seen"
    assert not sweeper.is_alive() and "error" not in outcome, outcome
    manifest = outcome["manifest"]
    assert all(e["status"] == "done" for e in manifest["images"]) and len(manifest["images"]) == 8
    assert all(not e["worker"].endswith(f":{killed}") for e in manifest["images"])


# ---- the split render --------------------------------------------------------------------------------
def test_split_plan_covers_rows_and_samples_once():
    parts = plan_parts(32, 10, 7, 3, 2)
    assert len(parts) == 6
    cover = np.zeros((10, 7), int)
    for (x0, y0, x1, y1), (s0, s1) in parts:
        assert (x0, x1) == (0, 32)
        cover[y0:y1, s0:s1] += 1
    assert (cover == 1).all()
    assert parse_split("4x2") == (4, 2)
    with pytest.raises(ShadelabError, match="TILESxSAMPLES"):
        parse_split("4by2")
    with pytest.raises(ShadelabError, match="9 sample ranges for 7 spp"):
        plan_parts(32, 10, 7, 1, 9)


def test_split_render_equals_the_single_render_on_every_executor(tmp_path, cluster):
    overrides = {"width": 32, "height": 32, "spp": 8}
    scene = shadelab.load_scene(BOX)
    single = shadelab.render(scene, **overrides)
    tiles_only = render_split(scene, 4, 1, **overrides)
    assert np.array_equal(tiles_only, single)  # one sample range: the same additions
    split = render_split(scene, 3, 4, **overrides)
    np.testing.assert_allclose(split, single, rtol=4e-7, atol=1e-9)
    assert np.abs(split - single).max() > 0 or np.array_equal(split, single)
    with local_processes(2) as pool:
        assert np.array_equal(render_split(str(BOX), 3, 4, pool, **overrides), split)
    assert np.array_equal(render_split(str(BOX), 3, 4, cluster.get_executor(), **overrides), split)


def test_render_command_split_writes_the_merged_image(tmp_path):
    out = tmp_path / "box.npy"
    argv = ["render", str(BOX), "-o", str(out), "--width", "32", "--height", "32", "--spp", "8"]
    assert main(argv + ["--split", "3x4", "--workers", "2"]) == 0
    expected = render_split(str(BOX), 3, 4, width=32, height=32, spp=8)
    assert np.array_equal(np.load(out), expected)
    assert main(argv + ["--split", "2y2"]) == 2
    raster = ["render", str(SPHERE), "-o", str(out), "--split", "2x1"]
    assert main(raster) == 2
