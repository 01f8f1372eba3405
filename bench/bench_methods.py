"""Run time of every colour-constancy method on a 1400x965 image, beside Table I's run times.

Usage::

    .venv/bin/python bench/bench_methods.py [--repeats 7] [--exr IMAGE.exr] [--json OUT.json]

Without ``--exr`` the image is a synthetic 1400x965 float32 scene (random
Mondrian under a warm light with smooth shading and Gaussian noise of variance
1e-4, the paper's level), built from the project's seeded RNG.  Each method runs
once to warm up, then ``--repeats`` times; the median, min and max wall-clock
seconds (``time.perf_counter``) are reported, with Table I's figure (Intel i7
2.7 GHz quad-core, the paper's machine) and the ratio.  Learning baselines are
timed as feature extraction + prediction with a model trained on 18 small
synthetic images (training time excluded, as in the benchmark).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from ccnord_usd.constancy.learning import HistogramRegressor
from ccnord_usd.constancy.registry import BUILTIN_METHODS
from ccnord_usd.rng import rng_for

from _machine import machine_info  # bench/ is on sys.path when a bench script runs



def synthetic_image(h: int = 965, w: int = 1400) -> np.ndarray:
    g = rng_for(0, 0, "bench:methods")
    patch = 37
    ny, nx = -(-h // patch), -(-w // patch)
    refl = g.uniform(0.05, 0.9, (ny, nx, 3))
    img = np.repeat(np.repeat(refl, patch, axis=0), patch, axis=1)[:h, :w]
    yy, xx = np.mgrid[0:h, 0:w]
    shade = 1.0 / (1.0 + ((xx - 0.3 * w) ** 2 + (yy - 0.2 * h) ** 2) / (0.8 * w) ** 2)
    img = img * shade[..., None] * np.array([1.0, 0.72, 0.41])
    img = img + g.normal(0.0, 0.01, img.shape)
    return img.astype(np.float32)


def time_call(fn, repeats: int, clock=time.perf_counter) -> list[float]:
    fn()  # warm-up
    out = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        out.append(clock() - t0)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--exr", type=Path, default=None, help="time on this EXR image instead of the synthetic one")
    ap.add_argument("--methods", default=None, help="comma-separated subset")
    ap.add_argument("--json", type=Path, default=None, help="also write the results as JSON")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="wall: time.perf_counter; cpu: time.process_time (this process's CPU seconds: fairer on a "
                         "shared machine; run with OPENBLAS_NUM_THREADS=1 for one core)")
    args = ap.parse_args()
    clock = time.process_time if args.clock == "cpu" else time.perf_counter

    if args.exr is not None:
        from ccnord_usd.exr import read_exr

        img = read_exr(args.exr)[0]
        source = str(args.exr)
    else:
        img = synthetic_image()
        source = "synthetic Mondrian 1400x965 float32, noise var 1e-4"
    names = args.methods.split(",") if args.methods else list(BUILTIN_METHODS)

    small = [synthetic_image(97, 140) * np.float32(s) for s in np.linspace(0.5, 1.0, 18)]
    lights = rng_for(0, 0, "bench:lights").uniform(0.2, 1.0, (18, 3))
    results = []
    info = machine_info()
    print(f"image: {source} {img.shape}; clock: {args.clock}; machine: {info}")
    print(f"{'method':20s} {'median s':>9s} {'min s':>8s} {'max s':>8s} {'Table I s':>9s} {'ratio':>6s}  target")
    for name in names:
        spec = BUILTIN_METHODS[name]
        if spec.kind == "learning":
            reg = HistogramRegressor(spec.model or "ridge")
            reg.fit(np.array([reg.features(s * l) for s, l in zip(small, lights)]), lights)
            fn = lambda reg=reg: reg.predict(reg.features(img)[None, :])  # noqa: E731
        else:
            fn = lambda spec=spec: spec.estimate(img)  # noqa: E731
        ts = time_call(fn, args.repeats, clock)
        med = statistics.median(ts)
        paper = spec.table1_runtime_s
        ratio = med / paper if paper else float("nan")
        verdict = "-" if paper is None else ("met" if med <= paper else "MISSED")
        print(f"{name:20s} {med:9.3f} {min(ts):8.3f} {max(ts):8.3f} {paper if paper else float('nan'):9.3f} {ratio:6.2f}  {verdict}")
        results.append({"method": name, "median_s": med, "min_s": min(ts), "max_s": max(ts), "table1_s": paper, "target_met": verdict == "met" if paper else None})
    if args.json:
        args.json.write_text(json.dumps({"image": source, "clock": args.clock, "machine": info, "repeats": args.repeats, "results": results}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
