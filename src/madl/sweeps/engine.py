"""Where a sweep's jobs run: in this process (:class:`SerialEngine`) or on Dask distributed (:class:`DaskEngine`).

Both take plain functions and picklable arguments and hand results back as
they finish; the runner (:mod:`madl.sweeps.runner`) does not know which one it
drives. Without a scheduler address, :func:`dask_engine` starts a
``LocalCluster`` of worker *processes* (one thread each: the solvers are
single-threaded and hold the GIL in places) and shuts it down on close; with
one, it connects to the running cluster and fails within ``connect_timeout_s``
if nothing answers.

Each local worker is one process with one thread and ``MADL_THREADS=1``
(unless set): the compiled functions' own threads would otherwise compete
with the other workers for the cores (measured on 2 cores, rigid case 1: a
serial loop of 12 touch searches takes 9.2 s with two threads per
evaluation and 6.5 s with one). Dask's statistical profiler is off on the
local workers (it samples every worker's stack every 10 ms).
"""

from __future__ import annotations

import logging
import os
from typing import Callable, Iterator

from madl.errors import MadlError

__all__ = ["SchedulerError", "SerialEngine", "DaskEngine", "dask_engine", "CONNECT_TIMEOUT_S"]

CONNECT_TIMEOUT_S = 5.0


class SchedulerError(MadlError):
    """The Dask scheduler cannot be reached, or a local cluster cannot be started."""


class SerialEngine:
    """Runs each job when its result is asked for, in submission order, in this process."""

    n_workers = 1
    description = "this process"

    def __init__(self):
        self._queue: list = []

    def submit(self, fn: Callable, arg) -> int:
        self._queue.append((fn, arg))
        return len(self._queue) - 1

    def results(self, handles) -> Iterator[tuple[int, object, BaseException | None]]:
        for h in list(handles):
            fn, arg = self._queue[h]
            try:
                yield h, fn(arg), None
            except MadlError as exc:
                yield h, None, exc

    def cancel(self, handles) -> None:
        pass

    def lost(self, exc: BaseException) -> bool:
        return False

    def close(self) -> None:
        pass


class DaskEngine:
    """Jobs as Dask futures; results in the order they finish."""

    def __init__(self, client, cluster=None):
        self.client, self.cluster = client, cluster
        info = client.scheduler_info()
        workers = info.get("workers", {})
        self.n_workers = max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))
        where = "local cluster" if cluster is not None else f"scheduler {client.scheduler.address}"
        self.description = f"{where}, {len(workers)} worker(s), {self.n_workers} thread(s)"

    def submit(self, fn: Callable, arg):
        return self.client.submit(fn, arg, pure=False)

    def results(self, handles) -> Iterator[tuple[object, object, BaseException | None]]:
        from distributed import as_completed

        for fut in as_completed(list(handles)):
            if fut.cancelled():
                continue
            if fut.status == "error":
                yield fut, None, fut.exception()
            else:
                yield fut, fut.result(), None
            fut.release()

    def lost(self, exc: BaseException) -> bool:
        """The job did not fail: its worker died or the job was cancelled (e.g. Ctrl-C reached the workers too)."""
        import asyncio
        import concurrent.futures

        from distributed.comm.core import CommClosedError
        from distributed.scheduler import KilledWorker

        return isinstance(exc, (KilledWorker, CommClosedError, asyncio.CancelledError,
                                concurrent.futures.CancelledError, KeyboardInterrupt))

    def cancel(self, handles) -> None:
        pending = [f for f in handles if not f.done()]
        if pending:
            self.client.cancel(pending, force=True)

    def close(self) -> None:
        try:
            self.client.close(timeout=10)
        finally:
            if self.cluster is not None:
                self.cluster.close(timeout=10)


def dask_engine(scheduler: str | None = None, workers: int | None = None,
                connect_timeout_s: float = CONNECT_TIMEOUT_S) -> DaskEngine:
    """Connect to ``scheduler`` (``tcp://host:8786``), or start a LocalCluster of ``workers`` processes.

    ``workers`` defaults to the number of cores. Raises :class:`SchedulerError`
    (one line) when the scheduler does not answer within ``connect_timeout_s``.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - a dependency
        raise SchedulerError(f"dask distributed is not installed ({exc}); pip install 'dask[distributed]'") from None
    if workers is not None and workers < 1:
        raise SchedulerError(f"--workers {workers}: must be >= 1")
    if scheduler is not None:
        if workers is not None:
            raise SchedulerError("--workers: only for the local cluster; an existing cluster has its own workers")
        try:
            client = Client(scheduler, timeout=connect_timeout_s)
        except (OSError, TimeoutError, ValueError) as exc:
            text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise SchedulerError(f"--scheduler {scheduler}: no Dask scheduler answered within "
                                 f"{connect_timeout_s:g} s ({text})") from None
        return DaskEngine(client)
    import dask

    n = workers or os.cpu_count() or 1
    env = {"MADL_THREADS": os.environ.get("MADL_THREADS", "1")}
    try:
        with dask.config.set({"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "500ms",
                              "distributed.admin.system-monitor.interval": "2s"}):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                                   silence_logs=logging.ERROR, env=env)
        client = Client(cluster)
    except (OSError, TimeoutError, RuntimeError) as exc:
        raise SchedulerError(f"could not start a local Dask cluster of {n} workers ({exc})") from None
    return DaskEngine(client, cluster)
