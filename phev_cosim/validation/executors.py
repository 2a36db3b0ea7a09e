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
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, ProcessPoolExecutor, wait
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


class _GroupFeed:
    """Which task a local worker takes next, when tasks come in groups (in the default run: one
    per DDP variant, each of which compiles its own numba kernel on a new machine).

    Each group keeps its given order (largest first). At the start the workers take the first
    task of different groups, so no two of them compile the same kernel at once; a worker then
    stays with its group; once that is done it takes the smallest task of the group with the
    most left, and then works in that group (largest first). With every kernel compiled this
    balanced as well as one largest-first list (docs/validation.md, "Time of the default run").
    """

    def __init__(self, tasks: list, group: Callable):
        self.queues: dict = {}
        for t in tasks:
            self.queues.setdefault(group(t), []).append(t)
        self.group = group

    def first(self, workers: int) -> list:
        out: list = []
        while len(out) < workers and any(self.queues.values()):
            for q in self.queues.values():
                if q and len(out) < workers:
                    out.append(q.pop(0))
        return out

    def rest(self) -> list:
        """Every task not yet handed out (and no more to hand out)."""
        out = [t for q in self.queues.values() for t in q]
        self.queues = {}
        return out

    def after(self, done) -> object | None:
        own = self.queues.get(self.group(done))
        if own:
            return own.pop(0)
        rest = [q for q in self.queues.values() if q]
        return max(rest, key=len).pop() if rest else None


def run_tasks(fn: Callable, tasks: Iterable, executor: str = "local", workers: int = 2,
              scheduler: str | None = None, group: Callable | None = None,
              ) -> Iterator[tuple[object, object, BaseException | None]]:
    """Run ``fn(task)`` for every task; yield ``(task, result, error)`` in completion order.

    ``group(task)``, for the local pool: tasks of one group share a costly first step (a kernel
    to compile); the workers start on different groups (:class:`_GroupFeed`). Without it, and
    with Dask, the tasks are started in the order given.
    """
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
            feed = _GroupFeed(tasks, group) if group is not None else None
            try:               # every worker is started by these first submissions
                futs = {ex.submit(fn, t): t for t in (feed.first(workers) if feed else tasks)}
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
                signal.signal(signal.SIGINT, held)
            if caught:
                raise KeyboardInterrupt
            broken: BaseException | None = None
            while futs:
                for f in wait(futs, return_when=FIRST_COMPLETED).done:
                    t = futs.pop(f)
                    nxt = feed.after(t) if feed and broken is None else None
                    if nxt is not None:
                        try:
                            futs[ex.submit(fn, nxt)] = nxt
                        except BrokenExecutor as e:      # a worker died: the tasks not started fail with it
                            broken = e
                            yield nxt, None, e
                    err = f.exception()
                    yield t, (None if err else f.result()), err
            if broken is not None:
                for t in feed.rest():
                    yield t, None, broken
        except BaseException:                # Ctrl-C or a closed generator: stop now, not after every task
            # killed, not terminated, and reaped before this process lets go of their pipes: a
            # worker still reading its start-up data would otherwise print a traceback
            procs = list(getattr(ex, "_processes", {}).values())
            for proc in procs:
                proc.kill()
            for proc in procs:
                proc.join(timeout=10)
            # and the pool's manager thread ended before this process exits: Python 3.11's exit
            # hook wakes it through a pipe, unlocked, that the thread closes as it ends, and
            # losing that race printed "Exception ignored ... Bad file descriptor" after the
            # interrupt's one line
            manager = getattr(ex, "_executor_manager_thread", None)
            ex.shutdown(wait=False, cancel_futures=True)
            if manager is not None:
                manager.join(timeout=10)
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
