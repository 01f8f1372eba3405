"""Reuse of freed large arrays in the benchmark's processes (glibc malloc).

The benchmark's per-image work allocates and frees arrays of 10-32 MB (float64 planes of a
1400x965 image, Gaussian derivatives, masks) for every image.  glibc's default rule returns
freed memory at the top of its heap to the system once more than its trim threshold (at most
64 MB with the dynamic rule) is free there, so the next image's arrays fault their pages in
again: on this project's 2-core machine (a VM) 16,000-25,000 page faults and 0.09-0.35 s of system
CPU per 1400x965 image (medians; up to 1.2 s) for the 11 traditional methods and their metrics,
against 8-28 faults and 0.004 s after :func:`keep_freed_memory`; user CPU unchanged
(``bench/bench_metric_cost.py --processes``; ``docs/benchmark.md``).

Only where memory comes from changes: no computed value does.  The process keeps its peak heap
(about 0.55 GB for a 1400x965 image: the peak it reaches anyway) until it exits.
"""

from __future__ import annotations

import ctypes

#: glibc ``mallopt`` parameter numbers (``malloc.h``).
M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3

#: Blocks from this size up are mapped separately (glibc's ceiling for its dynamic threshold on
#: 64-bit systems; the value its dynamic rule reaches once such a block was freed).
MMAP_THRESHOLD_BYTES = 32 << 20
#: Free memory at the top of the heap kept for reuse: far above the benchmark's peak.
KEEP_FREED_BYTES = 1 << 30

_LIBC: ctypes.CDLL | None | bool = False  # False: not looked up yet; None: no glibc mallopt


def _mallopt():
    """glibc's ``mallopt``, or None (not glibc: musl, macOS, Windows)."""
    global _LIBC
    if _LIBC is False:
        try:
            lib = ctypes.CDLL("libc.so.6")
            _LIBC = lib if hasattr(lib, "mallopt") and hasattr(lib, "gnu_get_libc_version") else None
        except OSError:
            _LIBC = None
    return None if _LIBC is None else _LIBC.mallopt  # type: ignore[union-attr]


def keep_freed_memory() -> bool:
    """Keep freed memory in this process for reuse (blocks below 32 MB; up to 1 GB free is kept).

    Sets glibc's mmap threshold to :data:`MMAP_THRESHOLD_BYTES` and its trim threshold to
    :data:`KEEP_FREED_BYTES`.  Idempotent; process-wide (it also switches off glibc's dynamic
    thresholds, whose ceiling the mmap threshold is).  Called by each benchmark scene job.

    Returns
    -------
    bool
        True when set; False without glibc (nothing changes there).
    """
    mallopt = _mallopt()
    if mallopt is None:
        return False
    ok = mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1
    return bool(mallopt(M_TRIM_THRESHOLD, KEEP_FREED_BYTES) == 1 and ok)

