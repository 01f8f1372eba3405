"""Issue 11's measurement: scene statistics of a generated dataset and its benchmark beside Table I.

Usage::

    .venv/bin/python bench/bench_scene_stats.py [--scenes 200] [--seed 777] [--resolution 700x482]
        [--generator-version V] [--variants-per-scene 5] [--workers 2] [--skip-ciede2000]
        [--work DIR] [--reuse] [--out docs/scene_statistics.md] [--json OUT.json]

Steps (each timed, wall clock): ``ccnord generate`` (default generator version unless
``--generator-version``), ``ccnord render --backend vtk`` (relight strategy; only the variants the
benchmark uses), ``ccnord stats`` on the canonical renders (the scene-statistics targets), then the 11
traditional methods on ``K`` test images per scene, compared with the paper's Table I (angular error
mean / median): Spearman correlation of the ranking by median error (target >= 0.7) and each method's
median / Table I's median (target within 2x, i.e. in [0.5, 2]).

Variant choice (``--variants-per-scene K``, default 5; 25 or more: every test variant): per scene,
``n_off(i) = floor((i + 1) K 7 / 25) - floor(i K 7 / 25)`` off-CTC variants and ``K - n_off(i)`` cluster
variants, so over the scenes the proportion is 18:7 as near as whole numbers allow; which ones is drawn
without replacement by ``rng_for(seed, i, "bench:scene_stats:variants")`` (deterministic).  Clean and
noisy images come as the chosen variants' noise assignment has them.

The benchmark is the project's own (:func:`ccnord_usd.constancy.benchmark.run_benchmark`) on a
ground-truth file that lists only the chosen images (``WORK/bench_subset``).  With ``--skip-ciede2000``
the bench calls the same registry estimators and
:func:`ccnord_usd.constancy.metrics.recovery_angular_error` itself and skips the CIEDE2000 metric (the
angular error is what the targets need; about 3x faster).  Cost of the methods on this 2-core
machine at 700x482: about 3.9 s per image for the 11 together (WGE 1.2 s, GI 0.7 s, MSGP 0.55 s), so
200 scenes x 5 variants take about 30 min with 2 workers on an idle machine; ``--variants-per-scene 3``
about 20 min.  The column "s / image" is the median of each method's seconds per image (one thread).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _machine import machine_info  # bench/ is on sys.path when a bench script runs

REPO = Path(__file__).resolve().parent.parent

#: The 11 traditional methods, in Table I's order (registry names).
TRADITIONAL = (
    "gray_world", "shades_of_gray", "gray_edge_1", "gray_edge_2", "weighted_gray_edge",
    "msgp", "grayness_index", "lsrs", "docc", "pca", "bb_cc",
)
#: Table I of the paper (Ulucan, Ulucan & Ebner, CC-NORD): recovery angular error (degrees), mean and median.
TABLE1_ANGULAR_ERROR: dict[str, tuple[float, float]] = {
    "gray_world": (6.831, 5.517),
    "shades_of_gray": (4.843, 3.889),
    "gray_edge_1": (5.159, 4.231),
    "gray_edge_2": (4.656, 3.433),
    "weighted_gray_edge": (4.737, 2.275),
    "msgp": (4.123, 1.269),
    "grayness_index": (4.032, 1.293),
    "lsrs": (4.567, 3.567),
    "docc": (5.796, 2.070),
    "pca": (7.401, 4.860),
    "bb_cc": (4.548, 3.322),
}
N_CLUSTER, N_OFFCTC = 18, 7


def average_ranks(values) -> np.ndarray:
    """Ranks 1..n of ``values`` (ties get the mean of their ranks)."""
    v = np.asarray(values, dtype=np.float64)
    order = np.argsort(v, kind="stable")
    ranks = np.empty(len(v))
    i = 0
    while i < len(v):
        j = i
        while j + 1 < len(v) and v[order[j + 1]] == v[order[i]]:
            j += 1
        ranks[order[i:j + 1]] = (i + j) / 2.0 + 1.0
        i = j + 1
    return ranks


def spearman(a, b) -> float:
    """Spearman's rank correlation: Pearson's correlation of the average ranks (NaN if a ranking is constant)."""
    ra, rb = average_ranks(a), average_ranks(b)
    ra, rb = ra - ra.mean(), rb - rb.mean()
    den = math.sqrt(float((ra * ra).sum()) * float((rb * rb).sum()))
    return float((ra * rb).sum() / den) if den > 0 else math.nan


def offctc_count(i: int, k: int) -> int:
    """Off-CTC variants of scene ``i`` when each scene gets ``k`` (cumulative 18:7 apportionment)."""
    k = min(k, N_CLUSTER + N_OFFCTC)
    total = N_CLUSTER + N_OFFCTC
    return min(N_OFFCTC, (i + 1) * k * N_OFFCTC // total - i * k * N_OFFCTC // total)


def choose_variants(seed: int, index: int, k: int) -> list[str]:
    """The ``k`` test variants of scene ``index`` (sorted), as the module docstring says."""
    from ccnord_usd.rng import rng_for

    cluster = [f"cluster_{j:02d}" for j in range(N_CLUSTER)]
    offctc = [f"offctc_{j:02d}" for j in range(N_OFFCTC)]
    if k >= N_CLUSTER + N_OFFCTC:
        return cluster + offctc
    n_off = offctc_count(index, k)
    n_cl = min(k - n_off, N_CLUSTER)
    g = rng_for(seed, index, "bench:scene_stats:variants")
    chosen = list(g.choice(cluster, size=n_cl, replace=False)) + list(g.choice(offctc, size=n_off, replace=False))
    return sorted(str(c) for c in chosen)


def _ccnord(*args: str) -> None:
    from ccnord_usd.cli import main

    print("$ ccnord " + " ".join(args), file=sys.stderr, flush=True)
    rc = main(list(args))
    if rc != 0:
        raise SystemExit(f"ccnord {args[0]} failed (exit {rc})")


def _recovery_scene(job: tuple[str, list[tuple[str, str, str, tuple[float, float, float]]], tuple[str, ...]]) -> list[dict[str, float]]:
    """Per image of one scene: each method's recovery angular error (the --skip-ciede2000 path).

    A stored image (``file`` given) is read from its EXR file; a derived one (empty ``file``, the
    issue-9 storage model) through the dataset reader :func:`ccnord_usd.reader.open_dataset`.
    """
    from ccnord_usd.constancy.metrics import recovery_angular_error
    from ccnord_usd.constancy.registry import checked_estimate, resolve_methods
    from ccnord_usd.exr import read_exr

    dataset, images, methods = job
    specs = resolve_methods(list(methods))
    reader = None
    out = []
    for scene, variant, path, rgb in images:
        if path:
            img, _ = read_exr(path)
        else:
            if reader is None:
                from ccnord_usd.reader import open_dataset

                reader = open_dataset(dataset, backend="vtk")
            img = reader[(scene, variant)]["image"]
        row: dict = {"scene": scene, "variant": variant}
        for sp in specs:
            t0 = time.perf_counter()
            raw = sp.estimate(img)
            row["seconds:" + sp.name] = time.perf_counter() - t0
            est = checked_estimate(sp.name, raw)
            row[sp.name] = float(recovery_angular_error(est, np.asarray(rgb)))
        out.append(row)
    return out


def _render_has_materialize() -> bool:
    """Whether ``ccnord render`` stores only canonical images unless told ``--materialize`` (issue 9)."""
    from ccnord_usd.cli import build_parser

    sub = build_parser()._subparsers._group_actions[0].choices["render"]  # type: ignore[union-attr]
    return any("--materialize" in a.option_strings for a in sub._actions)


def _git_commit() -> str:
    try:
        r = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return r.stdout.strip() + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=777)
    ap.add_argument("--resolution", default="700x482")
    ap.add_argument("--generator-version", default=None, help="scene model (default: the newest)")
    ap.add_argument("--variants-per-scene", type=int, default=5, metavar="K")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--methods", default=",".join(TRADITIONAL), help="comma-separated (default: the 11 traditional)")
    ap.add_argument("--skip-ciede2000", action="store_true", help="angular error only (own loop over the registry estimators)")
    ap.add_argument("--work", type=Path, default=None, help="dataset folder (default: a temporary folder, removed)")
    ap.add_argument("--reuse", action="store_true", help="reuse a generated and rendered --work folder")
    ap.add_argument("--out", type=Path, default=None, help="also write the markdown report here")
    ap.add_argument("--json", type=Path, default=None, help="also write the numbers as JSON here")
    args = ap.parse_args()
    if args.scenes < 1 or args.variants_per_scene < 1 or args.workers < 1:
        ap.error("--scenes, --variants-per-scene and --workers must be >= 1")
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]

    tmp = None
    if args.work is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench_scene_stats_")
        work = Path(tmp.name) / "dataset"
    else:
        work = args.work
    timings: dict[str, float] = {}
    commit = _git_commit()  # at the start: the code that generated and rendered
    t_all = time.perf_counter()
    chosen = {i: choose_variants(args.seed, i, args.variants_per_scene) for i in range(args.scenes)}
    union = sorted({v for vs in chosen.values() for v in vs})
    if not (args.reuse and (work / "renders" / "vtk" / "ground_truth.csv").is_file()):
        t0 = time.perf_counter()
        gen = ["generate", str(work), "--scenes", str(args.scenes), "--seed", str(args.seed),
               "--resolution", args.resolution, "--force", "-q"]
        if args.generator_version:
            gen += ["--generator-version", args.generator_version]
        _ccnord(*gen)
        timings["generate"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        render = ["render", str(work), "--backend", "vtk", "--workers", str(args.workers),
                  "--variants", ",".join(["canonical", *union])]
        if not args.skip_ciede2000 and _render_has_materialize():
            render.append("--materialize")  # the full benchmark reads variant files
        _ccnord(*render)
        timings["render"] = time.perf_counter() - t0
    manifest = json.loads((work / "manifest.json").read_text())
    generator_version = manifest.get("spec", {}).get("generator_version", manifest.get("generator", {}).get("version"))

    from ccnord_usd.report.dataset_stats import dataset_stats, summary_text

    t0 = time.perf_counter()
    st = dataset_stats(work, backend="vtk", quiet=True, write=True)
    timings["stats"] = time.perf_counter() - t0

    # The chosen test images, from the render's ground truth.
    render_dir = work / "renders" / "vtk"
    with open(render_dir / "ground_truth.csv", newline="") as fh:
        gt = list(csv.DictReader(fh))
    names = [s["name"] for s in manifest["scenes"]]
    wanted = {(names[i], v) for i, vs in chosen.items() if i < len(names) for v in vs}
    rows = [r for r in gt if r["variant"] == "canonical" or (r["scene"], r["variant"]) in wanted]
    for r in rows:
        if r["file"]:
            r["file"] = str((work / r["file"]).resolve() if (work / r["file"]).is_file() else (render_dir / r["file"]).resolve())
    tests = [r for r in rows if r["variant"] != "canonical"]
    n_noisy = sum(1 for r in tests if float(r["noise_variance"]) > 0)
    n_off = sum(1 for r in tests if r["variant"].startswith("offctc"))

    t0 = time.perf_counter()
    errors: dict[str, list[float]] = {m: [] for m in methods}
    seconds: dict[str, list[float]] = {m: [] for m in methods}
    per_image: list[dict] = []  # --skip-ciede2000: each test image's errors (scene, variant, method -> degrees)
    if args.skip_ciede2000:
        from ccnord_usd.progress import progress
        from ccnord_usd.render.executor import make_executor

        by_scene: dict[str, list[tuple[str, tuple[float, float, float]]]] = {}
        for r in sorted(tests, key=lambda r: (r["scene"], r["variant"])):
            by_scene.setdefault(r["scene"], []).append(
                (r["scene"], r["variant"], r["file"], (float(r["r"]), float(r["g"]), float(r["b"]))))
        jobs = [(str(work), imgs, tuple(methods)) for imgs in by_scene.values()]
        results: list[list[dict[str, float]] | None] = [None] * len(jobs)
        with make_executor(args.workers) as ex:
            for j, out in progress(ex.map_unordered(_recovery_scene, jobs), total=len(jobs), desc="methods"):
                results[j] = out
        for out in results:
            for row in out or []:
                per_image.append({"scene": row["scene"], "variant": row["variant"], **{m: row[m] for m in methods}})
                for m in methods:
                    errors[m].append(row[m])
                    seconds[m].append(row["seconds:" + m])
        benchmark_note = "registry estimators + recovery_angular_error (--skip-ciede2000)"
    else:
        from ccnord_usd.constancy.benchmark import GROUND_TRUTH_COLUMNS, run_benchmark

        sub = work.parent / (work.name + "_bench_subset")
        (sub / "renders" / "vtk").mkdir(parents=True, exist_ok=True)
        with open(sub / "renders" / "vtk" / "ground_truth.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(GROUND_TRUTH_COLUMNS), extrasaction="ignore", lineterminator="\n")
            w.writeheader()
            w.writerows(rows)
        res = run_benchmark(sub, backend="vtk", methods=methods, quiet=False, write=True, workers=args.workers)
        for mr in res.methods:
            errors[mr.spec.name] = list(mr.errors["recovery"])
            seconds[mr.spec.name] = list(mr.seconds)
        benchmark_note = f"ccnord_usd.constancy.benchmark.run_benchmark (all metrics; reports in {sub / 'reports'})"
    timings["benchmark"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_all

    from ccnord_usd.constancy.registry import BUILTIN_METHODS

    table = []
    for m in methods:
        e = np.asarray(errors[m], dtype=np.float64)
        paper = TABLE1_ANGULAR_ERROR.get(m)
        ratio = float(np.median(e)) / paper[1] if paper else math.nan
        label = BUILTIN_METHODS[m].label if m in BUILTIN_METHODS else m
        table.append({"method": m, "label": label, "mean": float(e.mean()), "median": float(np.median(e)),
                      "table1_mean": paper[0] if paper else math.nan, "table1_median": paper[1] if paper else math.nan,
                      "median_ratio": ratio, "within_2x": bool(paper and 0.5 <= ratio <= 2.0),
                      "seconds_per_image": float(np.median(seconds[m])) if seconds[m] else math.nan})
    paired = [t for t in table if math.isfinite(t["table1_median"])]
    rho = spearman([t["median"] for t in paired], [t["table1_median"] for t in paired]) if len(paired) > 1 else math.nan

    mach = machine_info()
    lines = [
        f"## Scene statistics and Table I: {args.scenes} scenes, seed {args.seed}, {args.resolution}, generator {generator_version}",
        "",
        f"Commit {commit}; machine: {mach['cpu']}, {mach['cores']} cores, load {mach['load_average_1_5_15']}; "
        f"workers {args.workers}.",
        "",
        "### Canonical renders (`ccnord stats`)",
        "",
        "| target | rule | value | result |",
        "| --- | --- | ---: | --- |",
    ]
    for t in st.targets:
        v = t.value
        vs = f"{v[0]:.4g} .. {v[1]:.4g}" if isinstance(v, tuple) else f"{v:.4g}"
        lines.append(f"| {t.name} | {t.rule} | {vs} | {'pass' if t.passed else 'FAIL'} |")
    s = st.summary
    lines += [
        "",
        f"Per image, median (p5 .. p95): median luminance {s['y_p50']['median']:.3f} ({s['y_p50']['p5']:.3f} .. "
        f"{s['y_p50']['p95']:.3f}); p99 luminance {s['y_p99']['median']:.3f} ({s['y_p99']['p5']:.3f} .. {s['y_p99']['p95']:.3f}); "
        f"black {s['black_fraction']['median']:.4f} ({s['black_fraction']['p5']:.4f} .. {s['black_fraction']['p95']:.4f}); "
        f"chroma spread {s['chroma_spread']['median']:.3f}; near-neutral {s['neutral_fraction']['median']:.3f} "
        f"({s['neutral_fraction']['p5']:.3f} .. {s['neutral_fraction']['p95']:.3f}).",
        "",
        f"### Benchmark beside Table I ({len(tests)} test images: {len(tests) - n_off} cluster, {n_off} off-CTC, "
        f"{n_noisy} noisy; {args.variants_per_scene} per scene)",
        "",
        "| method | AE mean | AE median | Table I mean | Table I median | median / Table I | within 2x | s / image |",
        "| --- | ---: | ---: | ---: | ---: | ---: | --- | ---: |",
    ]
    for t in table:
        lines.append(f"| {t['label']} | {t['mean']:.3f} | {t['median']:.3f} | {t['table1_mean']:.3f} | "
                     f"{t['table1_median']:.3f} | {t['median_ratio']:.2f} | {'yes' if t['within_2x'] else 'NO'} | "
                     f"{t['seconds_per_image']:.3f} |")
    n_within = sum(t["within_2x"] for t in paired)
    lines += [
        "",
        f"Spearman correlation of the ranking by median AE with Table I's: **{rho:.3f}** (target >= 0.7: "
        f"{'pass' if rho >= 0.7 else 'FAIL'}); within 2x of Table I's median: {n_within}/{len(paired)} "
        f"({'pass' if n_within == len(paired) else 'FAIL'}).",
        "",
        f"Benchmark: {benchmark_note}. Elapsed (s): "
        + ", ".join(f"{k} {v:.1f}" for k, v in timings.items()) + ".",
        "",
    ]
    report = "\n".join(lines)
    print(report)
    print(summary_text(st), file=sys.stderr)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(report)
    if args.json:
        args.json.write_text(json.dumps({
            "scenes": args.scenes, "seed": args.seed, "resolution": args.resolution,
            "generator_version": generator_version, "commit": commit, "machine": mach,
            "variants_per_scene": args.variants_per_scene, "test_images": len(tests),
            "stats_targets": [t.as_dict() for t in st.targets], "stats_summary": st.summary,
            "methods": table, "spearman": rho, "timings_s": timings, "per_image": per_image,
        }, indent=2))
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
