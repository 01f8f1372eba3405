"""Benchmark: seconds per scene stage, and for 1,000 scenes, on one core.

Usage::

    .venv/bin/python bench/bench_generate.py [--scenes 1000] [--repeat 3] [--generator-version V]

Reports, for the stage-building step alone (description -> stage file, assets already
in the pool), per-stage median/min/max over all scenes, and the whole generation
wall time of ``--scenes`` scenes including shared assets and the manifest.
Target (issue 2): 20 ms or less per stage on one core.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--generator-version", default=None, help="scene model (default: the newest)")
    args = ap.parse_args()

    from ccnord_usd.dataset import catalogue_for, generate_dataset
    from ccnord_usd.scene.generate import generate_scene
    from ccnord_usd.scene.pool import AssetPool
    from ccnord_usd.spec import spec_from_recipe
    from ccnord_usd.usd.stage_writer import write_stage

    spec = spec_from_recipe(2024, args.scenes, **({"generator_version": args.generator_version} if args.generator_version else {}))
    catalogue = catalogue_for(spec)
    pool = AssetPool(spec)
    for i in range(spec.scenes):  # warm the pool: assets are shared, built once per dataset
        generate_scene(spec, pool, catalogue, i)

    per_stage, describe, write, describe_cpu = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(spec.scenes):
            t0, c0 = time.perf_counter(), time.process_time()
            scene = generate_scene(spec, pool, catalogue, i)
            t1, c1 = time.perf_counter(), time.process_time()
            describe_cpu.append(c1 - c0)
            write_stage(Path(tmp), scene)
            t2 = time.perf_counter()
            describe.append(t1 - t0)
            write.append(t2 - t1)
            per_stage.append(t2 - t0)

    totals = []
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            generate_dataset(Path(tmp) / "d", spec, quiet=True)
            totals.append(time.perf_counter() - t0)

    def fmt(xs):
        return f"median {statistics.median(xs) * 1e3:.2f} ms, min {min(xs) * 1e3:.2f} ms, max {max(xs) * 1e3:.2f} ms"

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    print(f"per stage (describe + write, warm pool), {spec.scenes} scenes: {fmt(per_stage)}")
    print(f"generator {spec.generator_version}; load average {os.getloadavg()}")
    print(f"  describe: {fmt(describe)}")
    print(f"  describe, process CPU time: {fmt(describe_cpu)}")
    print(f"  write:    {fmt(write)}")
    print(f"whole generation of {spec.scenes} scenes (cold pool, assets, hashes, manifest), {args.repeat} run(s): "
          f"median {statistics.median(totals):.2f} s, min {min(totals):.2f} s, max {max(totals):.2f} s "
          f"= {statistics.median(totals) / spec.scenes * 1e3:.2f} ms per scene")


if __name__ == "__main__":
    main()
