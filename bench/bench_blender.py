#!/usr/bin/env python
"""Cycles error against run time: samples per pixel vs a high-sample reference, and relight vs full render.

For one generated scene (``ccnord generate``, default 1400x965):

1. **Samples sweep.**  The canonical image is rendered with ``N`` samples (seed 0) for
   each ``N`` of ``--samples`` and once with ``--reference-samples`` (seed 1, so its
   noise is independent of the others).  Reported per ``N``: seconds per image
   (median/min/max over ``--repeats``), relative RMSE against the reference over lit
   pixels (``sqrt(mean((img - ref)^2)) / mean(ref)``), mean absolute relative error
   per lit pixel, and the same with the reference's own noise estimated and removed
   (``err^2(N) - err^2_ref`` with ``err_ref`` from the measured error of the largest
   ``N`` scaled by ``sqrt(N / M)``, i.e. assuming 1/sqrt(samples) noise: an upper
   bound where Cycles' quasi-random sampling converges faster).
2. **Relight vs full render.**  At ``--relight-samples``: each of ``--variants`` is
   rendered with its variant selected (full render), and made from the canonical
   render by per-channel scaling (``ccnord_usd.render.relight``, what
   ``--strategy relight`` does).  Reported: seconds per image for both, the largest
   relative difference between them, and each one's error against the reference
   scaled by the variant's colour.

Default run (about 10 minutes on an idle 2-core machine): samples 4, 16, 64,
reference 256, relight at 4 samples with two variants.  ``--full`` runs the
issue's sweep: samples 4 to 1024 in powers of two, reference 4096, all variants
(hours on 2 cores).

    .venv/bin/python bench/bench_blender.py [--full] [--resolution 1400x965] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def generate_dataset(folder: Path, scenes: int, seed: int, resolution: str) -> list[Path]:
    """Generate ``scenes`` scenes with the project's generator; returns the stage paths."""
    cmd = [sys.executable, "-m", "ccnord_usd", "generate", str(folder), "--scenes", str(scenes), "--seed", str(seed),
           "--resolution", resolution, "-q"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return sorted((folder / "stages").glob("scene_*.usda"))


def lit_mask(ref: np.ndarray, fraction: float = 0.01) -> np.ndarray:
    """Pixels whose reference luminance exceeds ``fraction`` of the 99th percentile."""
    lum = ref.mean(axis=-1)
    top = float(np.percentile(lum, 99.0))
    return lum > fraction * max(top, 1e-12)


def errors(img: np.ndarray, ref: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    """Relative RMSE and mean absolute relative error of ``img`` against ``ref`` on ``mask``."""
    a = img[mask].astype(np.float64)
    b = ref[mask].astype(np.float64)
    rmse = float(np.sqrt(np.mean((a - b) ** 2)))
    return {
        "rel_rmse": rmse / max(float(b.mean()), 1e-12),
        "mean_abs_rel": float(np.mean(np.abs(a - b) / np.maximum(b, 1e-6))),
    }


def timed_render(backend, stage, variant, options, repeats: int):
    """Render ``repeats`` times; returns the image (all repeats are bit-identical) and the times."""
    times, img = [], None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        out = backend.render(stage, variant, options)
        times.append(time.perf_counter() - t0)
        if img is not None and out.tobytes() != img.tobytes():
            raise RuntimeError(f"{stage} {variant}: repeated renders differ")
        img = out
    return img, times


def stats(times: list[float]) -> dict[str, float]:
    return {"median_s": float(np.median(times)), "min_s": float(min(times)), "max_s": float(max(times)), "n": len(times)}


def variant_colours(stage: Path) -> dict[str, tuple[float, float, float]]:
    """The light colour of every ``illuminant`` variant of ``stage``."""
    from ccnord_usd.render.relight import read_light_color
    from render_backends.base import open_stage_with_variant

    base = open_stage_with_variant(stage, None)
    names = base.GetDefaultPrim().GetVariantSets().GetVariantSet("illuminant").GetVariantNames()
    return {n: read_light_color(open_stage_with_variant(stage, n), str(stage)) for n in names}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--full", action="store_true", help="samples 4..1024, reference 4096, all variants")
    ap.add_argument("--resolution", default="1400x965")
    ap.add_argument("--samples", default="4,16,64", help="comma-separated sample counts")
    ap.add_argument("--reference-samples", type=int, default=256)
    ap.add_argument("--relight-samples", type=int, default=4)
    ap.add_argument("--variants", type=int, default=2, help="variants besides canonical for relight vs render")
    ap.add_argument("--bounces", type=int, default=0)
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--seed", type=int, default=1, help="dataset seed of the generated scene")
    ap.add_argument("--stage", type=Path, help="render this stage instead of a generated one")
    ap.add_argument("--json", type=Path, help="write the results here")
    args = ap.parse_args(argv)
    if args.full:
        args.samples = ",".join(str(2**k) for k in range(2, 11))
        args.reference_samples = 4096
        args.variants = 25
    samples = [int(s) for s in args.samples.split(",")]

    from render_backends.base import RenderOptions, get_backend
    from ccnord_usd.render.relight import relight

    tmp = tempfile.TemporaryDirectory(prefix="bench-blender-")
    stage = args.stage or generate_dataset(Path(tmp.name) / "ds", 1, args.seed, args.resolution)[0]
    width, height = (int(v) for v in args.resolution.lower().split("x"))
    backend = get_backend("blender")()
    results: dict = {
        "machine": f"{platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "load_average_start": list(os.getloadavg()),
        "git_commit": subprocess.run(["git", "-C", str(Path(__file__).resolve().parent), "rev-parse", "--short", "HEAD"],
                                     capture_output=True, text=True).stdout.strip(),
        "stage": str(stage), "resolution": [width, height], "bounces": args.bounces, "threads": args.threads,
        "versions": backend.versions(), "sweep": [], "relight": [],
    }

    def opts(n: int, seed: int = 0) -> RenderOptions:
        return RenderOptions(samples=n, bounces=args.bounces, threads=args.threads, resolution=(width, height),
                             timeout_s=36000.0, extra={"seed": str(seed)})

    print(f"# {results['machine']}; {stage.name} at {width}x{height}, bounces {args.bounces}, {args.threads} threads", flush=True)
    t0 = time.perf_counter()
    ref, ref_times = timed_render(backend, stage, "canonical", opts(args.reference_samples, seed=1), 1)
    mask = lit_mask(ref)
    print(f"reference: {args.reference_samples} samples in {ref_times[0]:.1f} s; lit pixels {mask.mean():.1%}", flush=True)
    results["reference"] = {"samples": args.reference_samples, **stats(ref_times), "lit_fraction": float(mask.mean())}
    images = {}
    print(f"{'samples':>8} {'s/image':>9} {'min':>7} {'max':>7} {'relRMSE':>9} {'meanAbsRel':>10}", flush=True)
    for n in samples:
        img, times = timed_render(backend, stage, "canonical", opts(n), args.repeats)
        images[n] = img
        row = {"samples": n, **stats(times), **errors(img, ref, mask)}
        results["sweep"].append(row)
        print(f"{n:>8} {row['median_s']:>9.2f} {row['min_s']:>7.2f} {row['max_s']:>7.2f} {row['rel_rmse']:>9.4f}"
              f" {row['mean_abs_rel']:>10.4f}", flush=True)
    # Reference noise estimate from the largest N (1/sqrt(samples) law, an upper bound).
    n_max = max(samples)
    ref_err = next(r["rel_rmse"] for r in results["sweep"] if r["samples"] == n_max) * np.sqrt(n_max / args.reference_samples)
    results["reference"]["rel_rmse_estimate"] = float(ref_err)
    print(f"reference's own relRMSE (estimate, upper bound): {ref_err:.4f}; corrected relRMSE:", flush=True)
    for row in results["sweep"]:
        row["rel_rmse_corrected"] = float(np.sqrt(max(row["rel_rmse"] ** 2 - ref_err**2, 0.0)))
        print(f"{row['samples']:>8} {row['rel_rmse_corrected']:>12.4f}", flush=True)

    # Relight vs full render.
    colours = variant_colours(stage)
    names = [n for n in colours if n != "canonical"][: args.variants]
    n = args.relight_samples
    canonical, can_times = (images[n], None) if n in images else timed_render(backend, stage, "canonical", opts(n), 1)
    if can_times is None:
        can_times = [next(r["median_s"] for r in results["sweep"] if r["samples"] == n)]
    print(f"relight vs render at {n} samples ({len(names)} variants; canonical render {can_times[0]:.1f} s):", flush=True)
    print(f"{'variant':>24} {'render s':>9} {'relight s':>9} {'maxRelDiff':>10} {'errRender':>9} {'errRelight':>10}", flush=True)
    base_rgb = colours["canonical"]
    for name in names:
        full, times = timed_render(backend, stage, name, opts(n), 1)
        t1 = time.perf_counter()
        relit = relight(canonical, base_rgb, colours[name], str(stage))
        relight_s = time.perf_counter() - t1
        ref_v = relight(ref, base_rgb, colours[name], str(stage))
        denom = np.maximum(np.abs(full), 1e-6)
        row = {
            "variant": name, "render_s": times[0],
            # Per image: the canonical render shared by all variants (and itself) plus the scaling.
            "relight_s_per_image": can_times[0] / (len(colours) if args.full else len(names) + 1) + relight_s,
            "max_rel_diff": float(np.max(np.abs(relit - full)[mask] / denom[mask])),
            "err_render": errors(full, ref_v, mask)["rel_rmse"], "err_relight": errors(relit, ref_v, mask)["rel_rmse"],
        }
        results["relight"].append(row)
        print(f"{name:>24} {row['render_s']:>9.2f} {row['relight_s_per_image']:>9.3f} {row['max_rel_diff']:>10.2e}"
              f" {row['err_render']:>9.4f} {row['err_relight']:>10.4f}", flush=True)
    backend.close()
    results["total_s"] = time.perf_counter() - t0
    print(f"total {results['total_s']:.0f} s", flush=True)
    results["load_average_end"] = list(os.getloadavg())
    print(f"load average (1, 5, 15 min) at start {results['load_average_start']}, at end {results['load_average_end']}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, sort_keys=True))
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
