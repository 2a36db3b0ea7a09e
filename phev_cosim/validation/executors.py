"""Where independent runs execute: a local process pool or a Dask cluster (``dask.distributed``).

Both take a function and a list of tasks and yield ``(task, result, error)`` as runs finish; a
failed run yields its exception and the others go on. Results are identical whichever executor
ran them (each run is deterministic and self-contained). With Dask, each run returns only its
summary; DDP solutions stay in the cache folder (which must be reachable from every worker: a
shared file system, or the same machine). Only workers this module starts are set up by it (one
numba thread each, killed with their parent); the workers of a user's own Dask cluster are not
touched.
"""
from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context

EXECUTORS = ("local", "dask")


def _die_with_parent() -> None:
    """Linux: ask the kernel to kill this process when its parent dies (even by kill -9), so that
    no worker is left running on its own."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal
        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGKILL))   # PR_SET_PDEATHSIG
        except OSError:
            pass
        if os.getppid() == 1:                        # the parent is already gone
            os._exit(1)


def _worker_init(threads: int) -> None:
    _die_with_parent()
    import signal
    try:                    # Ctrl-C is the parent's to handle (one line); it then stops the workers
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:      # not the main thread (a Dask worker): Dask handles its own
        pass
    else:
        # started with SIGINT blocked (run_tasks): one that arrived meanwhile is discarded now
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    import numba
    numba.set_num_threads(threads)


def run_tasks(fn: Callable, tasks: Iterable, executor: str = "local", workers: int = 2,
              scheduler: str | None = None) -> Iterator[tuple[object, object, BaseException | None]]:
    """Run ``fn(task)`` for every task; yield ``(task, result, error)`` in completion order."""
    tasks = list(tasks)
    if executor not in EXECUTORS:
        raise ValueError(f"executor: expected one of {EXECUTORS}, got {executor!r}")
    if executor == "local":
        workers = max(1, min(workers, len(tasks)))
        if workers == 1:
            for t in tasks:
                try:
                    yield t, fn(t), None
                except Exception as e:  # noqa: BLE001 - reported to the caller with its task
                    yield t, None, e
            return
        threads = max(1, (os.cpu_count() or 1) // workers)
        ex = ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=_worker_init,
                                 initargs=(threads,))
        # a Ctrl-C while a worker's interpreter is still starting would abort it with a "Fatal
        # Python error" or a traceback on the terminal: the workers are started with SIGINT
        # blocked (they inherit the mask) and ignore it once they run; the parent holds it until
        # they are started
        import signal
        caught: list[int] = []              # a Ctrl-C delivered through another thread is held too
        held = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            try:
                futs = {ex.submit(fn, t): t for t in tasks}
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
                signal.signal(signal.SIGINT, held)
            if caught:
                raise KeyboardInterrupt
            for f in as_completed(futs):
                err = f.exception()
                yield futs[f], (None if err else f.result()), err
        except BaseException:                # Ctrl-C or a closed generator: stop now, not after every task
            # killed, not terminated, and reaped before this process lets go of their pipes: a
            # worker still reading its start-up data would otherwise print a traceback
            procs = list(getattr(ex, "_processes", {}).values())
            for proc in procs:
                proc.kill()
            for proc in procs:
                proc.join(timeout=10)
            ex.shutdown(wait=False, cancel_futures=True)
            raise
        ex.shutdown()
        return
    yield from _run_dask(fn, tasks, workers, scheduler)


def _run_dask(fn, tasks, workers, scheduler):
    from distributed import Client, LocalCluster
    from distributed import as_completed as dask_completed
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, processes=True, threads_per_worker=1,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        if cluster is not None:
            # our own workers: one numba thread each, and gone with this process. A user's
            # cluster (``scheduler``) is theirs: its workers' set-up is left as it is.
            client.run(_worker_init, 1)
        futs = {client.submit(fn, t, pure=False): t for t in tasks}
        for f in dask_completed(list(futs)):
            t = futs[f]
            if f.status == "error":
                yield t, None, f.exception()
            else:
                yield t, f.result(), None
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
