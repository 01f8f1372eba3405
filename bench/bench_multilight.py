"""Issue 14 targets for multi-light scenes: exact mixing and the cost of the per-pixel ground truth.

1. Mixing (VTK): for generated 2- and 3-light scenes, every checked variant derived as
   ``sum_k render_k * L_k`` from the stored per-light renders (``ccnord render``) against a full VTK
   render of that variant with all lights coloured: the largest relative difference over the lit
   pixels (target <= 1e-6).
2. Mixing (Blender, ``--blender``): the hand-written two-light stage and one generated 2-light
   scene; RMS(derived - full) against the sampling noise RMS(full - full with another seed)
   (target: ratio <= about sqrt(2), i.e. within the noise).
3. Per-pixel ground truth cost at 1400x965 (``--gt-resolution``): per image the map
   ``sum_k w_k L_k`` from the scene's cached shares (what the reader does per record), and per
   scene the shares themselves (read once per scene); median, min, max over ``--repeats`` of wall
   and process CPU seconds (target <= 0.05 s per image; on a shared machine the CPU seconds are the
   fairer number).

Run: ``nice -n 5 .venv/bin/python bench/bench_multilight.py [--blender] [--json OUT]``.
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

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from ccnord_usd.cli import main as ccnord  # noqa: E402
from ccnord_usd.reader import open_dataset  # noqa: E402
from ccnord_usd.render.mixing import illuminant_map, light_shares, mix_lights, scene_light_paths, write_solo_layer  # noqa: E402
from render_backends.base import RenderOptions, open_stage_with_variant  # noqa: E402

VARIANTS = ("canonical", "cluster_00", "cluster_09", "cluster_17", "offctc_00", "offctc_03", "offctc_06")


def _colours(stage_path: Path, variant: str) -> list[tuple[float, ...]]:
    from pxr import UsdLux

    stage = open_stage_with_variant(stage_path, variant)
    return [tuple(float(c) for c in UsdLux.LightAPI(stage.GetPrimAtPath(p)).GetColorAttr().Get()) for p in scene_light_paths(stage)]


def _dataset(root: Path, lights: int, scenes: int, seed: int, res: str, generator: str) -> Path:
    d = root / f"l{lights}"
    argv = ["generate", str(d), "--scenes", str(scenes), "--seed", str(seed), "--resolution", res, "--lights", str(lights), "-q"]
    if generator:
        argv += ["--generator-version", generator]
    assert ccnord(argv) == 0
    assert ccnord(["render", str(d), "--workers", "1", "--json"]) == 0
    return d


def bench_vtk_mixing(root: Path, scenes: int, res: str, seed: int, generator: str) -> dict:
    from render_backends.vtk_backend.backend import VTKBackend

    out: dict = {}
    backend = VTKBackend()
    try:
        for lights in (2, 3):
            d = _dataset(root, lights, scenes, seed, res, generator)
            ds = open_dataset(d)
            worst, lit_share = 0.0, []
            for scene in ds.scenes():
                stage = d / "stages" / f"{scene}.usda"
                renders, _shares, _lit = ds.light_renders(scene, lights)
                for variant in VARIANTS:
                    full = backend.render(stage, variant, RenderOptions())
                    mixed = mix_lights(renders, _colours(stage, variant))
                    on = full > 0
                    lit_share.append(float(on.any(axis=2).mean()))
                    rel = np.abs(mixed[on].astype(np.float64) - full[on]) / full[on]
                    worst = max(worst, float(rel.max()) if rel.size else 0.0)
                    if not np.array_equal(mixed[~on], full[~on]):
                        worst = float("inf")
            out[f"{lights}_lights"] = {"scenes": scenes, "variants_per_scene": len(VARIANTS), "resolution": res,
                                       "max_relative_error_lit": worst, "lit_pixel_share_median": statistics.median(lit_share),
                                       "target_met": worst <= 1e-6}
    finally:
        backend.close()
    return out


def bench_blender_mixing(root: Path, res: tuple[int, int], samples: int) -> dict:
    from render_backends.base import get_backend

    cases = {"two_lights.usda": (REPO / "stages" / "examples" / "two_lights.usda", "mixed")}
    d = root / "blender2"
    assert ccnord(["generate", str(d), "--scenes", "1", "--seed", "3", "--resolution", f"{res[0]}x{res[1]}", "--lights", "2",
                   "--generator-version", "0.2.0", "-q"]) == 0
    cases["generated 2-light scene"] = (d / "stages" / "scene_00000.usda", "cluster_05")
    b = get_backend("blender")()
    out = {}
    try:
        for name, (stage, variant) in cases.items():
            opts = RenderOptions(resolution=res, samples=samples, threads=2)
            full = b.render(stage, variant, opts)
            again = b.render(stage, variant, RenderOptions(resolution=res, samples=samples, threads=2, extra={"seed": "7"}))
            paths = scene_light_paths(open_stage_with_variant(stage, variant))
            renders = [b.render(write_solo_layer(stage, paths, k, root / f"solo_{k}.usda"), variant, opts) for k in range(len(paths))]
            mixed = mix_lights(renders, _colours(stage, variant))
            noise = float(np.sqrt(np.mean((full.astype(np.float64) - again) ** 2)))
            diff = float(np.sqrt(np.mean((full.astype(np.float64) - mixed) ** 2)))
            out[name] = {"resolution": list(res), "samples": samples, "rms_derived_vs_full": diff, "rms_seed_noise": noise,
                         "ratio": diff / noise if noise > 0 else float("inf"),
                         "mean_ratio": float(mixed.mean() / full.mean())}
    finally:
        b.close()
    return out


def bench_gt_cost(root: Path, res: str, repeats: int, generator: str) -> dict:
    """The per-pixel ground truth at ``res`` from real per-light VTK renders of a 3-light and a 2-light scene."""
    out = {}
    for lights in (2, 3):
        d = _dataset(root / f"gt{lights}", lights, 1, 12, res, generator)
        ds = open_dataset(d)
        entry = next(e for e in ds.entries if e.variant == "cluster_03")
        renders, _s, _l = ds.light_renders(entry.scene, lights)
        per_scene, per_image, per_image_cpu = [], [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            shares, lit = light_shares(renders)
            per_scene.append(time.perf_counter() - t0)
            t0, c0 = time.perf_counter(), time.process_time()
            m = illuminant_map(shares, entry.lights)
            per_image.append(time.perf_counter() - t0)
            per_image_cpu.append(time.process_time() - c0)
        assert m.shape == (*renders[0].shape[:2], 3)
        out[f"{lights}_lights"] = {
            "resolution": res,
            "map_per_image_s": {"median": statistics.median(per_image), "min": min(per_image), "max": max(per_image)},
            "map_per_image_cpu_s": {"median": statistics.median(per_image_cpu), "min": min(per_image_cpu), "max": max(per_image_cpu)},
            "shares_per_scene_s": {"median": statistics.median(per_scene), "min": min(per_scene), "max": max(per_scene)},
            "target_met_wall": statistics.median(per_image) <= 0.05,
            "target_met_cpu": statistics.median(per_image_cpu) <= 0.05,
        }
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=3)
    ap.add_argument("--resolution", default="350x241", help="mixing check resolution (default 350x241)")
    ap.add_argument("--gt-resolution", default="1400x965")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seed", type=int, default=31)
    ap.add_argument("--generator-version", default="0.2.0")
    ap.add_argument("--blender", action="store_true", help="also the Blender mixing check (tiny resolution)")
    ap.add_argument("--skip-vtk", action="store_true")
    ap.add_argument("--skip-gt", action="store_true")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    report: dict = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "load_before": os.getloadavg()}}
    with tempfile.TemporaryDirectory(prefix="bench-ml-") as tmp:
        root = Path(tmp)
        if not args.skip_vtk:
            report["vtk_mixing"] = bench_vtk_mixing(root, args.scenes, args.resolution, args.seed, args.generator_version)
        if args.blender:
            report["blender_mixing"] = bench_blender_mixing(root, (64, 44), 32)
        if not args.skip_gt:
            report["ground_truth_cost"] = bench_gt_cost(root, args.gt_resolution, args.repeats, args.generator_version)
    report["machine"]["load_after"] = os.getloadavg()
    text = json.dumps(report, indent=1, sort_keys=True)
    print(text)
    if args.json is not None:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
