"""CIEDE2000 over a full 1400x965 image: this project's implementation against colour-science's.

Usage::

    .venv/bin/python bench/bench_ciede2000.py [--repeats 7]

Two CIELAB images of 1400 x 965 pixels (a linear image corrected with two
slightly different illuminants, converted with
``ccnord_usd.constancy.ciede2000.linear_rec709_to_lab``, plus achromatic pixels)
are compared with ``delta_e_ciede2000`` and with ``colour.delta_E(...,
method="CIE 2000")`` on the same arrays.  Reports the largest absolute
difference (target <= 1e-9) and median / min / max seconds of each, alternating
the two so machine load affects both alike (target: ours 3x faster or more).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

from ccnord_usd.constancy.ciede2000 import delta_e_ciede2000, linear_rec709_to_lab
from ccnord_usd.rng import rng_for

from _machine import machine_info  # bench/ is on sys.path when a bench script runs



def main() -> int:
    import colour

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()

    g = rng_for(0, 0, "bench:ciede2000")
    h, w = 965, 1400
    rgb = g.uniform(0.0, 1.0, (h, w, 3))
    rgb[: h // 10] = rgb[: h // 10, :, :1]  # a band of achromatic pixels (a* = b* = 0 edge cases)
    lab1 = linear_rec709_to_lab(rgb / np.array([1.0, 0.8, 0.6]) * 0.6)
    lab2 = linear_rec709_to_lab(rgb / np.array([1.0, 0.82, 0.57]) * 0.6)
    lab1[: h // 10, :, 1:] = 0.0
    ours = delta_e_ciede2000(lab1, lab2)
    ref = colour.delta_E(lab1, lab2, method="CIE 2000")
    max_diff = float(np.abs(ours - ref).max())

    t_ours, t_ref = [], []
    delta_e_ciede2000(lab1, lab2)
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        delta_e_ciede2000(lab1, lab2)
        t_ours.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        colour.delta_E(lab1, lab2, method="CIE 2000")
        t_ref.append(time.perf_counter() - t0)
    mo, mr = statistics.median(t_ours), statistics.median(t_ref)
    info = machine_info()
    print(f"machine: {info}")
    print(f"pixels: {h}x{w}; max |ours - colour| = {max_diff:.3e} (target <= 1e-9: {'met' if max_diff <= 1e-9 else 'MISSED'})")
    print(f"ours   : median {mo:.3f} s  min {min(t_ours):.3f}  max {max(t_ours):.3f}")
    print(f"colour : median {mr:.3f} s  min {min(t_ref):.3f}  max {max(t_ref):.3f}  (colour-science {colour.__version__})")
    print(f"speed-up: median {mr / mo:.2f}x, best-of {min(t_ref) / min(t_ours):.2f}x (target >= 3x: {'met' if mr / mo >= 3 else 'MISSED'})")
    if args.json:
        args.json.write_text(
            json.dumps(
                {"machine": info, "max_abs_diff": max_diff, "ours_s": t_ours, "colour_s": t_ref, "speedup_median": mr / mo},
                indent=2,
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
