"""Spectral relight cost at 1400x965 with 31 bands (issue 15 target: <= 0.2 s per image per core).

Measures, single-threaded (OMP/OPENBLAS/MKL threads 1, set before numpy is imported):

* ``palette_responses``: the per-(camera, SPD) precomputation over the whole palette (1,636 spectra);
* ``relight_palette`` with K = 1, 2, 3 and 4 palette entries per pixel (the per-image cost; the dataset route's
  decomposition gives K = 4), side by side with the former implementation (:func:`_relight_palette_gathers`:
  3 K one-dimensional gathers, multiplies and adds, per channel), timed alternately in the same process on the
  same input (the machine is shared: both see the same load), and the two results compared bit for bit;
* ``relight_spectra`` with a per-pixel (H, W, 31) spectrum (the general route, for comparison);

on a synthetic frame (palette indices and weights from ``rng_for(0, 0, "bench-spectral")``, a shading ramp).
Reports median, min and max wall and process-CPU seconds over ``--repeats`` and the machine (with its load average: the machine is shared).

Run::

    nice -n 5 .venv/bin/python bench/bench_spectral.py [--resolution 1400x965] [--repeats 7] [--json out.json]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from bench._machine import write_report  # noqa: E402


def _summary(ts: list[float], cpu: list[float]) -> dict[str, float]:
    """Median, min and max of wall (``ts``) and process-CPU (``cpu``) seconds."""
    return {"median_s": round(statistics.median(ts), 4), "min_s": round(min(ts), 4), "max_s": round(max(ts), 4),
            "cpu_median_s": round(statistics.median(cpu), 4), "cpu_min_s": round(min(cpu), 4), "cpu_max_s": round(max(cpu), 4)}


def _time(fn, repeats: int, warm: bool = True) -> dict[str, float]:
    """:func:`_summary` of ``repeats`` calls of ``fn`` (after one warm-up call when ``warm``)."""
    if warm:
        fn()
    ts, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        ts.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return _summary(ts, cpu)


def _relight_palette_gathers(shading: np.ndarray, indices: np.ndarray, weights: np.ndarray, table: np.ndarray) -> np.ndarray:
    """The relight as implemented before the sparse product (kept here as the reference of speed and bits).

    ``shading`` ``(H, W)``, ``indices`` and ``weights`` ``(H, W, K)``, ``table`` the ``(P, 3)`` float64 palette
    responses; float32 ``(H, W, 3)``: per channel ``sum_k take(table[:, c], idx_k) * (w_k * shading)``, k in order.
    """
    shade = shading.astype(np.float64, copy=False)
    scaled = [np.multiply(weights[..., k], shade, dtype=np.float64) for k in range(indices.shape[2])]
    picks = [np.ascontiguousarray(indices[..., k]) for k in range(indices.shape[2])]
    out = np.empty((*shading.shape, 3), dtype=np.float32)
    for c in range(3):
        column = np.ascontiguousarray(table[:, c])
        acc = column.take(picks[0])
        acc *= scaled[0]
        for k in range(1, len(picks)):
            part = column.take(picks[k])
            part *= scaled[k]
            acc += part
        out[..., c] = acc
    return out


def _time_pair(fns: dict, repeats: int) -> dict[str, dict[str, float]]:
    """:func:`_time` of several functions, interleaved (one call of each per round) so they share the load."""
    for fn in fns.values():
        fn()  # warm-up
    raw = {name: ([], []) for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            raw[name][0].append(time.perf_counter() - t0)
            raw[name][1].append(time.process_time() - c0)
    return {name: _summary(ts, cpu) for name, (ts, cpu) in raw.items()}


def main(argv=None) -> int:
    from ccnord_usd.rng import rng_for
    from ccnord_usd.spectral import cameras, lights
    from ccnord_usd.spectral.reflectances import load_palette_spectra
    from ccnord_usd.spectral.relight import palette_responses, relight_palette, relight_spectra

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--resolution", default="1400x965")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--camera", default="nikon-5100")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.resolution.lower().split("x"))
    ps = load_palette_spectra()
    cam = cameras.load_camera(args.camera)
    spd = lights.measured_spd("FL11").values
    rng = rng_for(0, 0, "bench-spectral")
    shading = np.linspace(0.0, 1.0, w, dtype=np.float32)[None, :].repeat(h, axis=0)
    results: dict[str, object] = {"resolution": [w, h], "bands": int(ps.spectra.shape[1]), "palette": int(ps.spectra.shape[0]),
                                  "camera": cam.name, "spd": "FL11", "threads": 1}
    results["palette_responses"] = _time(lambda: palette_responses(cam.sensitivities, spd, ps.spectra), args.repeats)
    resp = palette_responses(cam.sensitivities, spd, ps.spectra)
    for k in (1, 2, 3, 4):
        idx = rng.integers(0, ps.spectra.shape[0], size=(h, w, k)).astype(np.int32)
        wts = (rng.random((h, w, k)) / k).astype(np.float32)
        if k == 4:  # the decomposition's float64 weights
            wts = rng.random((h, w, k)) / k
        pair = _time_pair({"sparse": lambda: relight_palette(shading, idx, wts, resp),
                           "gathers": lambda: _relight_palette_gathers(shading, idx, wts, resp.responses)}, args.repeats)
        new, old = relight_palette(shading, idx, wts, resp), _relight_palette_gathers(shading, idx, wts, resp.responses)
        scale = np.maximum(np.abs(old), np.finfo(np.float32).tiny)
        results[f"relight_palette_k{k}"] = pair["sparse"]
        results[f"relight_palette_k{k}_former_gathers"] = pair["gathers"]
        results[f"relight_palette_k{k}_against_former"] = {
            "bit_identical": bool(np.array_equal(new.view(np.uint32), old.view(np.uint32))),
            "max_relative_difference": float(np.max(np.abs(new.astype(np.float64) - old) / scale))}
    spectra = ps.spectra[rng.integers(0, ps.spectra.shape[0], size=(h, w))].astype(np.float32)
    results["relight_spectra_float32_input"] = _time(lambda: relight_spectra(shading, spectra, cam.sensitivities, spd), max(1, args.repeats // 2))
    return write_report(results, args.json)


if __name__ == "__main__":
    sys.exit(main())
