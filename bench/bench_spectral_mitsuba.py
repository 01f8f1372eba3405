"""Spectral relight against Mitsuba's spectral transport (issue 15 target: <= 2 % mean relative on lit pixels).

Stage: a 4 x 3 chart of palette spectra (``ccnord_usd.spectral.chart``) under a point light with an SPD.
Prediction: the white shading render (``mitsuba`` scalar_rgb, all albedos 1, white light, bounces 0) times
``sum_lambda S_c E R_tile`` with the CIE 1931 -> linear Rec.709 observer (``relight_palette``).
Reference: ``mitsuba-spectral`` (scalar_spectral) of the spectral stage, bounces 0, ``--samples`` per pixel
(hero-wavelength sampling noise falls as 1/sqrt(samples)).  Pixels: centres at least one pixel inside a tile
and lit.  Reports, per light: signed mean relative difference per channel (the bias), the mean relative L1
difference ``sum_c |ref - pred| / sum_c pred`` (bias plus noise), the same of the tile means (``ref`` and
``pred`` averaged over each tile's pixels first: the noise averages out, the bias stays), and times.

Run::

    nice -n 5 .venv/bin/python bench/bench_spectral_mitsuba.py [--samples 1024] [--resolution 72x48] [--lights FL11 ...] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from bench._machine import write_report  # noqa: E402

LIGHTS = ("D65", "A", "FL11", "LED-B3", "fit:offctc_03")


def compare(light: str, samples: int, resolution: tuple[int, int], folder: Path) -> dict:
    from ccnord_usd.spectral import cameras, lights
    from ccnord_usd.spectral.chart import ChartLayout, tile_index_image, write_chart_stage
    from ccnord_usd.spectral.reflectances import load_palette_spectra
    from ccnord_usd.spectral.relight import palette_responses, relight_palette
    from render_backends.base import RenderOptions, get_backend

    ps = load_palette_spectra()
    layout = ChartLayout()
    entries = (np.arange(12).reshape(3, 4) * 7 + 3) % len(ps.names)
    if light.startswith("fit:"):
        from ccnord_usd.illuminants.catalogue import load_catalogue

        ill = {o.illuminant.name: o.illuminant for o in load_catalogue().offctc}[light[4:]]
        spd = lights.fit_spd_to_rgb(np.array(ill.rgb), light)
    else:
        spd = lights.measured_spd(light)
    w, h = resolution
    chart, white = folder / "chart.usda", folder / "white.usda"
    write_chart_stage(chart, entries, ps.rgb[entries], ps.spectra[entries], spd.rgb, spd.values, (w, h), layout)
    write_chart_stage(white, entries, np.ones((3, 4, 3)), None, (1.0, 1.0, 1.0), None, (w, h), layout)
    t0 = time.perf_counter()
    shading = get_backend("mitsuba")().render(white, None, RenderOptions(samples=16, bounces=0))[..., 1]
    t1 = time.perf_counter()
    ref = get_backend("mitsuba-spectral")().render(chart, None, RenderOptions(samples=samples, bounces=0))
    t2 = time.perf_counter()
    index, clear = tile_index_image(layout, w, h)
    resp = palette_responses(cameras.builtin_camera("cie1931-rec709").sensitivities, spd.values, ps.spectra)
    on = index >= 0
    pred = relight_palette(shading, np.where(on, entries.ravel()[np.maximum(index, 0)], 0), on.astype(np.float64), resp)
    t3 = time.perf_counter()
    lit = clear & (pred.min(axis=-1) > 1e-4)
    rel = (ref[lit].astype(np.float64) - pred[lit]) / pred[lit]
    l1 = np.abs(ref[lit] - pred[lit]).sum(-1) / pred[lit].sum(-1)
    tiles = [t for t in range(12) if (lit & (index == t)).any()]
    ref_t = np.array([ref[lit & (index == t)].astype(np.float64).mean(axis=0) for t in tiles])
    pred_t = np.array([pred[lit & (index == t)].astype(np.float64).mean(axis=0) for t in tiles])
    l1_t = np.abs(ref_t - pred_t).sum(-1) / pred_t.sum(-1)
    return {"light": light, "lit_pixels": int(lit.sum()), "signed_mean_relative": [round(float(v), 5) for v in rel.mean(axis=0)],
            "mean_relative_l1": round(float(l1.mean()), 5), "tile_mean_relative_l1": round(float(l1_t.mean()), 5), "shading_render_s": round(t1 - t0, 2),
            "spectral_render_s": round(t2 - t1, 2), "relight_s": round(t3 - t2, 4)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=1024)
    ap.add_argument("--resolution", default="72x48")
    ap.add_argument("--lights", nargs="+", default=list(LIGHTS), help=f"lights (default: {' '.join(LIGHTS)})")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    res = tuple(int(v) for v in args.resolution.lower().split("x"))
    out = {"samples": args.samples, "resolution": list(res), "results": []}
    with tempfile.TemporaryDirectory() as tmp:
        for light in args.lights:
            r = compare(light, args.samples, res, Path(tmp))
            print(json.dumps(r), flush=True)
            out["results"].append(r)
    return write_report(out, args.json, echo=False)


if __name__ == "__main__":
    sys.exit(main())
