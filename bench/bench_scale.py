"""The paper's scale (issue 9): generate + render + ground truth per scene, extrapolated to 10,000.

For each worker count in ``--workers`` (default ``1,2``), a fresh dataset of ``--scenes`` scenes at
``--resolution`` (default 1400x965) is generated and rendered (VTK, default options, strategy
relight, the default storage model: canonical images only; ``--materialize`` writes every
variant as before) through :func:`ccnord_usd.render.executor.make_executor` (``--scheduler``
passes a Dask scheduler when that executor supports one).  Reported: seconds per scene for
generate and render (and render's split: backend render, derive, EXR write), bytes on disk
per scene (the whole folder and ``renders/`` alone), the speed-up from 1 to 2 workers, and
the extrapolation to 10,000 scenes; the targets are <= 2 h for 10,000 scenes with 2 workers
and <= 14 MB per scene.

Usage::

    .venv/bin/python bench/bench_scale.py --scenes 10 [--workers 1,2] [--resolution 1400x965] [--json]

On a shared 2-core machine, run few scenes (e.g. 10-20) and extrapolate (the figure is linear
in the scene count: every scene is the same work); say so when quoting it.  Wall seconds mean
little when other processes share the cores, so the CPU seconds of this process and its
worker processes (``getrusage`` self + children, the workers' GL and ray-tracing threads
included) are reported too, per scene, with the extrapolation they give for 2 workers on 2
otherwise idle cores (CPU seconds / 2: the best case; the pool's overheads are in the CPU
seconds, idle waits are not).
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine_info  # noqa: E402


def folder_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def cpu_seconds() -> float:
    """User + system CPU seconds of this process and its waited-for children (worker processes)."""
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts (default 1,2)")
    ap.add_argument("--resolution", default="1400x965")
    ap.add_argument("--seed", type=int, default=9)
    ap.add_argument("--materialize", action="store_true", help="write every variant's file (the old storage)")
    ap.add_argument("--scheduler", default=None, help="Dask scheduler (local or tcp://HOST:PORT), if supported")
    ap.add_argument("--generator-version", default=None, help="generator version of the scenes (default: the newest)")
    ap.add_argument("--keep", default=None, metavar="DIR", help="keep the last dataset in DIR")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    w, h = (int(v) for v in args.resolution.lower().split("x"))

    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.render.executor import make_executor
    from ccnord_usd.render.pipeline import render_dataset
    from ccnord_usd.spec import spec_from_recipe

    runs = []
    for workers in (int(x) for x in args.workers.split(",")):
        with tempfile.TemporaryDirectory(prefix="bench-scale-") as tmp:
            d = Path(tmp) / "ds"
            extra = {"generator_version": args.generator_version} if args.generator_version else {}
            spec = spec_from_recipe(args.seed, args.scenes, resolution=(w, h), **extra)
            c0 = cpu_seconds()
            ex = make_executor(workers, args.scheduler) if args.scheduler else make_executor(workers)
            try:
                t0 = time.perf_counter()
                try:
                    generate_dataset(d, spec, quiet=True, executor=ex)
                except TypeError:  # a generator without executors
                    generate_dataset(d, spec, quiet=True)
                t_gen = time.perf_counter() - t0
                t0 = time.perf_counter()
                summary = render_dataset(d, workers=workers, quiet=True, executor=ex, materialize=args.materialize)
                t_render = time.perf_counter() - t0
            finally:
                ex.close()
            cpu = cpu_seconds() - c0  # the workers' CPU counts once they have exited (close)
            total = folder_bytes(d)
            renders = folder_bytes(d / "renders")
            per_scene = (t_gen + t_render) / args.scenes
            runs.append({
                "workers": workers,
                "generate_s_per_scene": round(t_gen / args.scenes, 4),
                "render_s_per_scene": round(t_render / args.scenes, 4),
                "render_split_s_per_scene_cpu": {k: round(v / args.scenes, 4) for k, v in summary.seconds.items() if k != "wall"},
                "total_s_per_scene": round(per_scene, 4),
                "cpu_s_per_scene": round(cpu / args.scenes, 4),
                "extrapolated_10000_scenes_h_from_cpu_on_2_cores": round(cpu / args.scenes * 10000 / 2 / 3600, 2),
                "images_written": summary.images_written,
                "images_derived": summary.images_derived,
                "bytes_per_scene": round(total / args.scenes),
                "render_bytes_per_scene": round(renders / args.scenes),
                "extrapolated_10000_scenes_h": round(per_scene * 10000 / 3600, 2),
                "extrapolated_10000_scenes_TB": round(total / args.scenes * 10000 / 1e12, 4),
            })
            if args.keep:
                shutil.rmtree(args.keep, ignore_errors=True)
                shutil.copytree(d, args.keep)
    import render_backends.vtk_backend.backend as vtk_backend

    report = {"machine": machine_info(), "scenes": args.scenes, "vtk_backend_file": vtk_backend.__file__,
              "generator_version": spec.generator_version, "resolution": [w, h], "materialize": args.materialize,
              "scheduler": args.scheduler, "runs": runs}
    by_w = {r["workers"]: r for r in runs}
    if 1 in by_w and 2 in by_w:
        report["speedup_1_to_2"] = round(by_w[1]["total_s_per_scene"] / by_w[2]["total_s_per_scene"], 3)
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
