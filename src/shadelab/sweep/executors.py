"""Where jobs run: in this process, in local worker processes, or on a Dask distributed cluster.

Every place is a ``concurrent.futures.Executor``; the sweep and the split render only submit a
module-level function and wait for its futures, so any other executor works the same.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os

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
    threads = max(1, (os.cpu_count() or 1) // workers)
    return cf.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_init_local_worker,
        initargs=(threads,),
    )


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
