"""RGB versus spectral transport on a generated scene: how far RGB rendering is from spectral rendering.

The scene's spectral overlay (``ccnord_usd.spectral.overlay``: each variant's light gets its SPD: D65 for the
canonical white, the smooth fit otherwise) is rendered by ``mitsuba-spectral`` (textures upsampled to spectra
by Mitsuba, Jakob & Hanika 2019) and by ``mitsuba`` (scalar_rgb), direct light, at ``--resolution``; per
variant the mean CIEDE2000 (white (1, 1, 1); pixels with luminance > 0.01 in both) and the mean ratio of the
images per channel.  The canonical variant measures the sampling noise floor.

Run::

    nice -n 5 .venv/bin/python bench/bench_spectral_vs_rgb.py [--stage S] [--variants canonical,cluster_05,offctc_02,offctc_04]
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


def main(argv=None) -> int:
    from ccnord_usd.constancy.ciede2000 import delta_e_ciede2000, linear_rec709_to_lab, rec709_luminance
    from ccnord_usd.spectral.overlay import write_spectral_overlay
    from render_backends.base import RenderOptions, get_backend

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--stage", type=Path, default=REPO / "stages/examples/dataset/stages/scene_00000.usda")
    ap.add_argument("--variants", default="canonical,cluster_05,cluster_17,offctc_02,offctc_04")
    ap.add_argument("--resolution", default="120x83")
    ap.add_argument("--samples", type=int, default=256)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    res = tuple(int(v) for v in args.resolution.lower().split("x"))
    out = {"stage": str(args.stage), "resolution": list(res), "samples": args.samples, "variants": []}
    with tempfile.TemporaryDirectory() as tmp:  # the overlay names the stage by a relative path; assets resolve from the stage
        overlay = Path(tmp) / (args.stage.stem + "_spectral.usda")
        sources = write_spectral_overlay(args.stage, overlay)
        spectral, rgb = get_backend("mitsuba-spectral")(), get_backend("mitsuba")()
        for v in args.variants.split(","):
            t0 = time.perf_counter()
            a = spectral.render(overlay, v, RenderOptions(samples=args.samples, resolution=res))
            t1 = time.perf_counter()
            b = rgb.render(overlay, v, RenderOptions(samples=args.samples, resolution=res))
            t2 = time.perf_counter()
            sel = (rec709_luminance(a) > 0.01) & (rec709_luminance(b) > 0.01)
            de = delta_e_ciede2000(linear_rec709_to_lab(a[sel]), linear_rec709_to_lab(b[sel]))
            r = {"variant": v, "spd": sources[v], "pixels": int(sel.sum()), "ciede2000_mean": round(float(de.mean()), 3),
                 "ciede2000_p95": round(float(np.percentile(de, 95)), 3),
                 "mean_ratio_spectral_over_rgb": [round(float(x), 4) for x in a[sel].mean(0) / b[sel].mean(0)],
                 "spectral_s": round(t1 - t0, 1), "rgb_s": round(t2 - t1, 1)}
            print(json.dumps(r), flush=True)
            out["variants"].append(r)
    return write_report(out, args.json, echo=False)


if __name__ == "__main__":
    sys.exit(main())
