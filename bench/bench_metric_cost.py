"""The benchmark's cost per full-size image and the float32 CIEDE2000's accuracy (issue 9, item 5).

Generates and renders one scene at 1400x965 (VTK; or takes ``--dataset DIR``, rendered), picks
``--images`` test images (clean, noisy, off-CTC first), runs the 11 traditional methods once
per image, then, ``--repeat`` times, the per-image metric work of every method in three ways:

* ``current``: ``ccnord_usd.constancy.benchmark._SharedImage`` (what ``ccnord benchmark`` does;
  the scene's counted-pixel mask computed once per scene, timed apart as ``counted_pixels_per_scene_s``):
  ``metrics.reference_for`` once, then ``metrics.delta_e_from_reference`` per method (correction,
  exposure and RGB -> XYZ folded into one matrix; CIELAB + CIEDE2000 fused, float32);
* ``float64``: the same fused path in float64 (``dtype=np.float64``);
* ``former``: the code before this change, written out here: counted pixels in float64,
  ``pixels / estimate``, mean luminance, ``linear_rec709_to_lab``, ``delta_e_ciede2000`` per method.

Reports per image CPU seconds (``time.process_time``: less disturbed by other processes on the
shared machine; BLAS single-threaded, so one core's seconds) of the read, each path's reference
and metrics, the methods, and the totals ``read + reference + methods + metrics`` (current and
former), median / min / max over the repeats and images; and the accuracy of float32: the
largest |current - float64| and |current - former| of the mean ΔE00 over all methods and images,
and the largest per-pixel |float32 - float64| ΔE00.

``--baseline REV`` (a git revision, e.g. ``HEAD~3``) also runs that revision's code on the same
images in the same process, interleaved with today's (its package extracted with ``git archive``
and imported under another name): its methods one after another with no shared work, its
reference and its metrics, against today's benchmark path (:func:`shared_image_work` around the
methods, ``_SharedImage`` for the metrics).  Reported: per image and total, CPU seconds of both,
their ratio, and the largest angle between the two codes' estimates per method.  Ratios measured
in one process are what to compare on a loaded machine (absolute CPU seconds rise with the load).
Both codes run under this process's allocator; each path's system CPU and minor page faults are
reported too.

``--allocator keep`` (default) calls :func:`ccnord_usd.constancy._memory.keep_freed_memory` first,
as every ``ccnord benchmark`` scene job does; ``--allocator default`` leaves glibc's own rule.  In
one process the two codes' page faults depend on each other's allocations (which one finds the
heap trimmed), so the allocator's effect and the before/after comparison are measured in fresh
processes: ``--processes ROUNDS`` runs child processes one after another, ROUNDS times -- with
``--baseline REV``, that revision's code under glibc's rule (as it ran), then today's code under
glibc's rule and with ``keep_freed_memory`` (as ``ccnord benchmark`` runs now) -- each timing read +
reference + methods + metrics per image ``--repeat`` times, and reports their medians and ratios.

Usage: ``.venv/bin/python bench/bench_metric_cost.py [--repeat 3] [--images 3] [--dataset DIR] [--baseline REV]
[--allocator keep|default] [--processes ROUNDS]``
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine_info  # noqa: E402

clock = time.process_time


def stats(xs: list[float]) -> dict[str, float]:
    return {"median": round(statistics.median(xs), 4), "min": round(min(xs), 4), "max": round(max(xs), 4)}


def usage(fn) -> tuple[float, float, int]:
    """``fn()``'s CPU seconds (user + system, :data:`clock`), system seconds and minor page faults."""
    import resource

    r0, t0 = resource.getrusage(resource.RUSAGE_SELF), clock()
    fn()
    t1, r1 = clock(), resource.getrusage(resource.RUSAGE_SELF)
    return t1 - t0, r1.ru_stime - r0.ru_stime, r1.ru_minflt - r0.ru_minflt


def former_reference(img, truth, canonical):
    """The former ``reference_for``: float64 (N, 3) Lab of the truth-corrected counted pixels."""
    from ccnord_usd.constancy.ciede2000 import linear_rec709_to_lab, rec709_luminance
    from ccnord_usd.constancy.metrics import LUMINANCE_FLOOR, floored_estimate

    flat = np.asarray(img, dtype=np.float64).reshape(-1, 3)
    gt = flat / floored_estimate(truth)
    refimg = np.asarray(canonical, dtype=np.float64).reshape(-1, 3)
    finite = np.isfinite(flat).all(axis=1) & np.isfinite(refimg).all(axis=1)
    ref_y = rec709_luminance(np.where(finite[:, None], refimg, 0.0))
    top = float(ref_y[finite].max())
    counted = finite & (ref_y > LUMINANCE_FLOOR * top) if top > 0 else finite
    idx = np.flatnonzero(counted)
    target_y = float(ref_y[idx].mean())
    gt_c = gt[idx]
    gt_c = gt_c * (target_y / float(rec709_luminance(gt_c).mean()))
    return linear_rec709_to_lab(gt_c), flat[idx], target_y


def former_delta_e(ref, est) -> float:
    from ccnord_usd.constancy.ciede2000 import delta_e_ciede2000, linear_rec709_to_lab, rec709_luminance
    from ccnord_usd.constancy.metrics import floored_estimate

    lab_ref, counted, target_y = ref
    corr = counted / floored_estimate(est)
    y = float(rec709_luminance(corr).mean())
    if y > 0:
        corr *= target_y / y
    return float(delta_e_ciede2000(linear_rec709_to_lab(corr), lab_ref).mean())


def load_baseline(rev: str, tmp: Path):
    """Revision ``rev`` of the package, importable as ``ccnord_base`` (its own modules only)."""
    import importlib
    import subprocess
    import tarfile

    repo = Path(__file__).resolve().parent.parent
    tar = tmp / "base.tar"
    with open(tar, "wb") as fh:
        subprocess.run(["git", "-C", str(repo), "archive", rev, "ccnord_usd"], check=True, stdout=fh)
    with tarfile.open(tar) as tf:
        tf.extractall(tmp / "base", filter="data")
    src = tmp / "base" / "ccnord_usd"
    dst = tmp / "base" / "ccnord_base"
    src.rename(dst)
    for f in dst.rglob("*.py"):
        f.write_text(f.read_text().replace("ccnord_usd", "ccnord_base"))
    sys.path.insert(0, str(tmp / "base"))
    return (importlib.import_module("ccnord_base.constancy.registry"),
            importlib.import_module("ccnord_base.constancy.metrics"))


def angle_deg(a, b) -> float:
    import math

    a = np.asarray(a, dtype=np.float64) / np.linalg.norm(a)
    b = np.asarray(b, dtype=np.float64) / np.linalg.norm(b)
    return math.degrees(2.0 * math.atan2(float(np.linalg.norm(a - b)), float(np.linalg.norm(a + b))))


def one_path(root_s: str, picks, trad, repeat: int, base=None) -> dict[str, list]:
    """Per image and repeat: read + reference + methods + metrics of today's code (``base`` None, as
    ``ccnord benchmark`` runs it) or of the baseline revision's (``base``: its registry and metrics modules,
    methods one after another, no shared work), as :func:`usage` measures it."""
    from ccnord_usd.constancy import benchmark as bm
    from ccnord_usd.constancy._image import shared_image_work
    from ccnord_usd.constancy.metrics import counted_pixels
    from ccnord_usd.constancy.registry import checked_estimate

    out: dict[str, list] = {"total_s": [], "user_s": [], "system_s": [], "page_faults": []}
    counted: dict[str, tuple] = {}
    for e in picks:
        rec = bm.ImageRecord(e.scene, e.variant, e.file, e.rgb, e.noise_variance, e.noise_seed, e.setup)
        truth = np.asarray(e.rgb)

        def run() -> None:
            bm._READERS.clear()
            img, can = bm._load(root_s, "vtk", rec)
            img.setflags(write=False)
            if base is not None:
                b_reg, b_met = base
                b_ref = b_met.reference_for(img, truth, can)
                for m in trad:
                    est = b_reg.checked_estimate(m.name, b_reg.BUILTIN_METHODS[m.name].estimate(img))
                    est = est / np.linalg.norm(est)
                    b_met.recovery_angular_error(est, truth), b_met.reproduction_angular_error(est, truth)
                    b_met.delta_e_from_reference(b_ref, est)
                return
            if e.scene not in counted:  # once per scene, as ccnord benchmark does
                counted[e.scene] = counted_pixels(can)
            shared = bm._SharedImage(rec, img, can, counted[e.scene])
            work = shared_image_work(img)
            for m in trad:
                with work:
                    est = checked_estimate(m.name, m.estimate(img))
                shared.errors(est / np.linalg.norm(est))

        for _ in range(repeat):
            t, sys_s, faults = usage(run)
            out["total_s"].append(t)
            out["user_s"].append(t - sys_s)
            out["system_s"].append(sys_s)
            out["page_faults"].append(faults)
    return out


def processes(root_s: str, args) -> dict[str, object]:
    """``--processes ROUNDS``: per-image totals of fresh child processes, one configuration after another,
    ROUNDS times: today's code with glibc's own allocator rule and with keep_freed_memory (as ccnord
    benchmark runs), and, with ``--baseline``, that revision's code with glibc's rule (as it ran)."""
    import subprocess

    configs = [("today", "default"), ("today", "keep")]
    if args.baseline:
        configs.insert(0, ("baseline", "default"))
    runs: dict[str, dict[str, list]] = {f"{c}_{a}": {"total_s": [], "user_s": [], "system_s": [], "page_faults": []}
                                        for c, a in configs}
    for _ in range(args.processes):
        for code, alloc in configs:
            cmd = [sys.executable, str(Path(__file__).resolve()), "--dataset", root_s, "--images", str(args.images),
                   "--repeat", str(args.repeat), "--allocator", alloc, "--child", code]
            if code == "baseline":
                cmd += ["--baseline", args.baseline]
            child = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
            for k, v in child.items():
                runs[f"{code}_{alloc}"][k].extend(v)
    out: dict[str, object] = {"rounds": args.processes, "baseline": args.baseline}
    med, umed = {}, {}
    for key, r in runs.items():
        out[key] = {k: stats(v) for k, v in r.items()}
        med[key] = statistics.median(r["total_s"])
        umed[key] = statistics.median(r["user_s"])
    pairs = [("today_keep", "today_default")]
    if args.baseline:
        pairs += [("today_default", "baseline_default"), ("today_keep", "baseline_default")]
    for a, b in pairs:  # CPU (user + system) and user CPU alone (system CPU: mostly page faults, whose cost varies)
        out[f"ratio_{a}_over_{b}"] = round(med[a] / med[b], 4)
        out[f"user_ratio_{a}_over_{b}"] = round(umed[a] / umed[b], 4)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--images", type=int, default=3)
    ap.add_argument("--resolution", default="1400x965")
    ap.add_argument("--seed", type=int, default=20)
    ap.add_argument("--dataset", type=Path, default=None, help="a rendered dataset (default: make one in a temp folder)")
    ap.add_argument("--baseline", default=None, help="a git revision whose code runs beside today's (see above)")
    ap.add_argument("--allocator", choices=("keep", "default"), default="keep",
                    help="keep: keep_freed_memory() as ccnord benchmark does (default); default: glibc's own rule")
    ap.add_argument("--processes", type=int, default=0, metavar="ROUNDS",
                    help="only the per-image totals, in fresh child processes (see above), ROUNDS times")
    ap.add_argument("--child", choices=("today", "baseline"), default=None, help=argparse.SUPPRESS)  # of --processes
    args = ap.parse_args()

    import ccnord_usd
    from ccnord_usd.constancy import benchmark as bm
    from ccnord_usd.constancy._image import shared_image_work
    from ccnord_usd.constancy._memory import keep_freed_memory
    from ccnord_usd.constancy.ciede2000 import _ciede2000_planes, lab_planes
    from ccnord_usd.constancy.metrics import (
        _correction_matrix,
        counted_pixels,
        delta_e_from_reference,
        floored_estimate,
        reference_for,
    )
    from ccnord_usd.constancy.registry import BUILTIN_METHODS, checked_estimate

    report: dict[str, object] = {"machine": machine_info(), "repeat": args.repeat, "clock": "process_time"}
    report["allocator"] = args.allocator
    if args.allocator == "keep":
        keep_freed_memory()  # as each ccnord benchmark scene job does
    with tempfile.TemporaryDirectory(prefix="bench-metric-") as tmp:
        base = load_baseline(args.baseline, Path(tmp)) if args.baseline and not args.processes else None
        root = args.dataset
        if root is None:
            from ccnord_usd.dataset import generate_dataset
            from ccnord_usd.render.pipeline import render_dataset
            from ccnord_usd.spec import spec_from_recipe

            w, h = (int(v) for v in args.resolution.split("x"))
            root = Path(tmp) / "ds"
            generate_dataset(root, spec_from_recipe(args.seed, 1, resolution=(w, h)), quiet=True)
            render_dataset(root, workers=1, quiet=True)
        root_s = str(Path(root).resolve())
        ds = ccnord_usd.open_dataset(root_s)
        entries = [e for e in ds.entries if e.variant != "canonical"]
        picks = [entries[0]] + [e for e in entries if e.noisy][:1] + [e for e in entries if e.family == "offctc"][:1]
        picks = (picks + [e for e in entries if e not in picks])[: args.images]
        trad = [m for m in BUILTIN_METHODS.values() if m.kind == "traditional"]
        report["methods"] = [m.name for m in trad]
        if args.child:
            print(json.dumps(one_path(root_s, picks, trad, args.repeat, base if args.child == "baseline" else None)))
            return 0
        if args.processes:
            report["processes"] = processes(root_s, args)
            report["machine_after"] = machine_info()["load_average_1_5_15"]
            print(json.dumps(report, indent=1))
            return 0
        rows, tot_cur, tot_former = [], [], []
        counted_cache: dict[str, tuple] = {}
        counted_s: list[float] = []

        def scene_counted(scene: str, can):
            """The scene's counted-pixel mask, computed once (as ccnord benchmark does; timed apart)."""
            if scene not in counted_cache:
                t = clock()
                counted_cache[scene] = counted_pixels(can)
                counted_s.append(clock() - t)
            return counted_cache[scene]

        cmp_rows, cmp_angle = [], {m.name: 0.0 for m in trad}
        cmp: dict[str, list[tuple[float, float, int]]] = {"baseline": [], "today": []}
        worst64 = worst_former = worst_pixel = 0.0
        for e in picks:
            rec = bm.ImageRecord(e.scene, e.variant, e.file, e.rgb, e.noise_variance, e.noise_seed, e.setup)
            truth = np.asarray(e.rgb)
            bm._READERS.clear()
            t0 = clock()
            img, can = bm._load(root_s, "vtk", rec)
            t_read = clock() - t0
            img.setflags(write=False)
            if base is not None:  # the baseline revision beside today's code, interleaved
                b_reg, b_met = base
                b_trad = {m.name: m for m in b_reg.BUILTIN_METHODS.values() if m.kind == "traditional"}
                b_ests: dict[str, np.ndarray] = {}
                new_est: dict[str, np.ndarray] = {}

                def run_baseline() -> None:
                    b_ref = b_met.reference_for(img, truth, can)
                    for m in trad:
                        est = b_reg.checked_estimate(m.name, b_trad[m.name].estimate(img))
                        est = est / np.linalg.norm(est)
                        b_met.recovery_angular_error(est, truth), b_met.reproduction_angular_error(est, truth)
                        b_met.delta_e_from_reference(b_ref, est)
                        b_ests[m.name] = est

                def run_today() -> None:
                    shared = bm._SharedImage(rec, img, can, scene_counted(e.scene, can))
                    work = shared_image_work(img)
                    for m in trad:
                        with work:
                            est = checked_estimate(m.name, m.estimate(img))
                        new_est[m.name] = est = est / np.linalg.norm(est)
                        shared.errors(est)

                for _ in range(args.repeat):  # both codes under this process's allocator (--allocator)
                    u_base = usage(run_baseline)
                    u_new = usage(run_today)
                    for key, u in (("baseline", u_base), ("today", u_new)):
                        cmp[key].append((t_read + u[0], u[1], u[2]))
                for m in trad:  # the two codes' estimates (the last repeat's; they do not change)
                    cmp_angle[m.name] = max(cmp_angle[m.name], angle_deg(b_ests[m.name], new_est[m.name]))
                cmp_rows.append({"variant": e.variant, "baseline_s": round(t_read + u_base[0], 4),
                                 "today_s": round(t_read + u_new[0], 4)})
            ests, t_methods = {}, 0.0
            work = shared_image_work(img)  # as ccnord benchmark does
            for m in trad:
                t0 = clock()
                with work:
                    est = checked_estimate(m.name, m.estimate(img))
                t_methods += clock() - t0
                ests[m.name] = est / np.linalg.norm(est)
            t = {k: [] for k in ("reference", "metrics", "reference_float64", "metrics_float64",
                                 "reference_former", "metrics_former")}
            for _ in range(args.repeat):
                t0 = clock()
                shared = bm._SharedImage(rec, img, can, scene_counted(e.scene, can))
                t1 = clock()
                cur = {k: shared.errors(v)["ciede2000"] for k, v in ests.items()}
                t2 = clock()
                r64 = reference_for(img, truth, can, dtype=np.float64)
                t3 = clock()
                f64 = {k: delta_e_from_reference(r64, v) for k, v in ests.items()}
                t4 = clock()
                rf = former_reference(img, truth, can)
                t5 = clock()
                old = {k: former_delta_e(rf, v) for k, v in ests.items()}
                t6 = clock()
                for k, v in zip(t, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5)):
                    t[k].append(v)
                # the benchmark's own per-image total: read + reference + methods + metrics (angular errors included)
                tot_cur.append(t_read + (t1 - t0) + t_methods + (t2 - t1))
                tot_former.append(t_read + (t5 - t4) + t_methods + (t6 - t5))
            worst64 = max(worst64, max(abs(cur[k] - f64[k]) for k in cur))
            worst_former = max(worst_former, max(abs(cur[k] - old[k]) for k in cur))
            ref32 = shared.ref
            for k, v in ests.items():  # per-pixel float32 vs float64 (same definition)
                m32, _ = _correction_matrix(ref32.channel_mean, floored_estimate(v), ref32.target_y)
                d32 = _ciede2000_planes(lab_planes(ref32.pixels, m32), ref32.lab, 1.0, 1.0, 1.0)
                d64 = _ciede2000_planes(lab_planes(r64.pixels, m32, dtype=np.float64), r64.lab, 1.0, 1.0, 1.0)
                worst_pixel = max(worst_pixel, float(np.abs(d32.astype(np.float64) - d64).max()))
            rows.append({"variant": e.variant, "noisy": e.noisy, "counted_pixels": int(len(shared.ref.idx)),
                         "read_s": round(t_read, 4), "methods_s": round(t_methods, 4),
                         "distinct_estimates": len({v.tobytes() for v in ests.values()}),
                         **{k + "_s": stats(v) for k, v in t.items()}})
        report["per_image"] = rows
        report["counted_pixels_per_scene_s"] = stats(counted_s) if counted_s else None  # shared by its 25 test images
        if base is not None:
            med = {k: statistics.median(x[0] for x in v) for k, v in cmp.items()}
            report["baseline"] = {
                "revision": args.baseline,
                "per_image_last_repeat": cmp_rows,
                **{f"total_per_image_{k}_s": stats([x[0] for x in v]) for k, v in cmp.items()},
                **{f"system_cpu_per_image_{k}_s": stats([x[1] for x in v]) for k, v in cmp.items()},
                **{f"page_faults_per_image_{k}": stats([x[2] for x in v]) for k, v in cmp.items()},
                "ratio_today_over_baseline": round(med["today"] / med["baseline"], 4),
                "max_angle_deg_today_vs_baseline": {k: float(f"{v:.3g}") for k, v in cmp_angle.items()},
            }
        report["total_per_image_current_s"] = stats(tot_cur)
        report["total_per_image_former_s"] = stats(tot_former)
        report["max_abs_mean_de00_current_vs_float64"] = worst64
        report["max_abs_mean_de00_current_vs_former"] = worst_former
        report["max_abs_pixel_de00_float32_vs_float64"] = worst_pixel
        report["machine_after"] = machine_info()["load_average_1_5_15"]
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
