"""``shadelab.sweep``: render every image of a sweep file on an executor, writing each as it arrives.

The order of work: parse the sweep file, plan the jobs and build every job's scene (any bad key or
value stops here, before a render and before DIR is made); skip, with ``resume``, the jobs whose
image files are already in DIR (their names are their content keys); submit the others; write each
result (the worker's encoded linear file, then its PNG, each atomically) and the manifest as results
arrive; then the contact sheet. A job is done exactly when both its files exist, so an interrupted
sweep loses only the images in flight, and ``resume`` renders just those that are missing.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import time
from concurrent.futures.process import BrokenProcessPool

from ..atomic import write_bytes_atomically
from ..errors import ShadelabError
from .executors import InProcessExecutor, dask_client, dask_executor, local_processes
from .jobs import Job, check_jobs, plan_jobs
from .manifest import DONE, FAILED, new_manifest, read_manifest, write_manifest
from .sheet import write_sheet
from .spec import read_sweep
from .task import JobResult, render_job

MAX_POOL_RESTARTS = 3  # local worker pools rebuilt after a worker died, before the jobs count as failed
MANIFEST_SECONDS = 0.5  # the manifest is rewritten at most this often while results arrive


def _shutdown(executor: cf.Executor, cancel: bool) -> None:
    try:
        executor.shutdown(wait=not cancel, cancel_futures=cancel)
    except TypeError:  # executors without cancel_futures (Dask's)
        executor.shutdown(wait=not cancel)


def _prepare_folder(out_dir: str) -> None:
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise ShadelabError(f"-o {out_dir!r}: is a file, expected a folder")
    parent = os.path.dirname(os.path.abspath(out_dir))
    if not os.path.isdir(parent):
        raise ShadelabError(f"-o {out_dir!r}: folder {parent!r} does not exist")
    os.makedirs(os.path.join(out_dir, "images"), exist_ok=True)
    if not os.access(os.path.join(out_dir, "images"), os.W_OK):
        raise ShadelabError(f"-o {out_dir!r}: not writable")


class _Writer:
    """Writes results into DIR and keeps the manifest up to date."""

    def __init__(self, out_dir: str, manifest: dict, bar=None):
        self.out_dir, self.manifest, self.bar = out_dir, manifest, bar
        self.written = 0.0

    def entry(self, job: Job) -> dict:
        return self.manifest["images"][job.index]

    def save(self, force: bool = False) -> None:
        if force or time.monotonic() - self.written >= MANIFEST_SECONDS:
            write_manifest(self.out_dir, self.manifest)
            self.written = time.monotonic()

    def done(self, job: Job, result: JobResult) -> None:
        png, linear = job.files
        write_bytes_atomically(os.path.join(self.out_dir, linear), result.linear)
        write_bytes_atomically(os.path.join(self.out_dir, png), result.png)
        self.entry(job).update(
            status=DONE,
            render_seconds=round(result.render_seconds, 6),
            task_seconds=round(result.task_seconds, 6),
            overhead_cpu_seconds=round(result.overhead_cpu_seconds, 6),
            worker=result.worker,
            tonemap=result.tonemap,
        )
        self.entry(job).pop("error", None)
        self.tick()

    def failed(self, job: Job, error: BaseException) -> None:
        message = str(error) if isinstance(error, ShadelabError) else f"{type(error).__name__}: {error}"
        self.entry(job).update(status=FAILED, error=message)
        self.tick()

    def tick(self) -> None:
        if self.bar is not None:
            self.bar.update(1)
        self.save()


def _settle(future: cf.Future, job: Job, remaining: dict, writer: _Writer) -> bool:
    """Hand a finished future's outcome to ``writer``; False when its worker pool broke (the job
    stays in ``remaining``)."""
    try:
        result = future.result()
    except BrokenProcessPool:
        return False
    except Exception as e:  # noqa: BLE001 - a job's failure is recorded, the sweep goes on
        writer.failed(job, e)
    else:
        writer.done(job, result)
    remaining.pop(job.index)
    return True


def _run_jobs(jobs: list[Job], make_executor, owned: bool, restartable: bool, writer: _Writer) -> None:
    """Submit ``jobs`` and hand each outcome to ``writer``; a local pool whose worker died is rebuilt
    and given the jobs it had not finished (``restartable``)."""
    remaining = {job.index: job for job in jobs}
    restarts = 0
    while remaining:
        executor = make_executor()
        intact, cancel = True, True
        futures: dict[cf.Future, Job] = {}
        try:
            for job in list(remaining.values()):
                future = executor.submit(render_job, job)
                if future.done():  # an in-process executor has already run it
                    intact &= _settle(future, job, remaining, writer)
                else:
                    futures[future] = job
            for future in cf.as_completed(futures):
                intact &= _settle(future, futures[future], remaining, writer)
            cancel = False
        finally:
            if owned:
                _shutdown(executor, cancel)
        if not intact and restartable and restarts < MAX_POOL_RESTARTS:
            restarts += 1
            continue
        for job in remaining.values():
            writer.failed(job, ShadelabError("a worker process died while rendering it"))
        break


def sweep(
    sweep_file,
    out_dir,
    executor: cf.Executor | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = False,
) -> dict:
    """Render every image of ``sweep_file`` into ``out_dir`` and return the manifest (also written
    to ``out_dir/manifest.json``, see :mod:`shadelab.sweep.manifest`).

    Where the renders run: ``executor`` (any ``concurrent.futures.Executor``, e.g. a Dask client's
    ``get_executor()``; left running), else ``scheduler`` (``tcp://HOST:PORT`` of a Dask scheduler),
    else ``workers`` local processes, else this process. ``resume`` keeps the images already in
    ``out_dir`` whose content key matches and renders the rest. Raises ShadelabError for a bad sweep
    file before anything is rendered or written.
    """
    spec = read_sweep(sweep_file)
    jobs = plan_jobs(spec)
    check_jobs(spec, jobs)
    out_dir = os.fspath(out_dir)
    _prepare_folder(out_dir)

    manifest = new_manifest(spec, jobs)
    previous = read_manifest(out_dir) if resume else None
    old = {e.get("key"): e for e in (previous or {}).get("images", []) if e.get("status") == DONE}
    todo = []
    for job, entry in zip(jobs, manifest["images"], strict=True):
        if resume and all(os.path.isfile(os.path.join(out_dir, f)) for f in job.files):
            entry.update({k: v for k, v in old.get(job.key, {}).items() if k not in entry})
            entry["status"] = DONE
        else:
            todo.append(job)

    client = None
    if executor is not None:
        make, owned, restartable = (lambda: executor), False, False
    elif scheduler is not None:
        client = dask_client(scheduler)
        dask = dask_executor(client)
        make, owned, restartable = (lambda: dask), True, False
    elif workers is not None and workers > 0:
        make, owned, restartable = (lambda: local_processes(workers)), True, True
    else:
        make, owned, restartable = InProcessExecutor, True, False

    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc="sweep", unit="image", leave=False)
    writer = _Writer(out_dir, manifest, bar)
    writer.save(force=True)
    try:
        _run_jobs(todo, make, owned, restartable, writer)
    finally:
        if bar is not None:
            bar.close()
        writer.save(force=True)
        if client is not None:
            client.close()
    done = {e["index"] for e in manifest["images"] if e["status"] == DONE}
    manifest["sheet"] = write_sheet(out_dir, spec, jobs, done)
    writer.save(force=True)
    return manifest
