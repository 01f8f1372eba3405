"""Camera dependence on generated scenes: Mitsuba's spectral transport through each camera (issue 15).

For each stage of a generated dataset (``--dataset``; e.g. ``ccnord generate DIR --scenes 8 --seed 15
--resolution 96x66``), its spectral overlay (``ccnord_usd.spectral.overlay``: each variant's light gets its SPD)
is rendered by ``mitsuba-spectral`` (textures' spectra: Mitsuba's upsampling of their RGB; direct light) for
``--variants`` through each camera: ``nikon-5100`` and ``sigma-sdmerill`` with Mitsuba's camera film, the CIE
1931 observer with the linear Rec.709 film.  Ground truth: the camera's response to a white under the variant's
SPD (``white_response``); the observer's is the light colour.  Each image is scaled so its 99.5th percentile of
the largest channel is 0.9.  The 11 traditional methods run on each; recovery angular error.  LCH-Ridge is trained
on the first half of the scenes through one camera and tested on the second half through each.

Run::

    nice -n 5 .venv/bin/python bench/bench_cameras_generated.py --dataset DIR [--samples 32] [--json out.json]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from bench._machine import write_report  # noqa: E402
from bench.bench_cameras import _summary  # noqa: E402

CAMERAS = ("nikon-5100", "sigma-sdmerill", "cie1931-rec709")


def main(argv=None) -> int:
    from ccnord_usd.constancy.learning import HistogramRegressor
    from ccnord_usd.constancy.metrics import recovery_angular_error
    from ccnord_usd.constancy.registry import BUILTIN_METHODS
    from ccnord_usd.render.jobs import open_stage_for_reading, read_variant_specs
    from ccnord_usd.spectral.cameras import load_camera
    from ccnord_usd.spectral.integrate import white_response
    from ccnord_usd.spectral.lights import spd_for_rgb
    from ccnord_usd.spectral.overlay import write_spectral_overlay
    from render_backends.base import RenderOptions, get_backend

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dataset", type=Path, required=True)
    ap.add_argument("--variants", default="cluster_02,cluster_08,cluster_14,offctc_03")
    ap.add_argument("--samples", type=int, default=32)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    stages = sorted((args.dataset / "stages").glob("scene_*.usda"))
    variants = args.variants.split(",")
    methods = [m for m in BUILTIN_METHODS.values() if m.kind == "traditional"]
    backend = get_backend("mitsuba-spectral")()
    errors = {c: {m.name: [] for m in methods} for c in CAMERAS}
    images = {c: [] for c in CAMERAS}
    truths = {c: [] for c in CAMERAS}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for stage in stages:
            overlay = Path(tmp) / f"{stage.stem}_spectral.usda"
            write_spectral_overlay(stage, overlay)
            specs = {s.name: s for s in read_variant_specs(open_stage_for_reading(stage), variants, str(stage))}
            for v in variants:
                spd = spd_for_rgb(np.asarray(specs[v].rgb, dtype=np.float64), v)
                for cam_name in CAMERAS:
                    cam = load_camera(cam_name)
                    film = {} if cam.sensitivities.min() < 0 else {"camera": cam_name}
                    img = backend.render(overlay, v, RenderOptions(samples=args.samples, extra=film)).astype(np.float64)
                    img = (img * (0.9 / max(float(np.percentile(img.max(axis=-1), 99.5)), 1e-12))).astype(np.float32)
                    truth = white_response(cam.sensitivities, spd.values) if film else np.asarray(spd.rgb)
                    images[cam_name].append(img)
                    truths[cam_name].append(truth)
                    for m in methods:
                        errors[cam_name][m.name].append(float(recovery_angular_error(np.asarray(m.estimate(img), dtype=np.float64), truth)))
            print(f"{stage.name} done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    out: dict[str, object] = {"dataset": str(args.dataset), "scenes": len(stages), "variants": variants, "samples": args.samples}
    out["methods"] = {c: {m: _summary(v) for m, v in errors[c].items()} for c in CAMERAS}
    half = len(images[CAMERAS[0]]) // 2
    learned = {}
    for train in CAMERAS:
        reg = HistogramRegressor("ridge")
        reg.fit(np.stack([reg.features(im) for im in images[train][:half]]), np.stack(truths[train][:half]))
        learned[train] = {}
        for test in CAMERAS:
            est = reg.predict(np.stack([reg.features(im) for im in images[test][half:]]))
            learned[train][test] = _summary([float(recovery_angular_error(e, t)) for e, t in zip(est, truths[test][half:])])
    out["lch_ridge_train_rows_test_columns"] = learned
    out["seconds"] = round(time.perf_counter() - t0, 1)
    return write_report(out, args.json)


if __name__ == "__main__":
    sys.exit(main())
