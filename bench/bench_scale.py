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

    .venv/bin/python bench/bench_scale.py --scenes 10 [--workers 1,2] [--resolution 1400x965] [--repeat 3] [--warm-up N] [--json]

On a shared 2-core machine, run few scenes (e.g. 10-20) and extrapolate (the figure is linear
in the scene count: every scene is the same work); say so when quoting it.  Wall seconds mean
little when other processes share the cores, so the CPU seconds of this process and its
worker processes (``getrusage`` self + children, the workers' GL and ray-tracing threads
included) are reported too, per scene, with the extrapolation they give for 2 workers on 2
otherwise idle cores (CPU seconds / 2: the best case; the pool's overheads are in the CPU
seconds, idle waits are not).

Start-up and steady state.  Each worker count's executor first generates and renders a small
warm-up dataset (``--warm-up`` scenes, default one per worker; another seed): worker processes
start, import their modules and open their GL context there, once per run of any size.  That
fixed cost is reported as ``startup_s``; the timed dataset then gives the steady per-scene cost,
and 10,000 scenes are extrapolated as ``startup + 10,000 x per scene``.  ``cold_total_s_per_scene``
adds the start-up back over ``--scenes`` scenes: the figure this script reported before it had a
warm-up (``--warm-up 0`` measures it directly).  The breakdown per scene, for generate and render
each: wall seconds, CPU seconds of this process (planning, hashes, manifest; the scheduler and
nannies of Dask ``local``) and of the executor's worker processes (``bench/_cpu.py``), and the
serial share ``parent CPU / wall`` (1 worker: all of it).  With ``--repeat`` the timed dataset
is generated and rendered again (a fresh folder each time); medians, minima and maxima are
reported and the extrapolations use the medians.  ``--marginal M`` also times an M-scene
dataset in every repeat: ``(T(N) - T(M)) / (N - M)`` is the cost of one more scene, without the
fixed costs a short run overweights (each worker's asset pool, the last task of each phase on one
core, the phase barriers), and ``start-up + fixed + 10,000 x marginal`` the extrapolation.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _cpu import CpuSnapshot  # noqa: E402
from _machine import machine_info  # noqa: E402


def folder_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def cpu_seconds() -> float:
    """User + system CPU seconds of this process and its waited-for children (worker processes)."""
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


def _stats(xs: list[float], digits: int = 4) -> dict[str, float]:
    return {"median": round(statistics.median(xs), digits), "min": round(min(xs), digits), "max": round(max(xs), digits)}


def _phase(ex, fn) -> dict[str, float]:
    """Wall, parent CPU and worker CPU seconds of ``fn()`` run with executor ``ex``."""
    pids = list(ex.worker_pids().values()) if hasattr(ex, "worker_pids") else None
    before = CpuSnapshot.now(pids)
    fn()
    pids_after = list(ex.worker_pids().values()) if hasattr(ex, "worker_pids") else None  # workers spawned meanwhile
    return CpuSnapshot.now(pids_after).since(before)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts (default 1,2)")
    ap.add_argument("--resolution", default="1400x965")
    ap.add_argument("--seed", type=int, default=9)
    ap.add_argument("--repeat", type=int, default=1, help="timed runs per worker count (default 1)")
    ap.add_argument("--warm-up", type=int, default=None,
                    help="scenes of the untimed warm-up dataset (default: one per worker; 0: none, start-up in the timed run)")
    ap.add_argument("--marginal", type=int, default=0, metavar="M",
                    help="also time M < --scenes scenes (another seed's first M) per repeat: the marginal cost per scene "
                         "(T(N) - T(M)) / (N - M), free of every fixed cost (pools, tails, barriers), and its extrapolation")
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

    extra = {"generator_version": args.generator_version} if args.generator_version else {}
    spec = spec_from_recipe(args.seed, args.scenes, resolution=(w, h), **extra)
    runs = []
    for workers in (int(x) for x in args.workers.split(",")):
        warm_scenes = workers if args.warm_up is None else args.warm_up
        c0 = cpu_seconds()
        t0 = time.perf_counter()
        ex = make_executor(workers, args.scheduler) if args.scheduler else make_executor(workers)
        timed: list[dict] = []
        small_runs: list[float] = []
        loads: list[float] = []
        try:
            if warm_scenes > 0:
                with tempfile.TemporaryDirectory(prefix="bench-scale-warm-") as tmp:
                    warm = Path(tmp) / "ds"
                    generate_dataset(warm, spec_from_recipe(args.seed + 1, warm_scenes, resolution=(w, h), **extra),
                                     quiet=True, executor=ex)
                    render_dataset(warm, workers=workers, quiet=True, executor=ex, materialize=args.materialize)
            startup = time.perf_counter() - t0
            for _ in range(args.repeat):
                if 0 < args.marginal < args.scenes:  # the small dataset: same spec but seed and scene count
                    with tempfile.TemporaryDirectory(prefix="bench-scale-small-") as tmp:
                        d = Path(tmp) / "ds"
                        small = spec_from_recipe(args.seed + 2, args.marginal, resolution=(w, h), **extra)
                        g = _phase(ex, lambda: generate_dataset(d, small, quiet=True, executor=ex))
                        r = _phase(ex, lambda: render_dataset(d, workers=workers, quiet=True, executor=ex,
                                                              materialize=args.materialize))
                        small_runs.append(g["wall_s"] + r["wall_s"])
                with tempfile.TemporaryDirectory(prefix="bench-scale-") as tmp:
                    d = Path(tmp) / "ds"
                    gen = _phase(ex, lambda: generate_dataset(d, spec, quiet=True, executor=ex))
                    box = {}
                    ren = _phase(ex, lambda: box.update(summary=render_dataset(d, workers=workers, quiet=True, executor=ex,
                                                                               materialize=args.materialize)))
                    loads.append(machine_info()["load_average_1_5_15"][0])
                    timed.append({"gen": gen, "render": ren, "summary": box["summary"],
                                  "bytes": folder_bytes(d), "render_bytes": folder_bytes(d / "renders")})
                    if args.keep:
                        shutil.rmtree(args.keep, ignore_errors=True)
                        shutil.copytree(d, args.keep)
        finally:
            ex.close()
        cpu_all = cpu_seconds() - c0  # start-up and every timed run; the workers' CPU counts once they have exited (close)
        n = args.scenes

        def per_scene(phase: str, part: str) -> dict[str, float]:
            return _stats([r[phase][part] / n for r in timed])

        total = [(r["gen"]["wall_s"] + r["render"]["wall_s"]) / n for r in timed]
        med = statistics.median(total)
        last = timed[-1]
        breakdown = {phase: {"wall_s": per_scene(phase, "wall_s"), "parent_cpu_s": per_scene(phase, "parent_cpu_s"),
                             "parent_main_thread_cpu_s": per_scene(phase, "parent_main_thread_cpu_s"),
                             "workers_cpu_s": per_scene(phase, "workers_cpu_s"),
                             "serial_share": _stats([r[phase]["parent_cpu_s"] / r[phase]["wall_s"] for r in timed], 3)}
                     for phase in ("gen", "render")}
        runs.append({
            "workers": workers,
            "repeat": args.repeat,
            "warm_up_scenes": warm_scenes,
            "startup_s": round(startup, 3),
            "generate_s_per_scene": breakdown["gen"]["wall_s"]["median"],
            "render_s_per_scene": breakdown["render"]["wall_s"]["median"],
            "total_s_per_scene": _stats(total),
            "cold_total_s_per_scene": round(med + startup / n, 4),
            "per_scene_breakdown": breakdown,
            "render_split_worker_wall_s_per_scene": {k: round(v / n, 4) for k, v in last["summary"].seconds.items() if k != "wall"},
            "cpu_s_per_scene_all_runs_and_startup": round(cpu_all / (n * args.repeat), 4),
            "extrapolated_10000_scenes_h_from_cpu_on_2_cores": round(cpu_all / (n * args.repeat) * 10000 / 2 / 3600, 2),
            "images_written": last["summary"].images_written,
            "images_derived": last["summary"].images_derived,
            "bytes_per_scene": round(last["bytes"] / n),
            "render_bytes_per_scene": round(last["render_bytes"] / n),
            "extrapolated_10000_scenes_h": round((startup + med * 10000) / 3600, 2),
            "extrapolated_10000_scenes_TB": round(last["bytes"] / n * 10000 / 1e12, 4),
            "load_average_1min_after_runs": loads,
        })
        if small_runs:  # pairs (small, full) of the same repeat, so that load drifts cancel
            marginal = [((r["gen"]["wall_s"] + r["render"]["wall_s"]) - t_small) / (n - args.marginal)
                        for r, t_small in zip(timed, small_runs)]
            m = statistics.median(marginal)
            fixed = statistics.median([(r["gen"]["wall_s"] + r["render"]["wall_s"]) - n * mk for r, mk in zip(timed, marginal)])
            runs[-1].update({
                "marginal_scenes": args.marginal,
                "marginal_s_per_scene": _stats(marginal),
                "fixed_s_per_run": round(fixed, 3),
                "extrapolated_10000_scenes_h_marginal": round((startup + fixed + m * 10000) / 3600, 2),
            })
    import render_backends.vtk_backend.backend as vtk_backend

    report = {"machine": machine_info(), "scenes": args.scenes, "vtk_backend_file": vtk_backend.__file__,
              "generator_version": spec.generator_version, "resolution": [w, h], "materialize": args.materialize,
              "scheduler": args.scheduler, "runs": runs}
    by_w = {r["workers"]: r for r in runs}
    if 1 in by_w and 2 in by_w:
        report["speedup_1_to_2"] = round(by_w[1]["total_s_per_scene"]["median"] / by_w[2]["total_s_per_scene"]["median"], 3)
        report["speedup_1_to_2_cold"] = round(by_w[1]["cold_total_s_per_scene"] / by_w[2]["cold_total_s_per_scene"], 3)
        if "marginal_s_per_scene" in by_w[1] and "marginal_s_per_scene" in by_w[2]:
            report["speedup_1_to_2_marginal"] = round(by_w[1]["marginal_s_per_scene"]["median"]
                                                      / by_w[2]["marginal_s_per_scene"]["median"], 3)
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
