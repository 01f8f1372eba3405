"""Benchmark: seconds per scene stage, and for 1,000 scenes, on one core.

Usage::

    .venv/bin/python bench/bench_generate.py [--scenes 1000] [--repeat 3] [--generator-version V]

Reports, for the stage-building step alone (description -> stage file, assets already
in the pool), per-stage median/min/max over all scenes, and the whole generation
wall time of ``--scenes`` scenes including shared assets and the manifest.
Target (issue 2): 20 ms or less per stage on one core.

Whole-command mode (issue 9)::

    .venv/bin/python bench/bench_generate.py --whole --scenes 20 --workers 1 2 [--repeat 3] [--tree DIR]

runs the real ``ccnord generate`` (imports, catalogue, texture pool, scenes, hashes, manifest) at
the recipe's 1400x965 in a fresh process per run and reports wall and CPU seconds (the command
and its worker processes) per run and per scene, for each ``--workers`` count, and the speed-up
of each count against the first.  ``--tree`` runs the package found in another checkout (to
time older code on the same machine minutes apart).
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
    ap.add_argument("--whole", action="store_true", help="time the whole `ccnord generate` command (see above)")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="--whole: worker counts to time")
    ap.add_argument("--seed", type=int, default=2024, help="--whole: dataset seed")
    ap.add_argument("--tree", default=None, help="--whole: checkout whose ccnord_usd package runs (default: this one)")
    args = ap.parse_args()
    if args.whole:
        whole_command(args)
        return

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


def whole_command(args: argparse.Namespace) -> None:
    """Time ``ccnord generate`` end to end, in a fresh process per run: wall and CPU seconds (children included)."""
    import resource
    import subprocess
    import sys

    tree = Path(args.tree or Path(__file__).resolve().parent.parent).resolve()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    print(f"ccnord generate --scenes {args.scenes} --seed {args.seed} (recipe resolution 1400x965)"
          f"{' --generator-version ' + args.generator_version if args.generator_version else ''}; package from {tree}")
    medians = {}
    for workers in args.workers:
        walls, cpus = [], []
        for _ in range(args.repeat):
            with tempfile.TemporaryDirectory() as tmp:
                cmd = [sys.executable, "-m", "ccnord_usd", "generate", str(Path(tmp) / "d"), "--scenes", str(args.scenes),
                       "--seed", str(args.seed), "--workers", str(workers), "-q"]
                if args.generator_version:
                    cmd += ["--generator-version", args.generator_version]
                before = resource.getrusage(resource.RUSAGE_CHILDREN)
                t0 = time.perf_counter()
                subprocess.run(cmd, check=True, cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)})
                walls.append(time.perf_counter() - t0)
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpus.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
        medians[workers] = statistics.median(walls)
        print(f"  --workers {workers}: wall median {statistics.median(walls):.2f} s (min {min(walls):.2f}, max {max(walls):.2f}) "
              f"= {statistics.median(walls) / args.scenes:.3f} s per scene; CPU median {statistics.median(cpus):.2f} s "
              f"(min {min(cpus):.2f}, max {max(cpus):.2f}); load average {tuple(round(x, 2) for x in os.getloadavg())}")
    first = args.workers[0]
    for workers in args.workers[1:]:
        print(f"  speed-up {first} -> {workers} workers (wall medians): {medians[first] / medians[workers]:.2f}x")
    split_cpu(args, tree)


def split_cpu(args: argparse.Namespace, tree: Path) -> None:
    """CPU seconds of the parent and of the workers of one generation per worker count, in a fresh process each.

    On a loaded machine the wall clock of a parallel run says little; the parent's CPU (its
    serial part: imports, catalogue, manifest) plus the workers' CPU divided by their number is
    the wall time the run would take on that many free cores with the work evenly spread.
    """
    import subprocess
    import sys

    code = (
        "import os, resource, sys, tempfile, time\n"
        "from pathlib import Path\n"
        "c0 = time.process_time()\n"
        "from ccnord_usd.dataset import generate_dataset\n"
        "from ccnord_usd.spec import spec_from_recipe\n"
        "kw = {'generator_version': sys.argv[3]} if sys.argv[3] else {}\n"
        "spec = spec_from_recipe(int(sys.argv[1]), int(sys.argv[2]), **kw)\n"
        "with tempfile.TemporaryDirectory() as tmp:\n"
        "    generate_dataset(Path(tmp) / 'd', spec, quiet=True, workers=int(sys.argv[4]))\n"
        "own = time.process_time() - c0\n"
        "ch = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
        "print(own, ch.ru_utime + ch.ru_stime)\n"
    )
    for workers in args.workers:
        r = subprocess.run([sys.executable, "-c", code, str(args.seed), str(args.scenes), args.generator_version or "", str(workers)],
                           check=True, cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)}, capture_output=True, text=True)
        own, children = (float(x) for x in r.stdout.split())
        ideal = own + children / workers if workers > 1 else own
        print(f"  --workers {workers}: CPU parent {own:.2f} s, workers {children:.2f} s; on {workers} free core(s): "
              f"about {ideal:.2f} s = {ideal / args.scenes:.3f} s per scene; load average {tuple(round(x, 2) for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
