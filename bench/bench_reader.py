"""Reader and benchmark cost per full-size image (issue 9, items 2 and 5).

Generates one scene at 1400x965, renders it (VTK, default options) twice: stored canonical only
(the default) and ``--materialize``; then measures, each ``--repeat`` times (median, min, max):

* ``exr_read``: reading a materialized variant file (clean and noisy) with ``read_exr``;
* ``derive``: the reader's derived image of the same variant (canonical cached, as when reading
  a scene's variants in order), and ``derive_cold`` (canonical read too);
* ``derive_sha256``: deriving plus hashing it (what recording a hash per derived image at
  render time, or checking it in verify, would cost);
* the benchmark's cost per image (CPU seconds by default, ``--clock wall`` for wall time) of the 11 traditional methods with all metrics: ``old`` (the
  image read from its EXR, CIEDE2000 through ``delta_e_corrected`` per method) and ``new``
  (through the reader and the shared per-image work of ``ccnord_usd.constancy.benchmark``),
  with the split into reading, reference, methods and metrics, and the largest difference
  between the two paths' metric values.

Single-threaded BLAS (``OMP_NUM_THREADS=1`` etc.) so the benchmark figures are one core's.

Usage: ``.venv/bin/python bench/bench_reader.py [--repeat 3] [--images 3] [--json]``
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import hashlib  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine_info  # noqa: E402


def stats(xs: list[float]) -> dict[str, float]:
    return {"median": round(statistics.median(xs), 4), "min": round(min(xs), 4), "max": round(max(xs), 4)}


def timed(fn, repeat: int, cpu: list[float] | None = None) -> tuple[list[float], object]:
    """Wall seconds of ``repeat`` calls (and, into ``cpu``, the process CPU seconds: all threads)."""
    out = None
    ts = []
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
        if cpu is not None:
            cpu.append(time.process_time() - c0)
    return ts, out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--images", type=int, default=3, help="test images for the benchmark cost (default 3)")
    ap.add_argument("--resolution", default="1400x965")
    ap.add_argument("--seed", type=int, default=20)
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu", help="clock of the benchmark cost (default cpu)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    w, h = (int(v) for v in args.resolution.split("x"))

    import ccnord_usd
    from ccnord_usd.constancy import benchmark as bm
    from ccnord_usd.constancy.metrics import delta_e_corrected, recovery_angular_error, reference_for, reproduction_angular_error
    from ccnord_usd.constancy.registry import BUILTIN_METHODS, checked_estimate
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.exr import read_exr
    from ccnord_usd.render.pipeline import render_dataset
    from ccnord_usd.spec import spec_from_recipe

    report: dict[str, object] = {"machine": machine_info(), "resolution": [w, h], "repeat": args.repeat}
    with tempfile.TemporaryDirectory(prefix="bench-reader-") as tmp:
        plain = Path(tmp) / "plain"
        t0 = time.perf_counter()
        generate_dataset(plain, spec_from_recipe(args.seed, 1, resolution=(w, h)), quiet=True)
        report["generate_s"] = round(time.perf_counter() - t0, 3)
        import shutil

        mat = Path(tmp) / "mat"
        shutil.copytree(plain, mat)
        s = render_dataset(plain, workers=1, quiet=True)
        report["render_plain_s"] = s.seconds
        s = render_dataset(mat, workers=1, quiet=True, materialize=True)
        report["render_materialize_s"] = s.seconds
        report["bytes_plain"] = sum(p.stat().st_size for p in (plain / "renders").rglob("*") if p.is_file())
        report["bytes_materialized"] = sum(p.stat().st_size for p in (mat / "renders").rglob("*") if p.is_file())

        ds = ccnord_usd.open_dataset(plain)
        entries = [e for e in ds.entries if e.variant != "canonical"]
        clean = next(e for e in entries if not e.noisy)
        noisy = next((e for e in entries if e.noisy), None)
        rows = {}
        for label, e in (("clean", clean), ("noisy", noisy)):
            if e is None:
                continue
            f = mat / "renders" / "vtk" / e.scene / f"{e.variant}.exr"
            c_read: list[float] = []
            c_der: list[float] = []
            t_read, ref_img = timed(lambda: read_exr(f)[0], args.repeat, c_read)
            ds.canonical(e.scene)
            t_der, der = timed(lambda: ds.image(e), args.repeat, c_der)
            assert np.array_equal(der, ref_img), "derived image differs from the materialized file"

            def cold():
                ds._cache = None
                return ds.image(e)

            t_cold, _ = timed(cold, args.repeat)
            t_hash, _ = timed(lambda: hashlib.sha256(ds.image(e).tobytes()).hexdigest(), args.repeat)
            rows[label] = {"variant": e.variant, "exr_read_s": stats(t_read), "derive_s": stats(t_der),
                           # CPU seconds of all the process's threads (the noise is drawn on several):
                           # on a loaded machine closer to the idle wall time than the wall time is
                           "exr_read_cpu_s": stats(c_read), "derive_cpu_s": stats(c_der),
                           "derive_cold_s": stats(t_cold), "derive_sha256_s": stats(t_hash), "bit_identical": True}
        report["reader"] = rows

        # Benchmark cost per image: 11 traditional methods, all metrics; CPU seconds of this
        # process (time.process_time: less disturbed by other processes on a shared machine than
        # wall time; single-threaded BLAS, so CPU seconds = one core's seconds).
        clock = time.process_time if args.clock == "cpu" else time.perf_counter
        report["benchmark_clock"] = args.clock
        trad = [m for m in BUILTIN_METHODS.values() if m.kind == "traditional"]
        report["methods"] = [m.name for m in trad]
        picks = [clean] + ([noisy] if noisy else []) + [e for e in entries if e.family == "offctc"][:1]
        picks = (picks + [e for e in entries if e not in picks])[: args.images]
        per_image = []
        worst_diff = 0.0
        for e in picks:
            rec = bm.ImageRecord(e.scene, e.variant, e.file, e.rgb, e.noise_variance, e.noise_seed, e.setup)
            f = mat / "renders" / "vtk" / e.scene / f"{e.variant}.exr"
            can_f = mat / "renders" / "vtk" / e.scene / "canonical.exr"
            # old path: read both EXRs, reference, per method estimate + delta_e_corrected
            t = {"read": 0.0, "reference": 0.0, "methods": 0.0, "metrics": 0.0}
            t0 = clock()
            img, _ = read_exr(f)
            can, _ = read_exr(can_f)
            t["read"] += clock() - t0
            t0 = clock()
            truth = np.asarray(e.rgb)
            ref = reference_for(img, truth, can)
            t["reference"] += clock() - t0
            old_vals = {}
            ests = {}
            for m in trad:
                t0 = clock()
                est = checked_estimate(m.name, m.estimate(img))
                est = est / np.linalg.norm(est)
                t["methods"] += clock() - t0
                ests[m.name] = est
                t0 = clock()
                old_vals[m.name] = (float(recovery_angular_error(est, truth)), float(reproduction_angular_error(est, truth)),
                                    float(delta_e_corrected(img, est, truth, reference_lab=ref)))
                t["metrics"] += clock() - t0
            old = dict(t)
            # new path: the reader (derived image), shared per-image work
            t = {"read": 0.0, "reference": 0.0, "methods": old["methods"], "metrics": 0.0}
            bm._READERS.clear()
            t0 = clock()
            img2, can2 = bm._load(str(plain.resolve()), "vtk", rec)
            t["read"] += clock() - t0
            t0 = clock()
            shared = bm._SharedImage(rec, img2, can2)
            t["reference"] += clock() - t0
            for m in trad:
                t0 = clock()
                errs = shared.errors(ests[m.name])
                t["metrics"] += clock() - t0
                worst_diff = max(worst_diff, max(abs(a - b) for a, b in zip(old_vals[m.name], errs.values())))
            per_image.append({"variant": e.variant, "noisy": e.noisy,
                              "old": {k: round(v, 4) for k, v in old.items()} | {"total": round(sum(old.values()), 4)},
                              "new": {k: round(v, 4) for k, v in t.items()} | {"total": round(sum(t.values()), 4)}})
        report["benchmark_per_image"] = per_image
        report["benchmark_old_total_s"] = stats([p["old"]["total"] for p in per_image])
        report["benchmark_new_total_s"] = stats([p["new"]["total"] for p in per_image])
        report["metric_max_abs_difference_old_vs_new"] = worst_diff
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
