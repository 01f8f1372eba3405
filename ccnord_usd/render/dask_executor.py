"""A Dask executor: the jobs of ``render``, ``benchmark``, ``generate`` and ``verify`` on a Dask cluster.

``--scheduler local`` starts a :class:`distributed.LocalCluster` of ``--workers N`` worker
processes (one thread each, so one job per process at a time, exactly like the process
pool); ``--scheduler tcp://HOST:PORT`` connects to a running Dask scheduler whose workers see
the dataset folder at the same path (a shared filesystem).  Each job is one Dask task (one
scene, or one chunk of scenes for generation).

Failures
--------
A worker process that dies (crash, out of memory, ``kill -9``, a machine lost) has its running
task rescheduled on another worker by the Dask scheduler; a task that has been on
``allowed_failures + 1`` dying workers (Dask's ``distributed.scheduler.allowed-failures``, 3 by
default) fails the run with :class:`WorkersLost`.  Re-running a task is safe because every job
of the project is idempotent: the render pipeline writes atomically and skips what a finished
``record.json`` entry proves done, and generation writes the same bytes again.  An exception
*raised* by a job (bad input, a backend error) is not retried (it would fail again): the
iterator re-raises it and cancels the tasks not yet finished.

Backends
--------
Jobs ask :func:`ccnord_usd.render.executor.worker_backend` for their backend, so each Dask
worker process holds one backend (one GL context) for its life, as a process-pool worker does.
Worker processes of a local cluster inherit this process's environment; before any job runs
they are given the headless-VTK setting (``VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow`` when
there is no display), and remote workers get the same from the VTK backend, which sets it before
it imports VTK.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from ccnord_usd.errors import InputError

J = TypeVar("J")
R = TypeVar("R")

#: ``local`` or a Dask scheduler address.
LOCAL = "local"
_ADDRESS = re.compile(r"^(tcp|tls|ws|wss|inproc)://[^\s/]+$")

#: Environment a local cluster's nannies set before starting a worker process: none of Dask's
#: defaults.  Not its ``OMP_NUM_THREADS``/``MKL_NUM_THREADS``/``OPENBLAS_NUM_THREADS=1`` caps (some
#: numpy/BLAS results differ in the last bits with the thread count), and not its
#: ``MALLOC_TRIM_THRESHOLD_=65536``: setting any glibc malloc threshold switches off glibc's
#: dynamic mmap threshold, so large arrays become fresh ``mmap`` s whose pages fault in again.
#: In a Dask worker (tasks on a worker thread) that cost little: 8 scenes at 1400x965 on 2
#: workers, 2,700-9,300 page faults and 0.36-0.42 s of system CPU, against 260-640 and
#: 0.26-0.31 s without.  But the nanny writes its pre-spawn variables into *this* process's
#: environment when it spawns a worker and leaves them there, so a process pool started later
#: in the same process inherited the variable, and its jobs (on the workers' main threads) took
#: 920,000-960,000 page faults and 2.8-2.9 s of system CPU for the same 8 scenes, against
#: 1,900-5,600 and 0.22-0.32 s (one process without workers: 890,000 vs 37,000, 2.1 vs 0.27 s).
#: Now pool and Dask workers do the same work (user CPU 6.6-7.2 vs 6.6-6.9 s for those scenes).
#: Only the nanny's own ``PYTHONHASHSEED`` still reaches this process (nothing here uses hash()).
WORKER_PRE_SPAWN_ENVIRON: dict[str, object] = {}

#: Dask configuration of a local cluster (its scheduler and nannies run in this process, the
#: workers get it from their nannies): less background work on the cores the jobs need.  Dask's
#: statistical profiler (a thread waking every 10 ms to walk the task's stack) is off, and the
#: event-loop tick (20 ms), the system monitor (500 ms) and the memory monitor (100 ms) run less
#: often; all of them feed the dashboard and the logs only, except the memory monitor, which
#: now pauses or restarts a worker near its memory limit within 1 s instead of 0.1 s.  An idle
#: cluster of 2 workers used 0.94 CPU seconds per 10 s with Dask's defaults (5 % of 2 cores,
#: taken from every run) and 0.13 s with these.
LOCAL_CLUSTER_CONFIG: dict[str, object] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}


def restore_large_block_reuse() -> bool:
    """Undo ``MALLOC_TRIM_THRESHOLD_`` in this process, when it was started with it (glibc only).

    A worker started by ``dask worker`` (a remote machine's worker) gets Dask's default
    ``MALLOC_TRIM_THRESHOLD_=65536``, which fixes glibc's thresholds low for the life of the
    process (see :data:`WORKER_PRE_SPAWN_ENVIRON`).  The dynamic rule cannot be switched on again,
    so the thresholds are set as the benchmark's jobs set them
    (:func:`ccnord_usd.constancy._memory.keep_freed_memory`: blocks below 32 MB from the heap,
    up to 1 GB of freed memory kept for reuse).  Only where memory comes from changes; no
    computed value does.

    Returns
    -------
    bool
        True when the thresholds were set; False without the variable or without glibc.
    """
    if "MALLOC_TRIM_THRESHOLD_" not in os.environ:
        return False
    from ccnord_usd.constancy._memory import keep_freed_memory

    return keep_freed_memory()


class WorkersLost(BrokenProcessPool):
    """A task's Dask workers died too often (the scheduler gave up on it).

    A subclass of :class:`concurrent.futures.process.BrokenProcessPool`, so callers that handle
    a dead process-pool worker ("rerun to resume") handle a lost Dask worker the same way.
    """


def check_scheduler_address(text: str) -> str:
    """``text`` when it is ``local`` or ``PROTOCOL://HOST:PORT``; else :class:`ValueError`."""
    value = text.strip()
    if value == LOCAL or _ADDRESS.match(value):
        return value
    raise ValueError(f"{text!r} is not 'local' or a Dask scheduler address like tcp://HOST:8786")


def _prepare_worker_environment() -> int:
    """Run in every worker process before jobs: the headless VTK setting; returns the PID."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    restore_large_block_reuse()
    # A local cluster's workers should not outlive this process (as with the process pool).
    with contextlib.suppress(Exception):
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    return os.getpid()


def _environment_plugin():
    """A worker plugin that runs :func:`_prepare_worker_environment` in each (re)started worker."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class _HeadlessEnvironment(WorkerPlugin):
        name = "ccnord-headless-environment"

        def setup(self, worker: Any) -> None:
            _prepare_worker_environment()

    return _HeadlessEnvironment()


class DaskExecutor:
    """Runs jobs as Dask tasks, on a local cluster or an existing scheduler.

    Parameters
    ----------
    scheduler
        ``"local"`` (start a :class:`distributed.LocalCluster` of ``workers`` processes, one
        thread each) or a scheduler address ``tcp://HOST:PORT``.
    workers
        Worker processes of a local cluster (None or 0: ``os.cpu_count()``); ignored for an
        address (the cluster's workers are what they are).
    connect_timeout
        Seconds to wait for an address to answer (None: Dask's
        ``distributed.comm.timeouts.connect``, 30 s by default).

    Raises
    ------
    InputError
        When ``dask[distributed]`` is not installed, the address is malformed or the scheduler
        cannot be reached (one line naming the address).
    """

    def __init__(self, scheduler: str, workers: int | None = None, *, connect_timeout: float | None = None) -> None:
        try:
            import distributed
        except ImportError as exc:  # pragma: no cover - the lock installs it
            raise InputError(f"--scheduler needs dask[distributed] ({exc}); run bin/setup") from exc
        try:
            address = check_scheduler_address(scheduler)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        self.scheduler = address
        self._cluster = None
        if address == LOCAL:
            n = int(workers) if workers else (os.cpu_count() or 1)
            if n < 1:
                raise ValueError(f"workers must be >= 1, got {workers}")
            import dask

            # Dask caps OMP/MKL/OpenBLAS threads at 1 in worker processes by default; results of
            # some numpy/BLAS calls depend on the thread count in the last bits, so the workers
            # keep this process's environment instead (as the process pool's workers do).
            with dask.config.set({"distributed.nanny.pre-spawn-environ": dict(WORKER_PRE_SPAWN_ENVIRON),
                                  **LOCAL_CLUSTER_CONFIG}):
                self._cluster = distributed.LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,  # no dashboard; its health-check HTTP server on a free port:
                    scheduler_kwargs={"dashboard_address": ":0"},
                    silence_logs=logging.ERROR,
                )
            self._client = distributed.Client(self._cluster, set_as_default=False)
        else:
            try:
                timeout = {} if connect_timeout is None else {"timeout": connect_timeout}
                self._client = distributed.Client(address, set_as_default=False, **timeout)
            except (OSError, TimeoutError) as exc:
                detail = " ".join(str(exc).split()) or type(exc).__name__
                raise InputError(f"Dask scheduler {address}: cannot connect ({detail[:200]})") from None
        with contextlib.suppress(Exception):
            self._client.register_plugin(_environment_plugin())
        self._client.run(_prepare_worker_environment)
        nthreads = self._client.nthreads()
        self.workers = max(1, sum(nthreads.values()))

    @property
    def client(self) -> Any:
        """The :class:`distributed.Client` (tests use it to find and kill worker processes)."""
        return self._client

    def worker_pids(self) -> dict[str, int]:
        """Worker address -> PID of that worker process."""
        return dict(self._client.run(os.getpid))

    def map_unordered(self, fn: Callable[[J], R], jobs: Iterable[J]) -> Iterator[tuple[int, R]]:
        """Run ``fn(job)`` as one Dask task per job; yield ``(index, result)`` as tasks finish.

        A job's exception is re-raised (its type kept) and the unfinished tasks are cancelled;
        a task whose workers kept dying raises :class:`WorkersLost`.
        """
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        job_list = list(jobs)
        if not job_list:
            return
        futures = self._client.map(fn, job_list, pure=False, retries=0)
        index = {fut.key: i for i, fut in enumerate(futures)}
        try:
            for fut in as_completed(futures, loop=self._client.loop):
                try:
                    result = fut.result()
                except KilledWorker as exc:
                    raise WorkersLost(f"Dask workers died while running job {index[fut.key]}: {exc}") from exc
                yield index[fut.key], result
        finally:
            unfinished = [f for f in futures if not f.done()]
            if unfinished:
                with contextlib.suppress(Exception):
                    self._client.cancel(unfinished)
            del futures

    def close(self) -> None:
        """Disconnect; a local cluster is shut down (its workers and their backends with it)."""
        with contextlib.suppress(Exception):
            self._client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()
            self._cluster = None

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
