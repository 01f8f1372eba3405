"""Camera dependence: the methods on the same synthetic spectral scenes through several cameras (issue 15).

Scenes (``--scenes``, default 60, ``--resolution`` default 200x136), each from
``rng_for(--seed, i, "bench-cameras")``: a Mondrian of ``10 x 7`` tiles of palette reflectance spectra
(30 % near-neutral entries, the rest any palette entry), a shading field of a point light over a plane
(``cos / d^2``, light height 0.6-1.5 tile widths, exposure so the brightest pixel is 0.9 through the
observer) and one light SPD drawn from measured sources (CIE A, D50, D65, D75, FL1-FL12, LED-B1..B5,
LED-BH1, LED-RGB1, LED-V1, LED-V2, HP1), Planckian 2000-7000 K and CIE daylight 4000-12000 K.

Every scene is imaged through each camera (``--cameras``; default nikon-5100, sigma-sdmerill and the
CIE 1931 observer in linear Rec.709), exposure set once per scene (through the observer) so all cameras see
the same light level; ground truth = the camera's response to a perfect white under the SPD.  The 11
traditional methods run on each raw image; recovery angular error against that camera's ground truth.
The log-chroma-histogram ridge regressor (the benchmark's LCH-Ridge) is trained on the first half of the
scenes through one camera and tested on the second half through each camera.

Run::

    nice -n 5 .venv/bin/python bench/bench_cameras.py [--scenes 60] [--json out.json]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from bench._machine import write_report  # noqa: E402

MEASURED = ("A", "D50", "D65", "D75", *(f"FL{i}" for i in range(1, 13)), "LED-B1", "LED-B2", "LED-B3", "LED-B4", "LED-B5",
            "LED-BH1", "LED-RGB1", "LED-V1", "LED-V2", "HP1")
TILES = (10, 7)


def _light(rng):
    from ccnord_usd.spectral import lights

    kind = rng.random()
    if kind < 0.5:
        return lights.measured_spd(MEASURED[int(rng.integers(len(MEASURED)))])
    if kind < 0.75:
        return lights.planckian_spd(float(rng.uniform(2000.0, 7000.0)))
    return lights.daylight_spd(float(rng.uniform(4000.0, 12000.0)))


def make_scene(seed: int, index: int, width: int, height: int, palette, neutral: np.ndarray):
    """(palette index image (H, W), shading (H, W) float32, LightSpectrum)."""
    from ccnord_usd.rng import rng_for

    rng = rng_for(seed, index, "bench-cameras")
    tx, ty = TILES
    n = tx * ty
    pick_neutral = rng.random(n) < 0.3
    tiles = np.where(pick_neutral, neutral[rng.integers(len(neutral), size=n)], rng.integers(len(palette.names), size=n))
    ys, xs = np.mgrid[0:height, 0:width]
    tile_of = (ys * ty // height) * tx + (xs * tx // width)
    idx = tiles[tile_of]
    lx, ly = rng.uniform(0, width), rng.uniform(0, height)
    lh = rng.uniform(0.6, 1.5) * width / tx
    d2 = (xs - lx) ** 2 + (ys - ly) ** 2 + lh**2
    shading = (lh / np.sqrt(d2) / d2).astype(np.float64)
    return idx, shading / shading.max(), _light(rng)


def _summary(v: list[float]) -> dict[str, float]:
    """mean, median, trimean and worst-25 % mean of a list of angular errors (degrees), rounded for the report
    (the benchmark's own :func:`ccnord_usd.constancy.statistics.summarize`)."""
    from ccnord_usd.constancy.statistics import summarize

    s = summarize(np.asarray(v, dtype=np.float64))
    return {"mean": round(s.mean, 3), "median": round(s.median, 3), "trimean": round(s.trimean, 3),
            "worst25": round(s.worst25, 3)}


def main(argv=None) -> int:
    from ccnord_usd.constancy.learning import HistogramRegressor
    from ccnord_usd.constancy.metrics import recovery_angular_error
    from ccnord_usd.constancy.registry import BUILTIN_METHODS
    from ccnord_usd.scene.reflectances import load_palette
    from ccnord_usd.spectral.cameras import load_camera
    from ccnord_usd.spectral.reflectances import load_palette_spectra
    from ccnord_usd.spectral.relight import palette_responses, relight_palette

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", type=int, default=60)
    ap.add_argument("--resolution", default="200x136")
    ap.add_argument("--seed", type=int, default=15)
    ap.add_argument("--cameras", default="nikon-5100,sigma-sdmerill,cie1931-rec709")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.resolution.lower().split("x"))
    ps = load_palette_spectra()
    neutral = np.asarray(load_palette().neutral)
    cams = [load_camera(c) for c in args.cameras.split(",")]
    observer = load_camera("cie1931-rec709")
    methods = [m for m in BUILTIN_METHODS.values() if m.kind == "traditional"]
    errors = {c.name: {m.name: [] for m in methods} for c in cams}
    images = {c.name: [] for c in cams}
    truths = {c.name: [] for c in cams}
    t0 = time.perf_counter()
    for i in range(args.scenes):
        idx, shading, spd = make_scene(args.seed, i, w, h, ps, neutral)
        ones = np.ones_like(idx, dtype=np.float64)
        ref = relight_palette(shading, idx, ones, palette_responses(observer.sensitivities, spd.values, ps.spectra))
        gain = 0.9 / float(ref.max())
        for cam in cams:
            resp = palette_responses(cam.sensitivities, spd.values, ps.spectra)
            img = relight_palette(shading * gain, idx, ones, resp)
            truth = resp.white
            images[cam.name].append(img)
            truths[cam.name].append(truth)
            for m in methods:
                est = np.asarray(m.estimate(img), dtype=np.float64)
                errors[cam.name][m.name].append(float(recovery_angular_error(est, truth)))
    t1 = time.perf_counter()

    out: dict[str, object] = {"scenes": args.scenes, "resolution": [w, h], "seed": args.seed, "cameras": [c.name for c in cams]}
    out["methods"] = {c.name: {m: _summary(v) for m, v in errors[c.name].items()} for c in cams}
    # ground-truth spread per camera: angle of each light's white response from the mean direction (the scale
    # an angular error in that camera's raw space is to be read against)
    spread = {}
    for c in cams:
        t = np.stack(truths[c.name])
        t = t / np.linalg.norm(t, axis=1, keepdims=True)
        mean_dir = t.mean(axis=0)
        spread[c.name] = _summary([float(recovery_angular_error(mean_dir, v)) for v in t])
    out["ground_truth_spread_deg"] = spread
    half = args.scenes // 2
    learned: dict[str, dict[str, dict[str, float]]] = {}
    for train in cams:
        reg = HistogramRegressor("ridge")
        reg.fit(np.stack([reg.features(im) for im in images[train.name][:half]]), np.stack(truths[train.name][:half]))
        learned[train.name] = {}
        for test in cams:
            est = reg.predict(np.stack([reg.features(im) for im in images[test.name][half:]]))
            errs = [float(recovery_angular_error(e, t)) for e, t in zip(est, truths[test.name][half:])]
            learned[train.name][test.name] = _summary(errs)
    out["lch_ridge_train_rows_test_columns"] = learned
    out["seconds"] = round(t1 - t0, 1)
    return write_report(out, args.json)


if __name__ == "__main__":
    sys.exit(main())
