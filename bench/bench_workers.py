"""1 -> 2 workers: render (and optionally generate) with the process pool and with Dask ``local``.

Targets (issue 9): speed-up from 1 to 2 workers >= 1.8x for both engines; Dask ``local`` within
10 % of the process pool.

The dataset is generated once (``--scenes`` scenes at ``--resolution``); every timed run renders
all of it (``render`` defaults: relight, canonical stored, ground truth) after its ``renders/``
folder is deleted.  Each engine's executor is started once and warmed up (every worker renders
one scene, so its GL context exists), then the configurations are timed in turn, ``--repeat``
times, interleaved so that load from other processes spreads over all of them.  Reported:
median, min, max of the wall time per run (executor start-up reported separately), the
speed-up median(1 worker) / median(2 workers), and Dask over pool at 2 workers.  The outputs
of every run are checked byte-identical to the first one.  On a loaded machine wall times
mislead, so the CPU seconds of each run are reported too (per scene, median/min/max): this
process (planning, the manifest; for Dask also the scheduler and nannies, which run in it) and
the worker processes (``bench/_cpu.py``: every live descendant, all its threads).  2 workers on
2 free cores cannot beat ``max(parent, (parent + workers) / 2)`` CPU seconds per scene.

    .venv/bin/python bench/bench_workers.py --scenes 8 --resolution 350x241 --repeat 3 [--generate]
    .venv/bin/python bench/bench_workers.py --overhead-only --repeat 3   # ms per no-op task, each executor
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _cpu import CpuSnapshot  # noqa: E402
from _machine import machine_info  # noqa: E402

ENGINES = {"pool": None, "dask": "local"}


def _noop(job: int) -> int:
    return job


def task_overhead_ms(executors: dict, jobs: int = 200) -> dict[str, float]:
    """Wall ms per no-op job through each executor (scheduling + transport, no work)."""
    out = {}
    for (engine, n), ex in executors.items():
        t0 = time.perf_counter()
        assert sorted(i for i, _ in ex.map_unordered(_noop, range(jobs))) == list(range(jobs))
        out[f"{engine}-{n}"] = round((time.perf_counter() - t0) * 1000.0 / jobs, 3)
    return out


def _tree(root: Path) -> dict[str, str]:
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _stats(xs: list[float]) -> dict[str, float]:
    return {"median": round(statistics.median(xs), 3), "min": round(min(xs), 3), "max": round(max(xs), 3), "n": len(xs)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--resolution", default="350x241")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=9)
    ap.add_argument("--generate", action="store_true", help="also time generation (chunks of scenes) 1 -> 2 workers")
    ap.add_argument("--overhead-only", action="store_true", help="only the per-task overhead of each executor (no-op jobs)")
    ap.add_argument("--work", type=Path, default=None, help="work folder (default: a temporary one)")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.resolution.lower().split("x"))

    if args.overhead_only:
        from ccnord_usd.render.executor import make_executor

        exs = {(e, n): make_executor(n, ENGINES[e]) for e in ENGINES for n in (1, 2)}
        try:
            task_overhead_ms(exs, 20)  # warm-up: workers started
            runs = [task_overhead_ms(exs) for _ in range(args.repeat)]
        finally:
            for ex in exs.values():
                ex.close()
        report = {"machine": machine_info(), "task_overhead_ms": {k: _stats([r[k] for r in runs]) for k in runs[0]}}
        print(json.dumps(report, indent=1))
        return 0

    from ccnord_usd.dataset import catalogue_for, generate_dataset
    from ccnord_usd.render.executor import make_executor
    from ccnord_usd.render.pipeline import render_dataset
    from ccnord_usd.spec import spec_from_recipe

    work = args.work or Path(tempfile.mkdtemp(prefix="bench-workers-"))
    work.mkdir(parents=True, exist_ok=True)
    spec = spec_from_recipe(args.seed, args.scenes, resolution=(w, h))
    catalogue = catalogue_for(spec)
    data = work / "dataset"
    shutil.rmtree(data, ignore_errors=True)
    generate_dataset(data, spec, quiet=True, catalogue=catalogue)
    gen_reference = _tree(data) if args.generate else {}
    warm = work / "warm"
    shutil.rmtree(warm, ignore_errors=True)
    generate_dataset(warm, spec_from_recipe(args.seed + 1, 2, resolution=(w, h)), quiet=True)

    configs = [(engine, n) for engine in ENGINES for n in (1, 2)]
    executors, startup = {}, {}
    for engine, n in configs:
        t0 = time.perf_counter()
        ex = make_executor(n, ENGINES[engine])
        render_dataset(warm, quiet=True, executor=ex)  # each worker starts its backend
        shutil.rmtree(warm / "renders")
        startup[f"{engine}-{n}"] = round(time.perf_counter() - t0, 3)
        executors[(engine, n)] = ex

    render_s: dict[str, list[float]] = {f"{e}-{n}": [] for e, n in configs}
    render_cpu: dict[str, list[dict[str, float]]] = {f"{e}-{n}": [] for e, n in configs}
    gen_s: dict[str, list[float]] = {f"{e}-{n}": [] for e, n in configs}
    reference = None
    identical = True
    loads = []
    try:
        for _ in range(args.repeat):
            for engine, n in configs:
                key = f"{engine}-{n}"
                ex = executors[(engine, n)]
                shutil.rmtree(data / "renders", ignore_errors=True)
                pids = list(ex.worker_pids().values())  # this executor's workers only (the others idle)
                before = CpuSnapshot.now(pids)
                render_dataset(data, quiet=True, executor=ex)
                cpu = CpuSnapshot.now(pids).since(before)
                render_s[key].append(cpu["wall_s"])
                render_cpu[key].append(cpu)
                out = _tree(data / "renders")
                reference = reference or out
                identical &= out == reference
                if args.generate:
                    g = work / f"gen-{key}"
                    shutil.rmtree(g, ignore_errors=True)
                    t0 = time.perf_counter()
                    generate_dataset(g, spec, quiet=True, catalogue=catalogue, executor=ex if n > 1 or engine == "dask" else None)
                    gen_s[key].append(time.perf_counter() - t0)
                    identical &= _tree(g) == gen_reference
                loads.append(machine_info()["load_average_1_5_15"][0])
    finally:
        for ex in executors.values():
            ex.close()

    def speedups(times: dict[str, list[float]]) -> dict[str, float]:
        med = {k: statistics.median(v) for k, v in times.items() if v}
        out = {f"{e}_1_to_2": round(med[f"{e}-1"] / med[f"{e}-2"], 3) for e in ENGINES if f"{e}-2" in med}
        if "dask-2" in med:
            out["dask_over_pool_at_2"] = round(med["dask-2"] / med["pool-2"], 3)
        return out

    report = {
        "machine": machine_info(),
        "load_average_1min_during_runs": {"min": min(loads), "max": max(loads)},
        "scenes": args.scenes,
        "resolution": f"{w}x{h}",
        "repeat": args.repeat,
        "startup_and_warmup_s": startup,
        "render_wall_s": {k: _stats(v) for k, v in render_s.items()},
        "render_s_per_scene_median": {k: round(statistics.median(v) / args.scenes, 4) for k, v in render_s.items()},
        "render_speedup": speedups(render_s),
        "render_cpu_s_per_scene": {k: {part: _stats([c[part] / args.scenes for c in v]) for part in ("parent_cpu_s", "parent_main_thread_cpu_s", "workers_cpu_s")}
                                   for k, v in render_cpu.items()},
        "outputs_identical": identical,
    }
    if args.generate:
        report["generate_wall_s"] = {k: _stats(v) for k, v in gen_s.items()}
        report["generate_speedup"] = speedups(gen_s)
    print(json.dumps(report, indent=1))
    if args.work is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
