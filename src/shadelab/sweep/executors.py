"""Where jobs run: in this process, in local worker processes, or on a Dask distributed cluster.

Every place is a ``concurrent.futures.Executor``; the sweep and the split render only submit a
module-level function and wait for its futures, so any other executor works the same.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import sys

from ..errors import ShadelabError

CONNECT_SECONDS = 10.0


class InProcessExecutor(cf.Executor):
    """Runs each submitted call at once, in the calling thread (Numba's threads use every core).
    KeyboardInterrupt propagates from ``submit``; any other exception is kept in the future."""

    def submit(self, fn, /, *args, **kwargs) -> cf.Future:
        future: cf.Future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as e:  # noqa: BLE001 - kept in the future, as an executor does
            future.set_exception(e)
        return future


def _init_local_worker(threads: int) -> None:
    import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))


def local_processes(workers: int) -> cf.ProcessPoolExecutor:
    """A pool of ``workers`` spawned processes (not forked: Numba's threads do not survive a fork),
    each with its share of the cores for Numba's threads (the thread count never changes an image).
    They share this machine's compiled-kernel cache, so only the first compiles."""
    if workers < 1:
        raise ShadelabError(f"--workers {workers}: expected at least 1")
    threads = max(1, _usable_cores() // workers)
    return cf.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_init_local_worker,
        initargs=(threads,),
    )


_dask_task_threads: int | None = None  # this Dask worker process's Numba threads a task, once asked


def _usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _dask_threads_on_host() -> int | None:
    """The Dask threads of every worker on this worker's host (from the scheduler), or None outside a
    Dask worker."""
    if "distributed" not in sys.modules:  # a Dask worker has it imported; no one else pays the import
        return None
    try:
        from distributed import get_client, get_worker
        from distributed.comm import get_address_host
    except ImportError:
        return None
    try:
        host = get_address_host(get_worker().address)
    except ValueError:  # not in a Dask worker
        return None
    workers = get_client().scheduler_info(n_workers=-1)["workers"]
    return sum(w["nthreads"] for address, w in workers.items() if get_address_host(address) == host)


def use_task_threads() -> None:
    """On a Dask worker, give this task (Numba's thread count is per calling thread) its share of the
    host's cores: the usable cores over the Dask threads of all workers on the host, at least 1, as
    :func:`local_processes` gives its workers. Elsewhere nothing changes. The thread count never
    changes an image."""
    global _dask_task_threads
    if _dask_task_threads is None:
        threads_on_host = _dask_threads_on_host()
        if threads_on_host is None:
            return
        _dask_task_threads = max(1, _usable_cores() // max(threads_on_host, 1))
    import numba

    numba.set_num_threads(min(_dask_task_threads, numba.config.NUMBA_NUM_THREADS))


def dask_client(address: str):
    """A ``dask.distributed.Client`` connected to the scheduler at ``address`` (``tcp://HOST:PORT``).
    Raises ShadelabError when Dask is not installed or the scheduler does not answer."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise ShadelabError(
            f"--scheduler {address}: Dask is not installed (pip install 'shadelab[dask]')"
        ) from None
    try:
        return Client(address, timeout=CONNECT_SECONDS)
    except (OSError, TimeoutError, ValueError) as e:
        raise ShadelabError(f"--scheduler {address}: cannot reach the scheduler ({e})") from None


def dask_executor(client) -> cf.Executor:
    """The client's ``concurrent.futures`` face; each call is a new task (``pure=False``)."""
    return client.get_executor(pure=False)
