"""Relight versus render: error against run time, the cost of a derived variant, EXR writes.

For each scene (default: one generated scene, seed 0, at 1400x965) this measures

* ``render`` strategy: one backend render per variant (the reference images);
* ``relight`` strategy: one canonical render, then every variant derived as
  ``canonical * L / L_canonical``; error against the rendered variants (max abs; max rel over
  pixels whose reference is above ``--rel-floor``);
* the time of one derived variant excluding the file write (relight alone, and relight plus
  noise for a noisy variant; target 0.05 s at 1400x965);
* the EXR (ZIP, float32 RGB) write time of a clean and a noisy image;
* optionally (``--supersampling-sweep``) the canonical render for supersampling 1..4 against a
  higher-supersampled reference: error against seconds.

Run::

    .venv/bin/python bench/bench_relight.py                     # VTK, generated scene, 1400x965
    .venv/bin/python bench/bench_relight.py --dataset DIR --scenes 2 --json out.json
    .venv/bin/python bench/bench_relight.py --backend blender --samples 16 --resolution 350x241

Reports median, min and max over repeats, and the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def machine() -> dict[str, str]:
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": str(os.cpu_count()), "python": platform.python_version(), "platform": platform.platform()}


def stats(values: list[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "min": min(values), "max": max(values), "n": len(values)}


def fmt(s: dict[str, float], unit: str = "s") -> str:
    return f"median {s['median']:.4f} {unit} (min {s['min']:.4f}, max {s['max']:.4f}, n={s['n']})"


def errors(a: np.ndarray, ref: np.ndarray, rel_floor: float) -> tuple[float, float]:
    """Max absolute difference, and max relative difference over pixels with ref > rel_floor."""
    d = np.abs(a.astype(np.float64) - ref.astype(np.float64))
    mask = np.abs(ref) > rel_floor
    rel = float((d[mask] / np.abs(ref[mask])).max()) if mask.any() else 0.0
    return float(d.max()), rel


def pick_stages(args) -> list[Path]:
    if args.stage:
        return [Path(p) for p in args.stage]
    if args.dataset:
        from ccnord_usd.render.pipeline import discover_stages

        return [p for _, p in discover_stages(args.dataset)[: args.scenes]]
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.spec import spec_from_recipe

    tmp = Path(tempfile.mkdtemp(prefix="ccnord-bench-relight-"))
    args.cleanup = tmp
    generate_dataset(tmp / "ds", spec_from_recipe(args.seed, args.scenes), quiet=True)
    return sorted((tmp / "ds" / "stages").glob("scene_*.usda"))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--backend", default="vtk")
    p.add_argument("--dataset", help="use the first --scenes stages of this dataset")
    p.add_argument("--stage", action="append", help="a stage to use (repeatable)")
    p.add_argument("--scenes", type=int, default=1)
    p.add_argument("--seed", type=int, default=0, help="seed of the generated dataset (no --dataset/--stage)")
    p.add_argument("--resolution", default="1400x965")
    p.add_argument("--supersampling", type=int, default=2)
    p.add_argument("--samples", type=int, default=64)
    p.add_argument("--variants", default="canonical,cluster_00,cluster_09,offctc_00,offctc_03",
                   help="variants rendered for the error measurement (default: five; 'all' for 26); per-scene times are extrapolated to 26")
    p.add_argument("--repeats", type=int, default=3, help="repeats of the timed steps")
    p.add_argument("--rel-floor", type=float, default=1e-3, help="reference value below which relative error is not counted")
    p.add_argument("--supersampling-sweep", action="store_true", help="also time supersampling 1..4 against --sweep-reference")
    p.add_argument("--sweep-reference", type=int, default=6)
    p.add_argument("--json", help="write the results here")
    args = p.parse_args(argv)

    from ccnord_usd.exr import write_exr
    from ccnord_usd.render.jobs import open_stage_for_reading, parse_variant_selection, read_variant_specs, resolve_variants, stage_variant_names
    from ccnord_usd.render.pipeline import finish_image, load_backend_class
    from ccnord_usd.render.relight import relight
    from render_backends.base import RenderOptions

    w, h = (int(v) for v in args.resolution.lower().split("x"))
    options = RenderOptions(supersampling=args.supersampling, samples=args.samples, resolution=(w, h))
    stages = pick_stages(args)
    backend = load_backend_class(args.backend)()
    out: dict = {"machine": machine(), "backend": args.backend, "resolution": [w, h], "options": {"supersampling": args.supersampling, "samples": args.samples}, "scenes": []}
    try:
        out["versions"] = dict(backend.versions())
        # Warm-up (GL context, imports): not timed.
        backend.render(stages[0], "canonical", options)
        derive_times: list[float] = []
        derive_noisy_times: list[float] = []
        write_clean: list[float] = []
        write_noisy: list[float] = []
        for stage_path in stages:
            stage = open_stage_for_reading(stage_path)
            names = resolve_variants(parse_variant_selection(args.variants), stage_variant_names(stage, str(stage_path)), str(stage_path))
            specs = read_variant_specs(stage, names, str(stage_path))
            base = read_variant_specs(stage, ("canonical",), str(stage_path))[0]

            # render strategy: one render per variant (also the reference images).
            t_render: list[float] = []
            refs = {}
            for spec in specs:
                t0 = time.perf_counter()
                refs[spec.name] = backend.render(stage_path, spec.name, options)
                t_render.append(time.perf_counter() - t0)
            # relight strategy: one canonical render + derivations (no noise, no writes).
            t_canon: list[float] = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                canonical = backend.render(stage_path, "canonical", options)
                t_canon.append(time.perf_counter() - t0)
            worst_abs, worst_rel = 0.0, 0.0
            per_variant = {}
            for spec in specs:
                for _ in range(args.repeats):
                    t0 = time.perf_counter()
                    derived = relight(canonical, base.rgb, spec.rgb)
                    derive_times.append(time.perf_counter() - t0)
                ea, er = errors(derived, refs[spec.name], args.rel_floor)
                per_variant[spec.name] = {"max_abs": ea, "max_rel": er, "ref_max": float(refs[spec.name].max())}
                worst_abs, worst_rel = max(worst_abs, ea), max(worst_rel, er)
            noisy_specs = [s for s in specs if s.noisy] or [dataclasses_replace_noise(specs[-1])]
            for spec in noisy_specs[:3]:
                for _ in range(args.repeats):
                    t0 = time.perf_counter()
                    img = finish_image(relight(canonical, base.rgb, spec.rgb), spec)
                    derive_noisy_times.append(time.perf_counter() - t0)
            with tempfile.TemporaryDirectory() as tmp:
                clean = relight(canonical, base.rgb, specs[0].rgb)
                for _ in range(args.repeats):
                    t0 = time.perf_counter()
                    write_exr(Path(tmp) / "clean.exr", clean, {"ccnord:bench": "clean"})
                    write_clean.append(time.perf_counter() - t0)
                    t0 = time.perf_counter()
                    write_exr(Path(tmp) / "noisy.exr", img, {"ccnord:bench": "noisy"})
                    write_noisy.append(time.perf_counter() - t0)
            n = len(specs)
            n_all = len(stage_variant_names(stage, str(stage_path)))
            derive_med = statistics.median(derive_times[-n * args.repeats :])
            relight_total = statistics.median(t_canon) + n_all * derive_med
            render_total = n_all * statistics.median(t_render)
            scene = {
                "stage": str(stage_path),
                "variants_measured": n,
                "variants_in_stage": n_all,
                "render_strategy": {"seconds_per_scene_all_variants": render_total, "per_variant": stats(t_render), "max_abs": 0.0, "max_rel": 0.0},
                "relight_strategy": {"seconds_per_scene_all_variants": relight_total, "canonical_render": stats(t_canon), "max_abs": worst_abs, "max_rel": worst_rel},
                "per_variant_error": per_variant,
            }
            out["scenes"].append(scene)
            print(f"{stage_path.name}: {n} of {n_all} variants measured at {w}x{h} (scene times for all {n_all}, clean, no writes)")
            print(f"  render  strategy: {render_total:.3f} s per scene ({fmt(stats(t_render))} per variant); error 0 (reference)")
            print(f"  relight strategy: {relight_total:.3f} s per scene (canonical {fmt(stats(t_canon))}); max abs {worst_abs:.3g}, max rel {worst_rel:.3g} (ref > {args.rel_floor:g})")
        out["derive_clean"] = stats(derive_times)
        out["derive_noisy"] = stats(derive_noisy_times)
        out["exr_write_clean"] = stats(write_clean)
        out["exr_write_noisy"] = stats(write_noisy)
        print(f"derived variant, clean, excluding write: {fmt(out['derive_clean'])}  (target 0.05 s)")
        print(f"derived variant, noisy, excluding write: {fmt(out['derive_noisy'])}  (target 0.05 s)")
        print(f"EXR write (ZIP), clean image: {fmt(out['exr_write_clean'])}")
        print(f"EXR write (ZIP), noisy image: {fmt(out['exr_write_noisy'])}")

        if args.supersampling_sweep:
            stage_path = stages[0]
            ref_opts = RenderOptions(supersampling=args.sweep_reference, samples=args.samples, resolution=(w, h))
            ref = backend.render(stage_path, "canonical", ref_opts)
            sweep = []
            for s in (1, 2, 3, 4):
                o = RenderOptions(supersampling=s, samples=args.samples, resolution=(w, h))
                times = []
                for _ in range(args.repeats):
                    t0 = time.perf_counter()
                    img = backend.render(stage_path, "canonical", o)
                    times.append(time.perf_counter() - t0)
                d = np.abs(img.astype(np.float64) - ref)
                ea, er = errors(img, ref, args.rel_floor)
                sweep.append({"supersampling": s, "seconds": stats(times), "max_abs": ea, "mean_abs": float(d.mean()), "max_rel": er})
                print(f"supersampling {s} vs {args.sweep_reference}: {fmt(stats(times))}; max abs {ea:.3g}, mean abs {d.mean():.3g}")
            out["supersampling_sweep"] = {"reference": args.sweep_reference, "rows": sweep}
    finally:
        backend.close()
        if getattr(args, "cleanup", None):
            import shutil

            shutil.rmtree(args.cleanup, ignore_errors=True)
    print(f"machine: {out['machine']['cpu']}, {out['machine']['cores']} cores; backend {args.backend} {out.get('versions', {})}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    return 0


def dataclasses_replace_noise(spec):
    """A noisy copy of ``spec`` (variance 1e-4, seed 1) when the scene has no noisy variant."""
    import dataclasses

    return dataclasses.replace(spec, noise_variance=1e-4, noise_seed=1)


if __name__ == "__main__":
    raise SystemExit(main())
