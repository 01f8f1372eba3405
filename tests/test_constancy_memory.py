"""keep_freed_memory: a process reuses freed large arrays instead of faulting fresh pages in (real glibc).

Each check runs in a fresh interpreter (the setting is process-wide and cannot be undone).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ccnord_usd.constancy import _memory

REPO = Path(__file__).resolve().parent.parent

#: Allocates and frees six 16 MB arrays (the size of a 1400x965 float32 image), twice after a
#: first round, and prints the minor page faults of the last two rounds.
_CHILD = """
import resource, sys
import numpy as np
from ccnord_usd.constancy._memory import keep_freed_memory
if sys.argv[1] == "keep":
    assert keep_freed_memory() and keep_freed_memory()  # idempotent
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
def work():
    arrays = [np.ones(2_000_000) for _ in range(6)]
    assert float(sum(a.sum() for a in arrays)) == 12_000_000.0
    del arrays
work()
f0 = faults()
work()
work()
print(faults() - f0)
"""


def _faults(mode: str) -> int:
    out = subprocess.run([sys.executable, "-c", _CHILD, mode], cwd=REPO, check=True, capture_output=True, text=True)
    return int(out.stdout.strip())


@pytest.mark.skipif(_memory._mallopt() is None, reason="needs glibc's mallopt")
def test_freed_arrays_are_reused_without_page_faults():
    default, keep = _faults("default"), _faults("keep")
    assert default >= 20  # glibc's own rule gives the freed 96 MB back and faults it in again
    assert keep * 10 < default


def test_without_glibc_nothing_is_set(monkeypatch):
    monkeypatch.setattr(_memory, "_LIBC", None)
    assert _memory.keep_freed_memory() is False
