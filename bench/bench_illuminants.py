"""Benchmark: illuminant catalogue load time and per-scene draw time, on one core.

Usage::

    .venv/bin/python bench/bench_illuminants.py [--scenes 2000] [--repeat 5]

Reports median / min / max of: ``load_catalogue()`` (built-in model; first call in
the process includes importing colour-science and building the Planckian table),
``load_catalogue(files)`` with the three shared files (if present; includes
reading, de-duplicating, k-means with n_init 10, and the per-member CCT/Duv), and
``scene_illuminants`` per scene for both kinds.  Target: well under 1 ms a scene.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def _stats(label: str, xs: list[float], unit: str = "ms", scale: float = 1e3) -> None:
    v = [x * scale for x in xs]
    print(f"{label:<44} median {statistics.median(v):8.3f} {unit}  min {min(v):8.3f}  max {max(v):8.3f}  (n={len(v)})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(f"machine: {platform.node()} {platform.machine()} {platform.processor() or ''} {os.cpu_count()} cpus, "
          f"python {platform.python_version()}, load average {os.getloadavg()[0]:.2f}")

    t0 = time.perf_counter()
    from ccnord_usd.illuminants import load_catalogue
    from ccnord_usd.illuminants.model import shared_sources

    cold = time.perf_counter()
    builtin = load_catalogue()
    t1 = time.perf_counter()
    print(f"first load_catalogue() in process: {t1 - cold:.3f} s (import of the package {cold - t0:.3f} s)")
    _stats("load_catalogue() (built-in, warm)", [_time(load_catalogue) for _ in range(args.repeat)], "s", 1.0)
    cats = [builtin]
    sources = shared_sources()
    if sources is not None:
        first = time.perf_counter()
        files = load_catalogue(sources)
        print(f"first load_catalogue(files) in process: {time.perf_counter() - first:.3f} s (includes importing scikit-learn)")
        _stats("load_catalogue(3 shared files) (warm)", [_time(lambda: load_catalogue(sources)) for _ in range(args.repeat)], "s", 1.0)
        cats.append(files)
    else:
        print("shared illuminant files not found: file-based load not measured")
    for cat in cats:
        cat.scene_illuminants(0, 0)
        per = []
        for i in range(args.scenes):
            t = time.perf_counter()
            cat.scene_illuminants(2024, i)
            per.append(time.perf_counter() - t)
        _stats(f"scene_illuminants ({cat.kind})", per)


def _time(f) -> float:
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


if __name__ == "__main__":
    main()
