"""Executors: map a picklable function over picklable jobs, serially, in worker processes or on Dask.

The render pipeline (and the benchmark, generation and verification) only needs
:meth:`Executor.map_unordered` (results as they finish, each with its job's index) and
:meth:`Executor.close`.  Backends never see the executor: a job function asks
:func:`worker_backend` for the backend of its own process, which creates it on first use and
keeps it for the life of the process (one GL context or Blender subprocess per worker, not per
job).  :func:`make_executor` picks the engine:

- one worker: :class:`SerialExecutor` (this process);
- N workers: :class:`ProcessExecutor` (a local process pool, the default);
- ``scheduler="local"`` or ``"tcp://HOST:PORT"``: :class:`ccnord_usd.render.dask_executor.DaskExecutor`
  (a Dask ``LocalCluster`` of N worker processes, or an existing Dask cluster whose workers see
  the dataset folder on a shared filesystem).  Each Dask worker process then holds its own
  backend through :func:`worker_backend`, exactly like a process-pool worker.

Whatever the engine, callers collect results by job index, so outputs do not depend on the
order in which jobs finish.
"""

from __future__ import annotations

import atexit
import contextlib
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Protocol, TypeVar, runtime_checkable

J = TypeVar("J")
R = TypeVar("R")

#: One backend instance per (process, backend name), created on first use.
_BACKENDS: dict[str, Any] = {}


def worker_backend(name: str, factory: Callable[[], Any]) -> Any:
    """The backend ``name`` of the calling process, created with ``factory()`` on first use."""
    backend = _BACKENDS.get(name)
    if backend is None:
        if not _BACKENDS:
            atexit.register(close_worker_backends)  # a worker's backends are closed when it exits
        backend = factory()
        _BACKENDS[name] = backend
    return backend


def close_worker_backends() -> None:
    """Close and forget the backends of the calling process (errors while closing are ignored)."""
    while _BACKENDS:
        _, backend = _BACKENDS.popitem()
        with contextlib.suppress(Exception):
            backend.close()


@runtime_checkable
class Executor(Protocol):
    """What the render pipeline needs from an executor."""

    #: Number of jobs that run at the same time.
    workers: int

    def map_unordered(self, fn: Callable[[J], R], jobs: Iterable[J]) -> Iterator[tuple[int, R]]:
        """Run ``fn(job)`` for every job; yield ``(index of the job, result)`` as each finishes.

        An exception raised by ``fn`` is re-raised by the iterator (jobs not yet started are
        cancelled).
        """
        ...

    def close(self) -> None:
        """Release the workers (and the backends they hold)."""
        ...


class SerialExecutor:
    """Runs jobs one after the other in the calling process (``--workers 1``; debugging)."""

    workers = 1

    def map_unordered(self, fn: Callable[[J], R], jobs: Iterable[J]) -> Iterator[tuple[int, R]]:
        for index, job in enumerate(jobs):
            yield index, fn(job)

    def worker_pids(self) -> dict[str, int]:
        """No worker processes: jobs run in the calling process."""
        return {}

    def close(self) -> None:
        close_worker_backends()

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _die_with_parent() -> None:
    """Worker initializer: ask Linux to SIGKILL this worker when its parent dies.

    Without it, workers of a ``ccnord render`` killed with SIGKILL would keep rendering (and
    writing) while a rerun starts.  Elsewhere this does nothing.
    """
    with contextlib.suppress(Exception):
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    # Ctrl-C (and a SIGTERM sent to the whole process group) goes to the parent, which cancels
    # the pool and waits for the jobs in flight: a worker killed mid-write would leave a temporary
    # file, and workers should not print tracebacks.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


class ProcessExecutor:
    """Runs jobs in ``workers`` processes (spawned: no GL or USD state is inherited).

    At most ``workers`` jobs are in flight at once, so jobs are handed out as workers free up
    and a failure stops the run after the jobs already running.
    """

    def __init__(self, workers: int | None = None, start_method: str = "spawn") -> None:
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self._pool = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=multiprocessing.get_context(start_method),
            initializer=_die_with_parent,
        )

    def map_unordered(self, fn: Callable[[J], R], jobs: Iterable[J]) -> Iterator[tuple[int, R]]:
        pending: dict[Future, int] = {}
        job_iter = iter(enumerate(jobs))
        exhausted = False
        try:
            while True:
                while not exhausted and len(pending) < self.workers:
                    try:
                        index, job = next(job_iter)
                    except StopIteration:
                        exhausted = True
                        break
                    pending[self._pool.submit(fn, job)] = index
                if not pending:
                    return
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in sorted(done, key=lambda f: pending[f]):
                    index = pending.pop(fut)
                    yield index, fut.result()
        finally:
            for fut in pending:
                fut.cancel()

    def worker_pids(self) -> dict[str, int]:
        """Worker number -> PID of the pool's live worker processes (spawned with the first jobs)."""
        processes = getattr(self._pool, "_processes", None) or {}  # CPython's pool keeps them by PID
        return {str(i): int(pid) for i, pid in enumerate(sorted(processes))}

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> ProcessExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_executor(workers: int | None, scheduler: str | None = None, *, connect_timeout: float | None = None) -> Any:
    """The executor for ``workers`` processes, or for a Dask ``scheduler``.

    Parameters
    ----------
    workers
        Worker processes (None or 0: ``os.cpu_count()``).  Without ``scheduler``: 1 gives a
        :class:`SerialExecutor`, more a :class:`ProcessExecutor`.  With ``scheduler="local"``:
        the number of Dask worker processes; ignored for a scheduler address.
    scheduler
        None (the local process pool), ``"local"`` (a Dask ``LocalCluster``) or a Dask scheduler
        address ``tcp://HOST:PORT``.
    connect_timeout
        Seconds to wait for a scheduler address (None: Dask's default).

    Raises
    ------
    ValueError
        For ``workers`` < 1.
    InputError
        For a malformed or unreachable scheduler address (see ``DaskExecutor``).
    """
    n = int(workers) if workers else (os.cpu_count() or 1)
    if n < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if scheduler is not None:
        from ccnord_usd.render.dask_executor import DaskExecutor

        return DaskExecutor(scheduler, n, connect_timeout=connect_timeout)
    return SerialExecutor() if n == 1 else ProcessExecutor(n)
