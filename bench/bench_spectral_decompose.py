"""Cost of the spectral dataset route per image at 1400x965: palette decomposition of the albedo + relight.

``ccnord render DIR --spectral --camera NAME`` decomposes each scene's albedo pass once
(:func:`ccnord_usd.spectral.decompose.decompose_albedo`) and relights every variant from it
(:func:`ccnord_usd.spectral.relight.relight_palette`, K = 4 entries per pixel).  This bench, single-threaded:

* generates one scene (``--seed``, ``--generator-version``, default 0.3.0) at ``--resolution`` and renders its canonical image and
  albedo/shading passes with VTK (``ccnord render --passes albedo,shading``; not timed);
* times ``palette_hull`` (once per process: Qhull and the walk grid), ``decompose_albedo`` on the real albedo
  pass and on a worst case (1.35 M distinct random palette mixes, no two texels alike), and
  ``relight_palette`` of one variant (K = 4), interleaved with the former implementation
  (``bench_spectral._relight_palette_gathers``) on the same input, and the two results compared bit for bit;
* measures the consistency of the route on that scene: the observer's linear Rec.709 canonical
  (``cie1931-rec709`` under D65) against VTK's RGB canonical render, mean / p95 CIEDE2000 on lit pixels.

Median, min and max of wall and process-CPU seconds over ``--repeats``; the machine and its load average.

Run::

    nice -n 5 .venv/bin/python bench/bench_spectral_decompose.py [--resolution 1400x965] [--repeats 5] [--json out.json]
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
from bench.bench_spectral import _relight_palette_gathers, _time, _time_pair  # noqa: E402


def main(argv=None) -> int:
    from ccnord_usd.constancy.ciede2000 import delta_e_ciede2000, linear_rec709_to_lab
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.exr import read_exr
    from ccnord_usd.render.passes import read_pass_exr
    from ccnord_usd.render.pipeline import render_dataset
    from ccnord_usd.rng import rng_for
    from ccnord_usd.spec import spec_from_recipe
    from ccnord_usd.spectral import decompose
    from ccnord_usd.spectral.cameras import builtin_camera, load_camera
    from ccnord_usd.spectral.lights import measured_spd, spd_for_rgb
    from ccnord_usd.spectral.reflectances import load_palette_spectra
    from ccnord_usd.spectral.relight import palette_responses, relight_palette

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--resolution", default="1400x965")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=15)
    ap.add_argument("--generator-version", default="0.3.0", help="scene generator version (pinned: the numbers stay reproducible)")
    ap.add_argument("--camera", default="nikon-5100")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.resolution.lower().split("x"))
    palette = load_palette_spectra()

    with tempfile.TemporaryDirectory(prefix="bench-decompose-") as tmp:
        d = Path(tmp) / "ds"
        generate_dataset(d, spec_from_recipe(args.seed, 1, resolution=(w, h), generator_version=args.generator_version), quiet=True)
        t0 = time.perf_counter()
        render_dataset(d, variants="canonical", workers=1, quiet=True, passes="albedo,shading")
        render_s = time.perf_counter() - t0
        scene = d / "renders" / "vtk" / "scene_00000"
        albedo = read_pass_exr(scene / "albedo.exr", "albedo")
        shading = read_pass_exr(scene / "shading.exr", "shading")
        canonical = read_exr(scene / "canonical.exr")[0].astype(np.float64)

    decompose._hull_cached.cache_clear()
    hull_t = _time(lambda: (decompose._hull_cached.cache_clear(), decompose.palette_hull()), max(1, args.repeats // 2), warm=False)
    dec = decompose.decompose_albedo(albedo)
    real_t = _time(lambda: decompose.decompose_albedo(albedo), args.repeats)

    rng = rng_for(0, 0, "bench-spectral-decompose")
    n = w * h
    idx = rng.integers(0, len(palette.names), (n, 3))
    wts = rng.dirichlet(np.ones(3), n) * rng.uniform(0.0, 1.0, (n, 1))
    worst = np.einsum("nk,nkc->nc", wts, palette.rgb[idx]).reshape(h, w, 3).astype(np.float32)
    worst_t = _time(lambda: decompose.decompose_albedo(worst), max(1, args.repeats // 2))

    cam = load_camera(args.camera)
    spd = spd_for_rgb(np.array([1.0, 0.8, 0.5]), "bench")
    resp = palette_responses(cam.sensitivities, spd.values, palette.spectra)
    pair = _time_pair({"sparse": lambda: relight_palette(shading, dec.indices, dec.weights, resp),
                       "gathers": lambda: _relight_palette_gathers(shading, dec.indices, dec.weights, resp.responses)},
                      args.repeats)
    relight_t = pair["sparse"]
    new = relight_palette(shading, dec.indices, dec.weights, resp)
    old = _relight_palette_gathers(shading, dec.indices, dec.weights, resp.responses)

    observer = builtin_camera("cie1931-rec709")
    rec709 = relight_palette(shading, dec.indices, dec.weights,
                             palette_responses(observer.sensitivities, measured_spd("D65").values, palette.spectra)).astype(np.float64)
    lit = canonical.sum(axis=2) > 0.02
    de = delta_e_ciede2000(linear_rec709_to_lab(rec709[lit]), linear_rec709_to_lab(canonical[lit]))
    rec = dec.reconstruct(palette.rgb)
    out = {
        "resolution": [w, h],
        "scene": f"seed {args.seed}, scene 0, generator {args.generator_version}",
        "vtk_render_canonical_and_passes_s": round(render_s, 2),
        "palette_hull_s (once per process)": hull_t,
        "decompose_real_albedo_s": real_t,
        "decompose_worst_case_s (1.35M distinct random mixes)": worst_t,
        "relight_palette_K4_s (per variant)": relight_t,
        "relight_palette_K4_former_gathers_s": pair["gathers"],
        "relight_K4_against_former": {"bit_identical": bool(np.array_equal(new.view(np.uint32), old.view(np.uint32))),
                                      "equal_values": bool(np.array_equal(new, old))},
        "per_image_first_variant_cpu_median_s": round(real_t["cpu_median_s"] + relight_t["cpu_median_s"], 4),
        "per_image_25_variants_cpu_median_s": round(real_t["cpu_median_s"] / 25 + relight_t["cpu_median_s"], 4),
        "real_albedo": {**dec.summary(), "max_reconstruction_error_inside": float(np.abs(rec - albedo)[~dec.outside].max()),
                        "distinct_texels": int(np.unique(albedo.reshape(-1, 3), axis=0).shape[0])},
        "consistency_rec709_vs_rgb_canonical_ciede2000": {"lit_pixels": int(lit.sum()), "mean": round(float(de.mean()), 4),
                                                          "p95": round(float(np.percentile(de, 95)), 4),
                                                          "max": round(float(de.max()), 4)},
    }
    return write_report(out, args.json)


if __name__ == "__main__":
    raise SystemExit(main())
