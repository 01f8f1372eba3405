"""CPU seconds of this process and of its live descendants (worker processes), for benchmarks.

``getrusage(RUSAGE_CHILDREN)`` counts a worker only once it has exited and been waited for, so
it cannot split the CPU of a warm, long-lived pool or Dask cluster between runs.  This reads
``/proc/<pid>/stat`` (Linux) of every live descendant instead: user + system seconds of all its
threads (GL, ray-tracing and noise threads included).  Elsewhere the descendants count 0.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable
from dataclasses import dataclass

_TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def _stat(pid: int) -> tuple[int, float] | None:
    """``(parent pid, user + system seconds)`` of ``pid`` from ``/proc``, None when it is gone."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            text = fh.read()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()  # after "pid (comm) "; comm may hold spaces
    return int(fields[1]), (int(fields[11]) + int(fields[12])) / _TICK


def descendants_cpu_seconds(root: int | None = None, only: Iterable[int] | None = None) -> dict[int, float]:
    """``{pid: CPU seconds}`` of every live descendant of ``root`` (default: this process).

    ``only``: just these processes (an executor's workers) and their descendants.
    """
    root = os.getpid() if root is None else root
    try:
        pids = [int(p) for p in os.listdir("/proc") if p.isdigit()]
    except OSError:
        return {}
    info = {pid: st for pid in pids if (st := _stat(pid)) is not None}
    children: dict[int, list[int]] = {}
    for pid, (ppid, _) in info.items():
        children.setdefault(ppid, []).append(pid)
    out: dict[int, float] = {}
    todo = list(children.get(root, [])) if only is None else [p for p in only if p in info]
    while todo:
        pid = todo.pop()
        out[pid] = info[pid][1]
        todo.extend(children.get(pid, []))
    return out


@dataclass(frozen=True)
class CpuSnapshot:
    """CPU seconds at one moment: this process (all its threads) and each live descendant."""

    wall: float
    parent: float
    workers: dict[int, float]
    main_thread: float = 0.0

    @classmethod
    def now(cls, workers: Iterable[int] | None = None) -> CpuSnapshot:
        """This moment; ``workers``: count only these processes (and their descendants)."""
        return cls(time.perf_counter(), time.process_time(), descendants_cpu_seconds(only=workers), time.thread_time())

    def since(self, earlier: CpuSnapshot) -> dict[str, float]:
        """Wall, parent CPU and worker CPU seconds between ``earlier`` and this snapshot.

        ``parent_cpu_s`` is every thread of this process (the pool's feeder threads; a Dask
        ``local`` cluster's scheduler and nannies, also while idle); ``parent_main_thread_cpu_s``
        the calling thread alone (planning, hashes, the manifest), when both snapshots were
        taken in the same thread.

        A worker that started after ``earlier`` counts from 0; one that exited in between is
        missing from both (its CPU is lost: use long-lived workers, or getrusage after close).
        """
        workers = sum(v - earlier.workers.get(pid, 0.0) for pid, v in self.workers.items())
        return {"wall_s": self.wall - earlier.wall, "parent_cpu_s": self.parent - earlier.parent,
                "workers_cpu_s": workers, "parent_main_thread_cpu_s": self.main_thread - earlier.main_thread}
