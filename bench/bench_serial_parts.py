"""Issue 9: the serial parts of a 2-worker render, before and after, side by side in one process.

Four engines render the same generated dataset (relight, canonical stored), interleaved,
``--repeat`` times, each on its own warm executor (every worker has rendered once):

- ``pool-parent-plan``: the process pool, every scene planned in this process first (before d421775);
- ``pool``: the process pool, the scenes planned in chunks by the workers (now);
- ``dask-old``: Dask ``local`` with the worker settings before d421775 (Dask's
  ``MALLOC_TRIM_THRESHOLD_=65536`` in the workers, its profiler and 20/100/500 ms monitors on);
- ``dask``: Dask ``local`` now.

Reported per scene (median, min, max): wall seconds, CPU seconds of this process (planning, the
manifest; for Dask also the scheduler and nannies that run in it) and of the executor's own
worker processes (``bench/_cpu.py``); the outputs of every run are checked byte-identical.
On a loaded machine compare the CPU columns; wall seconds need free cores.

    .venv/bin/python bench/bench_serial_parts.py --scenes 8 --resolution 1400x965 --repeat 3
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cpu import CpuSnapshot  # noqa: E402
from _machine import machine_info  # noqa: E402

#: The local-cluster settings before d421775 (for the ``dask-old`` engine).
OLD_PRE_SPAWN_ENVIRON = {"MALLOC_TRIM_THRESHOLD_": 65536}


def _tree(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(p.relative_to(root).as_posix().encode() + b"\0" + hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()


def _stats(xs: list[float]) -> dict[str, float]:
    return {"median": round(statistics.median(xs), 4), "min": round(min(xs), 4), "max": round(max(xs), 4)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--resolution", default="1400x965")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=9)
    ap.add_argument("--generator-version", default=None)
    ap.add_argument("--engines", default="pool-parent-plan,pool,dask-old,dask")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.resolution.lower().split("x"))

    import ccnord_usd.render.dask_executor as dask_executor
    import ccnord_usd.render.pipeline as pipeline
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.render.executor import make_executor
    from ccnord_usd.spec import spec_from_recipe

    engines = args.engines.split(",")
    extra = {"generator_version": args.generator_version} if args.generator_version else {}
    work = Path(tempfile.mkdtemp(prefix="bench-serial-"))
    data = work / "ds"
    generate_dataset(data, spec_from_recipe(args.seed, args.scenes, resolution=(w, h), **extra), quiet=True)
    new_plan = pipeline.plan_scenes

    def parent_plan(*a, **k):  # the planning before d421775: all in this process (no executor)
        k.pop("executor", None)
        return new_plan(*a[:8], **k)

    executors = {}
    for engine in engines:
        if engine == "dask-old":
            saved = dask_executor.WORKER_PRE_SPAWN_ENVIRON, dask_executor.LOCAL_CLUSTER_CONFIG
            environ = dict(os.environ)
            dask_executor.WORKER_PRE_SPAWN_ENVIRON, dask_executor.LOCAL_CLUSTER_CONFIG = dict(OLD_PRE_SPAWN_ENVIRON), {}
            try:
                executors[engine] = make_executor(2, "local")
            finally:
                dask_executor.WORKER_PRE_SPAWN_ENVIRON, dask_executor.LOCAL_CLUSTER_CONFIG = saved
                # Dask's nanny leaves its pre-spawn variables in this process's environment: a pool
                # spawned later would inherit MALLOC_TRIM_THRESHOLD_ (docs/rendering.md, scale)
                os.environ.clear()
                os.environ.update(environ)
        else:
            executors[engine] = make_executor(2, "local" if engine.startswith("dask") else None)
    results: dict[str, list[dict[str, float]]] = {e: [] for e in engines}
    reference, identical, loads = None, True, []
    try:
        for rep in range(args.repeat + 1):  # round 0 warms every executor up (not reported)
            for engine in engines:
                ex = executors[engine]
                pipeline.plan_scenes = parent_plan if engine == "pool-parent-plan" else new_plan
                shutil.rmtree(data / "renders", ignore_errors=True)
                pids = list(ex.worker_pids().values())
                before = CpuSnapshot.now(pids)
                pipeline.render_dataset(data, quiet=True, executor=ex)
                cpu = CpuSnapshot.now(list(ex.worker_pids().values())).since(before)
                pipeline.plan_scenes = new_plan
                out = _tree(data / "renders")
                reference = reference or out
                identical &= out == reference
                if rep:
                    results[engine].append({k: v / args.scenes for k, v in cpu.items()})
                    loads.append(machine_info()["load_average_1_5_15"][0])
    finally:
        pipeline.plan_scenes = new_plan
        for ex in executors.values():
            ex.close()
        shutil.rmtree(work, ignore_errors=True)
    report = {
        "machine": machine_info(),
        "load_average_1min_during_runs": {"min": min(loads), "max": max(loads)} if loads else None,
        "scenes": args.scenes, "resolution": f"{w}x{h}", "repeat": args.repeat,
        "per_scene": {e: {k: _stats([r[k] for r in v]) for k in ("wall_s", "parent_cpu_s", "parent_main_thread_cpu_s", "workers_cpu_s")}
                      for e, v in results.items()},
        "outputs_identical": identical,
    }
    print(json.dumps(report, indent=1))
    return 0 if identical else 1


if __name__ == "__main__":
    raise SystemExit(main())
