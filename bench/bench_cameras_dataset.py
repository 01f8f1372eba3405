"""Generated scenes with measured texel spectra through several cameras: the dataset route end to end.

``ccnord generate`` (``--scenes``, ``--seed``, ``--resolution``, ``--generator-version``, default 0.3.0), the
RGB canonical render with the albedo and shading passes (``ccnord render --passes albedo,shading --variants canonical``), then for every camera
``ccnord render --spectral --camera NAME`` (reusing those passes) and ``ccnord benchmark --camera NAME`` with
the benchmark's methods (its learned baselines are trained and tested on the same camera, 5-fold by scene).
With ``--no-benchmark`` only the renders and the cross-camera measurement run.  Reports, per camera: the
render cost (seconds per raw image, wall and CPU of this process), each method's
recovery angular error (mean / median / worst 25 %, degrees, against that camera's white response), the
Spearman correlation of the methods' rankings between cameras, the spread of the ground truths, and the
benchmark's LCH-Ridge trained on the first half of the scenes through one camera and tested on the second
half through each camera.

Run::

    nice -n 5 .venv/bin/python bench/bench_cameras_dataset.py [--scenes 8] [--resolution 200x138] [--json out.json]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from bench._machine import write_report  # noqa: E402


def _spread_deg(rgb: np.ndarray) -> float:
    """Mean angle (degrees) of the ground-truth directions from their mean direction."""
    u = rgb / np.linalg.norm(rgb, axis=1, keepdims=True)
    m = u.mean(axis=0)
    m /= np.linalg.norm(m)
    return float(np.degrees(np.arccos(np.clip(u @ m, -1.0, 1.0))).mean())


def _cross_camera(d: Path, cameras: list[str], scenes: int) -> dict:
    """LCH-Ridge trained on scenes [0, n/2) through one camera (every non-canonical variant), tested on scenes
    [n/2, n) through each camera: mean / median / worst 25 % recovery error (degrees)."""
    from ccnord_usd import open_dataset
    from ccnord_usd.constancy.learning import HistogramRegressor
    from ccnord_usd.constancy.metrics import recovery_angular_error
    from ccnord_usd.constancy.statistics import summarize

    half = scenes // 2
    feats: dict[str, dict[str, np.ndarray]] = {}
    reg0 = HistogramRegressor("ridge")
    for cam in cameras:
        parts = {}
        for name, rng_ in (("train", f"0:{half}"), ("test", f"{half}:")):
            ds = open_dataset(d, camera=cam, include_canonical=False, scenes=rng_)
            parts[name] = (np.stack([reg0.features(r["image"]) for r in ds]), np.array([e.rgb for e in ds.entries]))
        feats[cam] = parts
    out: dict[str, dict] = {}
    for train in cameras:
        reg = HistogramRegressor("ridge").fit(*feats[train]["train"])
        out[train] = {}
        for test in cameras:
            x, truth = feats[test]["test"]
            errs = np.array([float(recovery_angular_error(e, t)) for e, t in zip(reg.predict(x), truth)])
            s = summarize(errs)
            out[train][test] = [round(float(s.mean), 2), round(float(s.median), 2), round(float(s.worst25), 2)]
    return out


def main(argv=None) -> int:
    from scipy.stats import spearmanr

    from ccnord_usd import open_dataset
    from ccnord_usd.constancy.benchmark import run_benchmark
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.render.pipeline import render_dataset
    from ccnord_usd.spec import spec_from_recipe
    from ccnord_usd.spectral.dataset import render_spectral_dataset

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--seed", type=int, default=15)
    ap.add_argument("--generator-version", default="0.3.0", help="scene generator version (pinned: the numbers stay reproducible)")
    ap.add_argument("--resolution", default="200x138")
    ap.add_argument("--cameras", default="nikon-5100,sigma-sdmerill,cie1931-rec709")
    ap.add_argument("--methods", default=None, help="benchmark methods (default: all built-in)")
    ap.add_argument("--no-benchmark", action="store_true", help="skip the per-camera benchmark (only the cross-camera LCH-Ridge)")
    ap.add_argument("--dataset", type=Path, default=None, help="use (and keep) this folder instead of a temporary one")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.resolution.lower().split("x"))
    cameras = [c.strip() for c in args.cameras.split(",") if c.strip()]

    with tempfile.TemporaryDirectory(prefix="bench-cameras-dataset-") as tmp:
        d = args.dataset or Path(tmp) / "ds"
        if not (d / "manifest.json").is_file():
            generate_dataset(d, spec_from_recipe(args.seed, args.scenes, resolution=(w, h), generator_version=args.generator_version), quiet=True)
        t0 = time.perf_counter()
        render_dataset(d, variants="canonical", workers=1, quiet=True, passes="albedo,shading")
        out: dict = {"scenes": args.scenes, "seed": args.seed, "generator_version": args.generator_version, "resolution": [w, h],
                     "rgb_canonical_and_passes_s": round(time.perf_counter() - t0, 2), "cameras": {}}
        ranks = {}
        for cam in cameras:
            t0, c0 = time.perf_counter(), time.process_time()
            summary = render_spectral_dataset(d, cam, workers=1, quiet=True)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            table = {}
            if not args.no_benchmark:
                result = run_benchmark(d, backend=Path(summary.folder).name, methods=args.methods, quiet=True, write=False)
                for row in result.rows():
                    if row["metric"] == "recovery" and row["subset"] == "all":
                        table[str(row["method"])] = [round(float(row[k]), 2) for k in ("mean", "median", "worst25")]
            truths = np.array([e.rgb for e in open_dataset(d, camera=cam, include_canonical=False).entries], dtype=np.float64)
            images = summary.images_written + summary.images_skipped
            out["cameras"][cam] = {
                "images": images, "render_wall_s_per_image": round(wall / max(images, 1), 3),
                "render_cpu_s_per_image": round(cpu / max(images, 1), 3), "passes_reused": summary.passes_reused,
                "outside_texels": summary.outside_texels, "max_outside_distance": round(summary.max_outside_distance, 5), "ground_truth_spread_deg": round(_spread_deg(truths), 2),
                "recovery_mean_median_worst25": table,
            }
            ranks[cam] = table
        out["lch_ridge_train_rows_test_columns"] = _cross_camera(d, cameras, args.scenes)
        names = sorted(set.intersection(*(set(t) for t in ranks.values()))) if ranks else []
        corr = {}
        for i, a in enumerate(cameras):
            for b in cameras[i + 1:]:
                corr[f"{a} / {b}"] = {
                    "by_mean": None if not names else round(float(spearmanr([ranks[a][n][0] for n in names], [ranks[b][n][0] for n in names])[0]), 3),
                    "by_median": None if not names else round(float(spearmanr([ranks[a][n][1] for n in names], [ranks[b][n][1] for n in names])[0]), 3),
                }
        out["ranking_spearman"] = corr
    return write_report(out, args.json)


if __name__ == "__main__":
    raise SystemExit(main())
