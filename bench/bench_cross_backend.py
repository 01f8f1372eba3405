#!/usr/bin/env python
"""VTK vs Blender/Cycles on generated scenes: direct-light agreement, and what interreflection adds.

For each of ``--scenes`` generated scenes (``ccnord generate``), canonical variant:

1. **Direct light only** (bounces 0): VTK (``--supersampling``) and Cycles
   (``--samples``, box filter of one pixel) render the stage.  Per image: the
   relative difference ``blender / vtk - 1`` on *compared* pixels: lit (VTK
   luminance above 1 % of its 99th percentile, and Blender's too) and away from
   shadow and silhouette edges.  Edges are found on a *shading-only* VTK image of
   the same stage with every material made a constant grey (an override layer
   blocks the texture connections), so texture contrast does not count as an
   edge: a pixel is dropped when the darkest pixel of its 5x5 neighbourhood there
   is below 70 % of the brightest.  Reported: mean (signed), mean absolute,
   median absolute and 95th percentile absolute relative difference, and the
   fraction of pixels compared.  Target: mean absolute relative difference <= 2 %.
2. **Interreflection** (bounces ``--bounces``): Cycles with bounces on vs off,
   same seed and samples.  Per image: the mean and median of ``on / off - 1`` over
   lit pixels, the ratio of the image means, and the angle (degrees) between the
   images' mean RGB (how far interreflection moves a grey-world estimate).

    .venv/bin/python bench/bench_cross_backend.py [--scenes 4] [--resolution 350x241] [--json out.json]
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_blender import generate_dataset  # noqa: E402


def write_grey_override(stage: Path, out: Path, grey: float = 0.5) -> Path:
    """A layer over ``stage`` whose UsdPreviewSurfaces all have a constant ``grey`` diffuse colour."""
    from pxr import Gf, Sdf, Usd

    composed = Usd.Stage.Open(str(stage))
    layer = Sdf.Layer.CreateNew(str(out))
    if layer is None:
        raise RuntimeError(f"{out}: cannot create layer")
    layer.subLayerPaths.append(str(stage.resolve()))
    root = composed.GetRootLayer()
    layer.defaultPrim = root.defaultPrim
    for key in ("upAxis", "metersPerUnit", "renderSettingsPrimPath"):
        if composed.HasMetadata(key):
            layer.pseudoRoot.SetInfo(key, composed.GetMetadata(key))
    for prim in composed.Traverse():
        if prim.GetTypeName() != "Shader" or prim.GetAttribute("info:id").Get() != "UsdPreviewSurface":
            continue
        spec = Sdf.CreatePrimInLayer(layer, prim.GetPath())
        spec.specifier = Sdf.SpecifierOver
        attr = Sdf.AttributeSpec(spec, "inputs:diffuseColor", Sdf.ValueTypeNames.Color3f)
        attr.default = Gf.Vec3f(grey, grey, grey)
        attr.connectionPathList.ClearEditsAndMakeExplicit()  # an explicit empty list blocks the texture
    layer.Save()
    return out


def edge_mask(shading: np.ndarray, window: int = 5, ratio: float = 0.7) -> np.ndarray:
    """True where the shading-only image changes by more than ``1 - ratio`` within ``window`` pixels."""
    from scipy.ndimage import maximum_filter, minimum_filter

    lum = shading.mean(axis=-1).astype(np.float64)
    hi = maximum_filter(lum, size=window, mode="nearest")
    lo = minimum_filter(lum, size=window, mode="nearest")
    return lo < ratio * hi


def lit(img: np.ndarray, fraction: float = 0.01) -> np.ndarray:
    lum = img.mean(axis=-1)
    return lum > fraction * max(float(np.percentile(lum, 99.0)), 1e-12)


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    c = float(np.dot(a, b) / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-300))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--resolution", default="350x241")
    ap.add_argument("--samples", type=int, default=128, help="Cycles samples")
    ap.add_argument("--supersampling", type=int, default=4, help="VTK samples per pixel axis")
    ap.add_argument("--bounces", type=int, default=4, help="bounces for the interreflection part")
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--dataset", type=Path, help="use this dataset's stages instead of generating")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--save", type=Path, help="folder to save the images (.npy) in")
    args = ap.parse_args(argv)

    from render_backends.base import RenderOptions, get_backend

    tmp = tempfile.TemporaryDirectory(prefix="bench-cross-")
    if args.dataset:
        stages = sorted((args.dataset / "stages").glob("scene_*.usda"))[: args.scenes]
    else:
        stages = generate_dataset(Path(tmp.name) / "ds", args.scenes, args.seed, args.resolution)
    width, height = (int(v) for v in args.resolution.lower().split("x"))
    vtk = get_backend("vtk")()
    blender = get_backend("blender")()
    results = {
        "machine": f"{platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "load_average_start": list(os.getloadavg()),
        "git_commit": subprocess.run(["git", "-C", str(Path(__file__).resolve().parent), "rev-parse", "--short", "HEAD"],
                                     capture_output=True, text=True).stdout.strip(),
        "resolution": [width, height], "samples": args.samples, "supersampling": args.supersampling,
        "bounces": args.bounces, "versions": {"vtk": vtk.versions(), "blender": blender.versions()}, "scenes": [],
    }
    vopt = RenderOptions(supersampling=args.supersampling, threads=args.threads, resolution=(width, height))
    bopt = RenderOptions(samples=args.samples, bounces=0, threads=args.threads, resolution=(width, height), timeout_s=7200)
    bopt_on = RenderOptions(samples=args.samples, bounces=args.bounces, threads=args.threads, resolution=(width, height), timeout_s=7200)
    print(f"# {results['machine']}; {len(stages)} scenes at {width}x{height}; Cycles {args.samples} samples, VTK ss {args.supersampling}")
    print(f"{'scene':>12} {'setup':>8} {'compared':>8} {'meanRel':>8} {'meanAbs':>8} {'medAbs':>8} {'p95Abs':>8}"
          f" | {'IR mean':>8} {'IR med':>8} {'IR img':>8} {'IR deg':>7} | {'vtk s':>6} {'cyc s':>6} {'cyc4 s':>6}", flush=True)
    for stage in stages:
        from pxr import Usd

        opened = Usd.Stage.Open(str(stage))
        setup = opened.GetDefaultPrim().GetAttribute("ccnord:setup").Get() or "?"
        grey = write_grey_override(stage, Path(tmp.name) / f"{stage.stem}_grey.usda")
        t0 = time.perf_counter()
        v = vtk.render(stage, "canonical", vopt)
        tv = time.perf_counter() - t0
        shading = vtk.render(grey, "canonical", vopt)
        t0 = time.perf_counter()
        b = blender.render(stage, "canonical", bopt)
        tb = time.perf_counter() - t0
        t0 = time.perf_counter()
        b_on = blender.render(stage, "canonical", bopt_on)
        tb_on = time.perf_counter() - t0
        if args.save:
            args.save.mkdir(parents=True, exist_ok=True)
            for tag, im in (("vtk", v), ("vtk_grey", shading), ("blender", b), ("blender_bounces", b_on)):
                np.save(args.save / f"{stage.stem}_{tag}.npy", im)
        keep = lit(v) & lit(b) & ~edge_mask(shading)
        rel = (b[keep].astype(np.float64) / np.maximum(v[keep].astype(np.float64), 1e-9) - 1.0).ravel()
        lit_b = lit(b)
        ir = (b_on[lit_b].astype(np.float64) / np.maximum(b[lit_b].astype(np.float64), 1e-9) - 1.0).ravel()
        row = {
            "stage": stage.name, "setup": setup, "compared_fraction": float(keep.mean()),
            "mean_rel": float(rel.mean()), "mean_abs_rel": float(np.abs(rel).mean()),
            "median_abs_rel": float(np.median(np.abs(rel))), "p95_abs_rel": float(np.percentile(np.abs(rel), 95)),
            "interreflection_mean_rel": float(ir.mean()), "interreflection_median_rel": float(np.median(ir)),
            "interreflection_image_ratio": float(b_on.mean() / max(float(b.mean()), 1e-12)),
            "interreflection_mean_rgb_angle_deg": angle_deg(b_on.reshape(-1, 3).mean(0), b.reshape(-1, 3).mean(0)),
            "vtk_s": tv, "blender_s": tb, "blender_bounces_s": tb_on,
        }
        results["scenes"].append(row)
        print(f"{stage.stem:>12} {setup:>8} {row['compared_fraction']:>8.1%} {row['mean_rel']:>8.2%} {row['mean_abs_rel']:>8.2%}"
              f" {row['median_abs_rel']:>8.2%} {row['p95_abs_rel']:>8.2%} | {row['interreflection_mean_rel']:>8.1%}"
              f" {row['interreflection_median_rel']:>8.1%} {row['interreflection_image_ratio']:>8.3f}"
              f" {row['interreflection_mean_rgb_angle_deg']:>7.2f} | {tv:>6.1f} {tb:>6.1f} {tb_on:>6.1f}", flush=True)
    vtk.close()
    blender.close()
    m = [r["mean_abs_rel"] for r in results["scenes"]]
    results["summary"] = {"mean_abs_rel_max": max(m), "mean_abs_rel_mean": float(np.mean(m)), "target": 0.02,
                          "all_within_target": bool(max(m) <= 0.02)}
    print(f"mean |rel| per image: max {max(m):.2%}, mean {np.mean(m):.2%} (target <= 2 %)")
    results["load_average_end"] = list(os.getloadavg())
    print(f"load average (1, 5, 15 min) at start {results['load_average_start']}, at end {results['load_average_end']}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, sort_keys=True))
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
