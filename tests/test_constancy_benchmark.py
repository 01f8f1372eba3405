"""``ccnord benchmark`` on small datasets of real EXR files: reports, determinism, plug-ins, errors."""

from __future__ import annotations

import csv
import json
import math
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.constancy.benchmark import CSV_COLUMNS, SUBSETS, run_benchmark
from ccnord_usd.constancy.registry import DEFAULT_METHODS, resolve_method, resolve_methods
from ccnord_usd.errors import InputError
from ccnord_usd.exr import write_exr
from tests.conftest import run_ccnord
from tests.test_constancy_scenes import mondrian, rng

VARIANTS = ("cluster_00", "cluster_04", "cluster_09", "cluster_17", "offctc_00", "offctc_06")


def write_synthetic_dataset(root: Path, scenes: int = 3, h: int = 40, w: int = 56) -> Path:
    """A dataset folder in the render pipeline's layout: canonical Mondrian x light (+ noise), real EXR files."""
    rd = root / "renders" / "vtk"
    rows = [["scene", "variant", "file", "r", "g", "b", "noise_variance", "noise_seed"]]
    for s in range(scenes):
        scene = f"scene_{s:05d}"
        can = mondrian(h, w, 8, purpose=f"bench:{s}") * np.linspace(0.5, 1.0, w)[None, :, None]
        can[: h // 4, : w // 4] = 0.0  # an unlit corner
        write_exr(rd / scene / "canonical.exr", can)
        rows.append([scene, "canonical", f"renders/vtk/{scene}/canonical.exr", "1.0", "1.0", "1.0", "0", ""])
        g = rng(f"bench-lights:{s}")
        for v in VARIANTS:
            light = g.uniform(0.15, 1.0, 3)
            light /= light.max()
            noisy = v in ("cluster_04", "offctc_06")
            img = can * light
            var = 1e-4 if noisy else 0.0
            if noisy:
                img = img + rng(f"noise:{s}:{v}").normal(0, math.sqrt(var), img.shape)
            write_exr(rd / scene / f"{v}.exr", img)
            rows.append([scene, v, f"renders/vtk/{scene}/{v}.exr", *(repr(float(x)) for x in light), repr(var), "7" if noisy else ""])
    with open(rd / "ground_truth.csv", "w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    return root


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    return write_synthetic_dataset(tmp_path_factory.mktemp("bench") / "ds")


def _read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_cli_benchmark_writes_three_reports_with_finite_numbers(dataset):
    r = run_ccnord("benchmark", str(dataset), "--backend", "vtk", "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["images"] == 3 * len(VARIANTS)
    assert summary["methods"] == list(DEFAULT_METHODS)
    reports = dataset / "reports"
    rows = _read_csv(reports / "benchmark.csv")
    assert tuple(rows[0].keys()) == CSV_COLUMNS
    for row in rows:
        for c in ("mean", "median", "trimean", "best25", "worst25", "runtime_s"):
            assert math.isfinite(float(row[c])), row
        assert float(row["best25"]) <= float(row["median"]) <= float(row["worst25"]) + 1e-9
    got = {(row["method"], row["metric"], row["subset"]) for row in rows}
    for m in DEFAULT_METHODS:
        for metric in ("recovery", "reproduction", "ciede2000"):
            for subset in SUBSETS:
                assert (m, metric, subset) in got
    md = (reports / "benchmark.md").read_text()
    assert "| GW |" in md and "| LCH-Ridge |" in md and "Off-CTC" in md
    png = (reports / "error_vs_runtime.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    per_image = _read_csv(reports / "per_image.csv")
    assert len(per_image) == len(DEFAULT_METHODS) * 3 * len(VARIANTS)
    assert not list(reports.glob(".tmp-*"))


def test_exact_methods_on_scaled_canonical_images(dataset):
    # Images are canonical x light: an estimator that returns the true light scores 0 everywhere,
    # and the clean subset of Gray World equals Gray World's own definition.
    res = run_benchmark(dataset, methods="gray_world,shades_of_gray", write=False)
    gw = res.methods[0]
    assert len(gw.errors["recovery"]) == 3 * len(VARIANTS)
    clean = [i for i, rec in enumerate(res.images) if not rec.noisy]
    from ccnord_usd.constancy.methods import gray_world
    from ccnord_usd.constancy.metrics import recovery_angular_error
    from ccnord_usd.exr import read_exr

    for i in clean[:3]:
        rec = res.images[i]
        img, _ = read_exr(rec.path)
        assert gw.errors["recovery"][i] == pytest.approx(float(recovery_angular_error(gray_world(img), np.array(rec.rgb))), abs=1e-12)


def test_same_inputs_give_the_same_numbers(dataset, tmp_path):
    a = run_benchmark(dataset, methods="gray_edge_1,msgp,lch_ridge,lch_trees", write=False)
    b = run_benchmark(dataset, methods="gray_edge_1,msgp,lch_ridge,lch_trees", write=False)
    strip = lambda rows: [{k: v for k, v in r.items() if k != "runtime_s"} for r in rows]  # noqa: E731
    assert strip(a.rows()) == strip(b.rows())


def test_two_workers_give_the_same_numbers_as_one(dataset):
    methods = "gray_world,grayness_index,lch_ridge"
    a = run_benchmark(dataset, methods=methods, write=False, workers=1)
    b = run_benchmark(dataset, methods=methods, write=False, workers=2)
    strip = lambda rows: [{k: v for k, v in r.items() if k != "runtime_s"} for r in rows]  # noqa: E731
    assert strip(a.rows()) == strip(b.rows())
    for ma, mb in zip(a.methods, b.methods):
        assert all(np.array_equal(x, y) for x, y in zip(ma.estimates, mb.estimates))


def test_learning_baselines_are_cross_fitted_on_cluster_images(dataset):
    res = run_benchmark(dataset, methods="lch_ridge", write=False)
    mr = res.methods[0]
    assert "3-fold" in mr.note and "cluster" in mr.note
    assert all(math.isfinite(x) for x in mr.errors["recovery"])


def test_plugin_by_module_function_string(dataset):
    res = run_benchmark(dataset, methods="ccnord_usd.constancy.methods:gray_world,gray_world", write=False)
    plug, builtin = res.methods
    assert plug.spec.kind == "plugin"
    assert plug.errors["recovery"] == builtin.errors["recovery"]


def test_plugin_by_entry_point(tmp_path, monkeypatch):
    # A real installed-distribution layout on sys.path: importlib.metadata discovers its entry point.
    pkg = tmp_path / "site"
    (pkg / "my_estimators.py").parent.mkdir(parents=True)
    (pkg / "my_estimators.py").write_text(
        textwrap.dedent(
            """
            import numpy as np

            def constant(image):
                return [1.0, 0.5, 0.25]

            class Broken:
                def __call__(self, image):
                    return [float("nan"), 1.0, 1.0]

            def raises(image):
                raise RuntimeError("checkpoint not found")
            """
        )
    )
    dist = pkg / "my_estimators-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-estimators\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(
        "[ccnord_usd.estimators]\nconst_light = my_estimators:constant\nbroken = my_estimators:Broken\n"
        "raises = my_estimators:raises\n"
    )
    monkeypatch.syspath_prepend(str(pkg))
    spec = resolve_method("const_light")
    assert spec.kind == "plugin"
    assert list(spec.estimate(np.ones((2, 2, 3)))) == [1.0, 0.5, 0.25]
    ds = write_synthetic_dataset(tmp_path / "ds", scenes=1, h=16, w=16)
    res = run_benchmark(ds, methods="const_light", write=False)
    assert len(res.methods[0].errors["recovery"]) == len(VARIANTS)
    with pytest.raises(InputError, match="broken"):
        run_benchmark(ds, methods="broken", write=False)
    with pytest.raises(InputError, match="checkpoint not found"):
        run_benchmark(ds, methods="raises", write=False)
    monkeypatch.delitem(sys.modules, "my_estimators", raising=False)


def test_unknown_methods_and_bad_plugins_are_input_errors():
    with pytest.raises(InputError, match="unknown method"):
        resolve_methods("gray_world,nope")
    with pytest.raises(InputError, match="cannot import"):
        resolve_method("no_such_module_xyz:f")
    with pytest.raises(InputError, match="no attribute"):
        resolve_method("ccnord_usd.constancy.methods:nope")
    with pytest.raises(InputError):
        resolve_methods(" , ")


def test_cli_errors_are_one_line_exit_2(tmp_path, dataset):
    r = run_ccnord("benchmark", str(tmp_path / "missing"))
    assert r.returncode == 2 and "no such dataset folder" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    (tmp_path / "empty" / "renders" / "vtk").mkdir(parents=True)
    r = run_ccnord("benchmark", str(tmp_path / "empty"))
    assert r.returncode == 2 and "ground_truth.csv" in r.stderr
    r = run_ccnord("benchmark", str(dataset), "--methods", "nope")
    assert r.returncode == 2 and "unknown method" in r.stderr
    bad = tmp_path / "bad" / "renders" / "vtk"
    bad.mkdir(parents=True)
    (bad / "ground_truth.csv").write_text("scene,variant,file\nscene_00000,cluster_00,x.exr\n")
    r = run_ccnord("benchmark", str(tmp_path / "bad"))
    assert r.returncode == 2 and "missing column" in r.stderr
    assert not (tmp_path / "bad" / "reports").exists()


def test_image_with_nan_is_an_input_error(tmp_path):
    ds = write_synthetic_dataset(tmp_path / "ds", scenes=1, h=12, w=12)
    img = np.full((12, 12, 3), 0.5, np.float32)
    img[0, 0, 0] = np.nan
    write_exr(ds / "renders" / "vtk" / "scene_00000" / "cluster_00.exr", img)
    with pytest.raises(InputError, match="NaN"):
        run_benchmark(ds, methods="gray_world", write=False)


def test_list_methods():
    r = run_ccnord("benchmark", "--list-methods")
    assert r.returncode == 0 and "weighted_gray_edge" in r.stdout and "lch_trees" in r.stdout
    r = run_ccnord("benchmark")
    assert r.returncode == 2 and "DIR" in r.stderr


@pytest.mark.slow
def test_benchmark_on_a_tiny_real_rendered_dataset(tmp_path):
    d = tmp_path / "real"
    r = run_ccnord("generate", str(d), "--scenes", "2", "--seed", "5", "--resolution", "64x44", "-q")
    assert r.returncode == 0, r.stderr
    r = run_ccnord("render", str(d), "--workers", "1", "--variants", "canonical,cluster_00,cluster_07,offctc_00,offctc_05")
    assert r.returncode == 0, r.stderr
    r = run_ccnord("benchmark", str(d), "--backend", "vtk", "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["images"] == 2 * 4
    for row in summary["rows"]:
        assert all(math.isfinite(float(row[c])) for c in ("mean", "median", "worst25"))
    assert (d / "reports" / "error_vs_runtime.png").is_file()


def test_sample_is_seeded_deterministic_and_stratified(dataset):
    from ccnord_usd.constancy.benchmark import read_ground_truth, stratified_sample

    images, _ = read_ground_truth(dataset / "renders" / "vtk")
    keep, info = stratified_sample(images, 6, seed=0)
    assert stratified_sample(images, 6, seed=0)[0] == keep and len(keep) == 6 and keep == sorted(keep)
    strata = {}
    for i in keep:
        strata[images[i].stratum] = strata.get(images[i].stratum, 0) + 1
    # 18 images: cluster/clean 9, cluster/noisy 3, offctc/clean 3, offctc/noisy 3 -> 3, 1, 1, 1
    assert strata == {("-", "cluster", "clean"): 3, ("-", "cluster", "noisy"): 1, ("-", "offctc", "clean"): 1, ("-", "offctc", "noisy"): 1}
    assert info.strata[("-", "cluster", "clean")] == (3, 9)
    seeds = {tuple(stratified_sample(images, 6, seed=s)[0]) for s in range(6)}
    assert len(seeds) > 1  # the seed changes which images are drawn
    assert stratified_sample(images, 100)[0] == list(range(len(images)))
    r = run_ccnord("benchmark", str(dataset), "--methods", "gray_world", "--sample", "6", "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["images"] == 6 and summary["sample"].startswith("stratified sample of 6 of 18 test images (seed 0")
    assert "**Sample:** stratified sample of 6 of 18" in (dataset / "reports" / "benchmark.md").read_text()
    full = run_benchmark(dataset, methods="gray_world", write=False)
    part = run_benchmark(dataset, methods="gray_world", write=False, sample=6)
    by_key = {(r.scene, r.variant): i for i, r in enumerate(full.images)}
    for j, rec in enumerate(part.images):  # a sampled image scores what it scores in the full run
        assert part.methods[0].errors["ciede2000"][j] == full.methods[0].errors["ciede2000"][by_key[(rec.scene, rec.variant)]]


def test_shared_per_image_work_gives_the_numbers_of_the_metric_functions(dataset):
    from ccnord_usd.constancy.benchmark import _SharedImage, read_ground_truth
    from ccnord_usd.constancy.metrics import delta_e_corrected, recovery_angular_error, reproduction_angular_error
    from ccnord_usd.exr import read_exr

    images, canonical = read_ground_truth(dataset / "renders" / "vtk")
    g = rng("shared-estimates")
    for rec in images[:4]:
        img, _ = read_exr(rec.path)
        can, _ = read_exr(canonical[rec.scene])
        shared = _SharedImage(rec, img, can)
        for est in (g.uniform(0.05, 1.0, 3), np.array([1.0, 0.0, 0.0]), np.asarray(rec.rgb)):
            got = shared.errors(est)
            assert got["ciede2000"] == delta_e_corrected(img, est, np.asarray(rec.rgb), can)
            assert got["recovery"] == float(recovery_angular_error(est, np.asarray(rec.rgb)))
            assert got["reproduction"] == float(reproduction_angular_error(est, np.asarray(rec.rgb)))
            assert shared.errors(est) == got  # the memoised value


def test_benchmark_of_derived_images_equals_benchmark_of_materialized_files(tmp_path):
    from ccnord_usd.render.pipeline import render_dataset
    from render_backends.base import RenderOptions
    from tests.test_render_pipeline import make_dataset

    opts = RenderOptions(supersampling=1, resolution=(40, 28))
    plain = make_dataset(tmp_path / "plain", 2)
    mat = make_dataset(tmp_path / "mat", 2)
    render_dataset(plain, options=opts, workers=1, quiet=True)
    render_dataset(mat, options=opts, workers=1, quiet=True, materialize=True)
    assert not (plain / "renders" / "vtk" / "scene_00000" / "cluster_01.exr").exists()
    methods = "gray_world,gray_edge_1,lch_ridge"
    a = run_benchmark(plain, methods=methods, write=False)
    b = run_benchmark(mat, methods=methods, write=False)
    strip = lambda rows: [{k: v for k, v in r.items() if k != "runtime_s"} for r in rows]  # noqa: E731
    assert len(a.images) == 6 and strip(a.rows()) == strip(b.rows())


def _angle(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return math.degrees(math.acos(max(-1.0, min(1.0, float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))))))


def _stats(e: list[float]) -> dict[str, float]:
    """Mean, median, Tukey trimean, best/worst 25 % means (quartiles by linear interpolation), by hand."""
    x = np.sort(np.asarray(e, float))
    q1, q2, q3 = np.quantile(x, [0.25, 0.5, 0.75])
    return {"mean": x.mean(), "median": q2, "trimean": (q1 + 2 * q2 + q3) / 4,
            "best25": x[x <= q1].mean(), "worst25": x[x >= q3].mean()}


def test_every_column_and_subset_of_benchmark_csv_by_hand(dataset, tmp_path):
    """benchmark.csv recomputed from the files (issue 16): Gray World's estimate per image, the recovery
    angle to the truth, the reproduction angle of truth / estimate to white (arguments in that order),
    CIEDE2000 of the estimate-corrected image against the truth-corrected one (not the truth against
    itself), and the subsets from the ground truth's variant names and noise variances."""
    from ccnord_usd.constancy.methods import gray_world
    from ccnord_usd.constancy.metrics import delta_e_corrected
    from ccnord_usd.exr import read_exr

    import shutil

    ds = tmp_path / "ds"
    shutil.copytree(dataset, ds, ignore=shutil.ignore_patterns("reports"))
    r = run_ccnord("benchmark", str(ds), "--backend", "vtk", "--methods", "gray_world")
    assert r.returncode == 0, r.stderr
    rows = _read_csv(ds / "reports" / "benchmark.csv")
    gt = _read_csv(ds / "renders" / "vtk" / "ground_truth.csv")
    canon = {g["scene"]: read_exr(ds / g["file"])[0] for g in gt if g["variant"] == "canonical"}
    errors: dict[str, dict[str, list[float]]] = {}
    for g in gt:
        if g["variant"] == "canonical":
            continue
        img, _ = read_exr(ds / g["file"])
        truth = np.array([float(g["r"]), float(g["g"]), float(g["b"])])
        est = gray_world(img)
        e = {"recovery": _angle(est, truth), "reproduction": _angle(truth / est, np.ones(3)),
             "ciede2000": delta_e_corrected(img, est, truth, canon[g["scene"]])}
        assert e["ciede2000"] > 0.01  # a wrong estimate: a real colour difference
        subsets = ["all", "cluster" if g["variant"].startswith("cluster_") else "offctc",
                   "noisy" if float(g["noise_variance"]) > 0 else "clean"]
        for s in subsets:
            for metric, v in e.items():
                errors.setdefault(s, {}).setdefault(metric, []).append(v)
    assert len(errors["all"]["recovery"]) == 3 * len(VARIANTS) and len(errors["noisy"]["recovery"]) == 6
    seen = set()
    for row in rows:
        want = _stats(errors[row["subset"]][row["metric"]])
        # CSV values have 6 decimals (rounding 5e-7); the arccos route here and the atan2 one there differ
        # by ~1e-7 deg, and a few ulps of the float32-summed estimate move an angle by ~1e-6 deg: 5e-6.
        # CIEDE2000 may be computed in float32 (documented bound 1e-4 dE00 of the float64 definition).
        tol = 5e-6 if row["metric"] != "ciede2000" else 1e-4 + 1e-6
        for col, v in want.items():
            assert float(row[col]) == pytest.approx(v, abs=tol), (row["metric"], row["subset"], col)
        assert float(row["runtime_s"]) >= 0
        seen.add((row["metric"], row["subset"]))
    assert seen == {(m, s) for m in ("recovery", "reproduction", "ciede2000") for s in SUBSETS}


def test_learning_baselines_are_fit_on_other_scenes_cluster_lights_only(dataset, monkeypatch):
    """What the learned baselines were fit on (issue 16): a spy on the real fit records the training
    illuminants; each fold's must be exactly the cluster images of the other scenes (no off-CTC light,
    nothing of the held-out scene)."""
    from ccnord_usd.constancy import benchmark as B

    fits: list[np.ndarray] = []
    real_fit = B.HistogramRegressor.fit

    def spy(self, features, illuminants):
        fits.append(np.array(illuminants, dtype=float))
        return real_fit(self, features, illuminants)

    monkeypatch.setattr(B.HistogramRegressor, "fit", spy)
    res = run_benchmark(dataset, methods="lch_ridge", write=False, workers=1)
    by_light = {tuple(np.round(r.rgb, 12)): r for r in res.images}
    scenes = sorted({r.scene for r in res.images})
    assert len(fits) == len(scenes)  # one fit per held-out scene (3 scenes: 3 folds)
    held_out = []
    for truths in fits:
        recs = [by_light[tuple(np.round(t, 12))] for t in truths]
        assert all(r.family == "cluster" for r in recs)
        used = {r.scene for r in recs}
        assert len(used) == len(scenes) - 1
        (missing,) = set(scenes) - used
        held_out.append(missing)
        want = sorted(tuple(np.round(r.rgb, 12)) for r in res.images if r.family == "cluster" and r.scene != missing)
        assert sorted(tuple(np.round(t, 12)) for t in truths) == want
    assert sorted(held_out) == scenes


# --- in process, for mutation testing (issue 16): the reports recomputed by hand, the learned baselines'
# folds and notes, the sample's quotas, the errors; small synthetic datasets, milliseconds to seconds each.


def _gw_errors_by_hand(ds: Path) -> tuple[list[dict[str, str]], dict[tuple[str, str], dict[str, float]]]:
    """Per test image (scene, variant): Gray World's unit estimate and its three errors, from the files."""
    from ccnord_usd.constancy.methods import gray_world
    from ccnord_usd.constancy.metrics import delta_e_corrected
    from ccnord_usd.exr import read_exr

    gt = _read_csv(ds / "renders" / "vtk" / "ground_truth.csv")
    canon = {g["scene"]: read_exr(ds / g["file"])[0] for g in gt if g["variant"] == "canonical"}
    out = {}
    for g in gt:
        if g["variant"] == "canonical":
            continue
        img, _ = read_exr(ds / g["file"])
        truth = np.array([float(g["r"]), float(g["g"]), float(g["b"])])
        est = np.asarray(gray_world(img), float)
        est = est / np.linalg.norm(est)
        out[(g["scene"], g["variant"])] = {
            "est": est, "recovery": _angle(est, truth), "reproduction": _angle(truth / est, np.ones(3)),
            "ciede2000": delta_e_corrected(img, est, truth, canon[g["scene"]]),
            "noisy": float(g["noise_variance"]) > 0, "family": g["variant"].split("_")[0]}
    return gt, out


def test_reports_in_process_every_column_by_hand(dataset, tmp_path):
    """benchmark.csv, per_image.csv and benchmark.md of an in-process run, each number recomputed from the
    files (Gray World by its definition, the errors by their formulas, the statistics by hand)."""
    import shutil

    ds = tmp_path / "ds"
    shutil.copytree(dataset, ds, ignore=shutil.ignore_patterns("reports"))
    res = run_benchmark(ds, methods="gray_world,lch_ridge", workers=1)
    assert set(res.reports) == {"csv", "markdown", "plot", "per_image"}
    assert all(p.parent == ds / "reports" and p.is_file() for p in res.reports.values())
    _, by_hand = _gw_errors_by_hand(ds)
    keys = sorted(by_hand)
    assert [(r.scene, r.variant) for r in res.images] == keys  # sorted by scene, then variant
    per = [r for r in _read_csv(ds / "reports" / "per_image.csv") if r["method"] == "gray_world"]
    assert [(r["scene"], r["variant"]) for r in per] == keys
    # per_image.csv: estimate and errors with 6 decimals (rounding <= 5e-7; a few ulps of the float32 sums: 5e-6)
    for row, key in zip(per, keys):
        h = by_hand[key]
        assert [float(row[c]) for c in ("est_r", "est_g", "est_b")] == pytest.approx(h["est"], abs=5e-6)
        assert float(row["recovery"]) == pytest.approx(h["recovery"], abs=5e-6)
        assert float(row["reproduction"]) == pytest.approx(h["reproduction"], abs=5e-6)
        assert float(row["ciede2000"]) == pytest.approx(h["ciede2000"], abs=1e-4 + 1e-6)  # float32 bound
        assert (float(row["noise_variance"]) > 0) == h["noisy"]
    seconds = [float(r["seconds"]) for r in per]
    rows = {(r["method"], r["metric"], r["subset"]): r for r in _read_csv(ds / "reports" / "benchmark.csv")}
    assert len(rows) == 2 * 3 * 5
    for metric in ("recovery", "reproduction", "ciede2000"):
        for subset in SUBSETS:
            vals = [by_hand[k][metric] for k in keys if subset in ("all", by_hand[k]["family"],
                                                                    "noisy" if by_hand[k]["noisy"] else "clean")]
            row = rows[("gray_world", metric, subset)]
            tol = 5e-6 if metric != "ciede2000" else 1e-4 + 1e-6
            for col, v in _stats(vals).items():
                assert float(row[col]) == pytest.approx(v, abs=tol), (metric, subset, col)
            # runtime: the mean of the per-image seconds (each rounded to 1e-6)
            assert float(row["runtime_s"]) == pytest.approx(np.mean(seconds), abs=1e-6)
    n_subset = {s: sum(1 for k in keys if s in ("all", by_hand[k]["family"], "noisy" if by_hand[k]["noisy"] else "clean"))
                for s in SUBSETS}
    assert [r["n"] for r in res.rows() if r["method"] == "gray_world" and r["metric"] == "recovery"] == \
        [n_subset[s] for s in SUBSETS]
    md = (ds / "reports" / "benchmark.md").read_text()
    assert md.startswith(f"# Colour-constancy benchmark: ds (vtk renders)\n\n{len(keys)} test images from 3 scene(s): "
                         + ", ".join(f"{s} {n_subset[s]}" for s in SUBSETS) + ". AE = recovery angular error")
    for title in ("All test images", "Cluster illuminants (the 18 standard lights)",
                  "Off-CTC illuminants (the 7 out-of-ordinary lights)", "Noise-free images", "Noisy images"):
        assert f"\n### {title}\n\n| Method | AE mean |" in md
    gw_lines = [ln for ln in md.splitlines() if ln.startswith("| GW |")]
    assert len(gw_lines) == 5
    for ln, subset in zip(gw_lines, SUBSETS):
        cells = [c.strip() for c in ln.strip("|").split("|")][1:]
        want = [rows[("gray_world", m, subset)][c] for m, cs in (
            ("recovery", ("mean", "median", "trimean", "best25", "worst25")), ("reproduction", ("mean", "median")),
            ("ciede2000", ("mean", "median", "best25", "worst25"))) for c in cs]
        assert [float(c) for c in cells[:11]] == pytest.approx([float(w) for w in want], abs=5e-4 + 1e-6)
        assert float(cells[11]) == pytest.approx(np.mean(seconds), abs=5e-4 + 1e-6)
        assert cells[12] == "0.125"  # Table I's run time of Gray World
    lch_line = next(ln for ln in md.splitlines() if ln.startswith("| LCH-Ridge |"))
    assert lch_line.endswith("| \u2013 |")  # no Table I run time for our baseline
    assert "\n### Learning-based baselines\n\n- LCH-Ridge: trained on cluster images only, 3-fold by scene; training " in md
    assert "\n### Methods\n\n- GW (`gray_world`, traditional): Buchsbaum 1980; general_cc(0,1,0)\n- LCH-Ridge (`lch_ridge`, learning): " in md
    assert "**Sample:**" not in md


def test_learned_baselines_folds_and_notes(tmp_path):
    """The learned baselines' k-fold by scene (k = min(5, scenes), scene i in fold i mod k) and what their
    note says for one scene, for no cluster image, and when a fold has no cluster image elsewhere."""
    from ccnord_usd.constancy import benchmark as B

    assert B._folds(["s2", "s0", "s1", "s0"]) == {"s0": 0, "s1": 1, "s2": 2}
    assert B._folds([f"s{i}" for i in range(7)]) == {f"s{i}": i % 5 for i in range(7)}
    ds = write_synthetic_dataset(tmp_path / "seven", scenes=7, h=10, w=12)
    res = run_benchmark(ds, methods="lch_ridge", write=False)
    assert res.methods[0].note == "trained on cluster images only, 5-fold by scene"
    one = write_synthetic_dataset(tmp_path / "one", scenes=1, h=10, w=12)
    res = run_benchmark(one, methods="lch_ridge", write=False)
    assert res.methods[0].note == "trained on this scene's cluster images (in-sample: only one scene)"
    assert len(res.methods[0].errors["recovery"]) == len(VARIANTS)

    def keep(ds: Path, rule) -> Path:
        path = ds / "renders" / "vtk" / "ground_truth.csv"
        rows = [r for r in _read_csv(path) if r["variant"] == "canonical" or rule(r)]
        with open(path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        return ds

    off = keep(write_synthetic_dataset(tmp_path / "off", scenes=2, h=10, w=12), lambda r: r["variant"].startswith("offctc"))
    res = run_benchmark(off, methods="lch_ridge", write=False)
    assert res.methods[0].note == "no cluster images in the dataset: trained on all images (in-sample)"
    assert all(math.isfinite(x) for x in res.methods[0].errors["recovery"])
    part = keep(write_synthetic_dataset(tmp_path / "part", scenes=2, h=10, w=12),
                lambda r: r["scene"] == "scene_00001" or r["variant"].startswith("offctc"))
    res = run_benchmark(part, methods="lch_ridge", write=False)
    assert res.methods[0].note == ("trained on cluster images only, 2-fold by scene; 1 fold(s) had no cluster image "
                                   "elsewhere and used all cluster images (partly in-sample)")
    assert res.methods[0].training_s > 0 and len(res.methods[0].seconds) == len(res.images)


def test_sample_quotas_by_largest_remainder_and_its_description(dataset):
    from ccnord_usd.constancy.benchmark import read_ground_truth, stratified_sample

    images, canonical = read_ground_truth(dataset / "renders" / "vtk")
    assert sorted(canonical) == ["scene_00000", "scene_00001", "scene_00002"]
    assert all(p is not None and p.name == "canonical.exr" for p in canonical.values())
    # strata sizes 9, 3, 3, 3 (cluster clean/noisy, offctc clean/noisy) of 18; n = 4: quotas 2, 2/3, 2/3, 2/3
    # -> floors 2, 0, 0, 0, the two largest remainders (tie: the strata that sort first) get one each
    keep, info = stratified_sample(images, 4, seed=3)
    got = {}
    for i in keep:
        got[images[i].stratum] = got.get(images[i].stratum, 0) + 1
    assert got == {("-", "cluster", "clean"): 2, ("-", "cluster", "noisy"): 1, ("-", "offctc", "clean"): 1}
    assert (info.n, info.total, info.seed) == (4, 18, 3)
    assert info.strata == {("-", "cluster", "clean"): (2, 9), ("-", "cluster", "noisy"): (1, 3),
                           ("-", "offctc", "clean"): (1, 3), ("-", "offctc", "noisy"): (0, 3)}
    assert info.describe() == ("stratified sample of 4 of 18 test images (seed 3; strata setup/family/noise: "
                               "-/cluster/clean 2 of 9, -/cluster/noisy 1 of 3, -/offctc/clean 1 of 3, "
                               "-/offctc/noisy 0 of 3)")
    all_, info = stratified_sample(images, 18)
    assert all_ == list(range(18)) and info.strata[("-", "offctc", "noisy")] == (3, 3) and info.n == 18
    for bad in (0, -2):
        with pytest.raises(InputError, match=rf"--sample {bad}: must be >= 1"):
            stratified_sample(images, bad)
    res = run_benchmark(dataset, methods="gray_world", write=False, sample=4, sample_seed=3)
    assert [(r.scene, r.variant) for r in res.images] == [(images[i].scene, images[i].variant) for i in keep]
    assert res.sample == stratified_sample(images, 4, seed=3)[1]
    assert run_benchmark(dataset, methods="gray_world", write=False).sample is None


def test_ground_truth_and_dataset_errors_in_process(tmp_path, dataset):
    from ccnord_usd.constancy.benchmark import read_ground_truth

    with pytest.raises(InputError) as info:
        run_benchmark(tmp_path / "missing", methods="gray_world", write=False)
    assert str(info.value) == f"{tmp_path / 'missing'}: no such dataset folder"
    with pytest.raises(InputError) as info:
        run_benchmark(dataset, backend="blender", methods="gray_world", write=False)
    assert str(info.value) == f"{dataset / 'renders' / 'blender'}: no renders for backend 'blender'"
    ds = write_synthetic_dataset(tmp_path / "ds", scenes=1, h=10, w=12)
    gt = ds / "renders" / "vtk" / "ground_truth.csv"
    text = gt.read_text()
    row = "scene_00000,cluster_09,"  # the variant cell only (the file name stays)
    gt.write_text(text.replace(row, "scene_00000,cluster_18,"))
    with pytest.raises(InputError) as info:
        read_ground_truth(ds / "renders" / "vtk")
    assert str(info.value) == f"{gt}: scene_00000: unknown variant 'cluster_18'"
    for good in ("cluster_05", "cluster_10", "cluster_15", "offctc_03", "offctc_05"):
        gt.write_text(text.replace(row, f"scene_00000,{good},"))
        assert good in {r.variant for r in read_ground_truth(ds / "renders" / "vtk")[0]}
    for bad in ("offctc_07", "cluster_1", "cluster_20", "xcluster_00", "cluster_00x"):
        gt.write_text(text.replace(row, f"scene_00000,{bad},"))
        with pytest.raises(InputError, match="unknown variant"):
            read_ground_truth(ds / "renders" / "vtk")
    gt.write_text("\n".join(text.splitlines()[:2]) + "\n")  # the canonical row only
    with pytest.raises(InputError) as info:
        read_ground_truth(ds / "renders" / "vtk")
    assert str(info.value) == f"{gt}: no non-canonical images to evaluate"


def test_a_failing_plugin_is_an_input_error_and_images_are_read_only(tmp_path, dataset, monkeypatch):
    """A plug-in that raises (or writes into the image it is given) gets a one-line InputError naming it and
    the image; a built-in that raises is a bug and propagates as it is."""
    mod = tmp_path / "plug_mod_issue16.py"
    mod.write_text(textwrap.dedent("""
        import numpy as np
        def boom(img, mask=None):
            raise RuntimeError("kaputt")
        def scribble(img, mask=None):
            img[0, 0, 0] = 1.0
            return np.ones(3)
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    first = sorted(_read_csv(dataset / "renders" / "vtk" / "ground_truth.csv"), key=lambda r: (r["scene"], r["variant"]))
    first = next(r for r in first if r["variant"] != "canonical")
    for fn in ("boom", "scribble"):
        with pytest.raises(InputError) as info:
            run_benchmark(dataset, methods=f"plug_mod_issue16:{fn}", write=False)
        msg = str(info.value)
        assert msg.startswith(f"estimator 'plug_mod_issue16:{fn}' failed on {dataset.resolve() / first['file']}: ")
        assert "\n" not in msg
    assert "kaputt" in str(pytest.raises(InputError, run_benchmark, dataset, methods="plug_mod_issue16:boom",
                                         write=False).value)


def test_reports_of_a_sample_without_noisy_images_or_learned_methods(tmp_path):
    """A subset with no image gets no row and no table; no learned method: no baselines section; a sample is
    described under the title (in-process, for mutation testing)."""
    ds = write_synthetic_dataset(tmp_path / "ds", scenes=2, h=12, w=16)
    path = ds / "renders" / "vtk" / "ground_truth.csv"
    rows = [r for r in _read_csv(path) if r["variant"] not in ("cluster_04", "offctc_06")]  # the noisy ones
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    res = run_benchmark(ds, methods="gray_world", sample=6, sample_seed=1)
    assert len(res.images) == 6 and not any(r.noisy for r in res.images)
    got = _read_csv(ds / "reports" / "benchmark.csv")
    assert {r["subset"] for r in got} == {"all", "cluster", "offctc", "clean"} and len(got) == 3 * 4
    assert len(_read_csv(ds / "reports" / "per_image.csv")) == 6
    md = (ds / "reports" / "benchmark.md").read_text().splitlines()
    assert md[2] == f"**Sample:** {res.sample.describe()}." and md[3] == ""
    assert res.sample.describe().startswith("stratified sample of 6 of 8 test images (seed 1; ")
    assert md[4].startswith("6 test images from 2 scene(s): all 6, cluster ") and md[4].count(", noisy 0.") == 1
    assert "### Noisy images" not in md and "### Noise-free images" in md
    assert "### Learning-based baselines" not in md
    png = (ds / "reports" / "error_vs_runtime.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_plugin_input_error_passes_through_unchanged(tmp_path, dataset, monkeypatch):
    mod = tmp_path / "plug_mod_issue16b.py"
    mod.write_text("from ccnord_usd.errors import InputError\n"
                   "def refuse(img, mask=None):\n    raise InputError('refused: not my kind of image')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(InputError) as info:
        run_benchmark(dataset, methods="plug_mod_issue16b:refuse", write=False)
    assert str(info.value) == "refused: not my kind of image"


def test_sample_draws_by_the_documented_stream(dataset):
    """stratified_sample's docstring: each stratum's quota drawn without replacement by
    rng_for(seed, 0, "benchmark-sample:<setup>/<family>/<noise>"); the default seed is 0; n = 1 is a sample."""
    from ccnord_usd.constancy.benchmark import read_ground_truth, stratified_sample
    from ccnord_usd.rng import rng_for

    images, _ = read_ground_truth(dataset / "renders" / "vtk")
    for seed, n in ((0, 4), (5, 7), (12, 10)):
        keep, info = stratified_sample(images, n, seed=seed)
        want = []
        for stratum, (take, size) in sorted(info.strata.items()):
            members = [i for i, r in enumerate(images) if r.stratum == stratum]
            assert len(members) == size
            if take:
                g = rng_for(seed, 0, "benchmark-sample:" + "/".join(stratum))
                want += [members[int(j)] for j in g.choice(size, size=take, replace=False)]
        assert keep == sorted(want) and len(set(keep)) == n
    assert stratified_sample(images, 4) == stratified_sample(images, 4, seed=0)
    one, info = stratified_sample(images, 1, seed=2)
    assert len(one) == 1 and info.n == 1 and sum(t for t, _ in info.strata.values()) == 1
    every, info = stratified_sample(images, 18, seed=9)
    assert every == list(range(18)) and (info.n, info.total, info.seed) == (18, 18, 9)


def test_report_files_have_a_fixed_format(tmp_path):
    """benchmark.csv / per_image.csv: Unix newlines, every number with 6 decimals; benchmark.md: a blank
    line before every heading, a legend for every column abbreviation, the Table I columns, a final newline;
    a subset without images in the middle of the list (no off-CTC image) leaves the later ones in place."""
    import re
    import shutil

    ds = write_synthetic_dataset(tmp_path / "ds", scenes=2, h=12, w=16)
    res = run_benchmark(ds, methods="gray_world,lch_ridge")
    for name in ("benchmark.csv", "per_image.csv"):
        raw = (ds / "reports" / name).read_bytes()
        assert b"\r" not in raw and raw.endswith(b"\n")
    number = re.compile(r"^-?\d+\.\d{6}$")
    for row in _read_csv(ds / "reports" / "benchmark.csv"):
        assert all(number.match(row[c]) for c in CSV_COLUMNS[3:]), row
    for row in _read_csv(ds / "reports" / "per_image.csv"):
        assert all(number.match(row[c]) for c in ("est_r", "est_g", "est_b", "recovery", "reproduction",
                                                   "ciede2000", "seconds")), row
    md = (ds / "reports" / "benchmark.md").read_text()
    lines = md.splitlines()
    assert md.endswith("\n") and not md.endswith("\n\n\n") and lines[-1].startswith("- LCH-Ridge (`lch_ridge`")
    heads = [i for i, ln in enumerate(lines) if ln.startswith("### ")]
    assert len(heads) == 5 + 1 + 1 and all(lines[i - 1] == "" and lines[i + 1] == "" for i in heads)
    legend = lines[2]
    for phrase in ("AE = recovery angular error", "RE = reproduction angular error (degrees)",
                   "\u0394E00 = mean CIEDE2000 between the image corrected with the estimate and with the ground truth",
                   "(von Kries, same mean luminance as the canonical render, lit pixels; see docs/benchmark.md)",
                   "B.25% / W.25% = mean of the best / worst quarter",
                   "Run time = seconds per image on this machine (one thread)",
                   "Table I's run times are the paper's (Intel i7 2.7 GHz)"):
        assert phrase in legend, phrase
    header = ("| Method | AE mean | AE med. | AE tri. | AE B.25% | AE W.25% | RE mean | RE med. | \u0394E00 mean | "
              "\u0394E00 med. | \u0394E00 B.25% | \u0394E00 W.25% | Run time (s) | Table I run time (s) |")
    assert lines.count(header) == 5
    assert lines.count("| --- |" + " ---: |" * 13) == 5
    # no off-CTC image (the third subset): clean and noisy still get their rows
    cl = tmp_path / "cluster_only"
    shutil.copytree(ds, cl, ignore=shutil.ignore_patterns("reports"))
    path = cl / "renders" / "vtk" / "ground_truth.csv"
    rows = [r for r in _read_csv(path) if not r["variant"].startswith("offctc")]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    got = run_benchmark(cl, methods="gray_world", write=False).rows()
    assert [r["subset"] for r in got if r["metric"] == "recovery"] == ["all", "cluster", "clean", "noisy"]
    assert res.reports["csv"].is_file()


def test_a_dataset_rendered_again_is_read_again_and_other_backends_are_read(tmp_path):
    """In one process the benchmark's reader is cached per dataset and ground-truth version: after the
    dataset is rendered again (a new canonical image and ground truth) the numbers are those of a fresh
    reader; a backend folder other than vtk is read from its own folder."""
    import shutil

    ds = write_synthetic_dataset(tmp_path / "ds", scenes=2, h=12, w=16)
    strip = lambda rows: [{k: v for k, v in r.items() if k != "runtime_s"} for r in rows]  # noqa: E731
    before = strip(run_benchmark(ds, methods="gray_world", write=False).rows())
    rd = ds / "renders" / "vtk"
    from ccnord_usd.exr import read_exr

    can, _ = read_exr(rd / "scene_00000" / "canonical.exr")
    write_exr(rd / "scene_00000" / "canonical.exr", can * np.linspace(0.2, 1.0, can.shape[1])[None, :, None])
    gt = (rd / "ground_truth.csv").read_text()
    (rd / "ground_truth.csv").write_text(gt.replace("scene_00001,cluster_00,", "scene_00001,cluster_01,"))
    again = strip(run_benchmark(ds, methods="gray_world", write=False).rows())
    fresh = tmp_path / "fresh"
    shutil.copytree(ds, fresh)
    assert again == strip(run_benchmark(fresh, methods="gray_world", write=False).rows()) and again != before
    other = tmp_path / "other"
    shutil.copytree(fresh, other)
    (other / "renders" / "vtk").rename(other / "renders" / "blender")
    gt_b = (other / "renders" / "blender" / "ground_truth.csv")
    gt_b.write_text(gt_b.read_text().replace("renders/vtk/", "renders/blender/"))
    assert strip(run_benchmark(other, backend="blender", methods="gray_world", write=False).rows()) == again


def test_a_derived_image_with_nan_is_named_by_its_stored_source(tmp_path):
    """A NaN in a canonical image reaches every variant derived from it: the error names the stored file of
    a stored image and, for a derived one, the stored canonical image it is computed from."""
    ds = write_synthetic_dataset(tmp_path / "ds", scenes=1, h=12, w=12)
    rd = ds / "renders" / "vtk"
    from ccnord_usd.exr import read_exr

    can, _ = read_exr(rd / "scene_00000" / "canonical.exr")
    can[3, 4, 1] = np.nan
    write_exr(rd / "scene_00000" / "canonical.exr", can)
    rows = _read_csv(rd / "ground_truth.csv")
    for r in rows:
        if r["variant"] != "canonical":
            r["file"] = ""  # derived from the canonical image
    with open(rd / "ground_truth.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with pytest.raises(InputError) as info:
        run_benchmark(ds, methods="gray_world", write=False)
    assert str(info.value).startswith(f"{(rd / 'scene_00000' / 'canonical.exr').resolve()}: 1 NaN/Inf value(s) in the stored image "
                                      "from which scene_00000 cluster_00 is derived (")
    stored = write_synthetic_dataset(tmp_path / "st", scenes=1, h=12, w=12)
    img = np.full((12, 12, 3), 0.5, np.float32)
    img[0, 0, 0] = np.inf
    write_exr(stored / "renders" / "vtk" / "scene_00000" / "cluster_00.exr", img)
    with pytest.raises(InputError) as info:
        run_benchmark(stored, methods="gray_world", write=False)
    assert str(info.value).startswith(f"{(stored / 'renders' / 'vtk' / 'scene_00000' / 'cluster_00.exr').resolve()}: "
                                      "1 NaN/Inf value(s) in the stored image of scene_00000 cluster_00 (")


def test_run_times_are_durations_and_the_sample_seed_defaults_to_0(tmp_path):
    """Per-image seconds are durations (>= 0, within the run's wall time), the learned baselines' too;
    sample without a seed is sample_seed 0; the images.json hashes are part of the reader's version."""
    import shutil
    import time as _time

    ds = write_synthetic_dataset(tmp_path / "ds", scenes=2, h=12, w=16)
    t0 = _time.perf_counter()
    res = run_benchmark(ds, methods="gray_world,lch_ridge", write=False)
    wall = _time.perf_counter() - t0
    for mr in res.methods:
        assert len(mr.seconds) == len(res.images) and all(0.0 <= s <= wall for s in mr.seconds), mr.spec.name
        assert 0.0 <= mr.runtime_s <= wall
    a = run_benchmark(ds, methods="gray_world", write=False, sample=5)
    b = run_benchmark(ds, methods="gray_world", write=False, sample=5, sample_seed=0)
    assert [(r.scene, r.variant) for r in a.images] == [(r.scene, r.variant) for r in b.images]
    # a re-render that changes a stored image and its recorded hash (images.json), not the ground truth
    rd = ds / "renders" / "vtk"
    (rd / "images.json").write_text('{"images": {"a": "1"}}')
    strip = lambda rows: [{k: v for k, v in r.items() if k != "runtime_s"} for r in rows]  # noqa: E731
    before = strip(run_benchmark(ds, methods="gray_world", write=False).rows())
    from ccnord_usd.exr import read_exr

    can, _ = read_exr(rd / "scene_00001" / "canonical.exr")
    write_exr(rd / "scene_00001" / "canonical.exr", can * np.linspace(1.0, 0.1, can.shape[0])[:, None, None])
    (rd / "images.json").write_text('{"images": {"a": "2"}}')
    again = strip(run_benchmark(ds, methods="gray_world", write=False).rows())
    fresh = tmp_path / "fresh"
    shutil.copytree(ds, fresh)
    assert again == strip(run_benchmark(fresh, methods="gray_world", write=False).rows()) and again != before


def test_learned_baselines_records_training_and_ciede2000_against_the_canonical(tmp_path, monkeypatch):
    """The records carry the ground truth's fields; a fold with no cluster image elsewhere is fit on every
    cluster image (not on off-CTC ones); the two learned models differ; their CIEDE2000 uses the canonical
    image, as every method's; their training time is a duration."""
    import time as _time

    from ccnord_usd.constancy import benchmark as B
    from ccnord_usd.constancy.metrics import delta_e_corrected
    from ccnord_usd.exr import read_exr

    ds = write_synthetic_dataset(tmp_path / "ds", scenes=2, h=12, w=16)
    gt = {(r["scene"], r["variant"]): r for r in _read_csv(ds / "renders" / "vtk" / "ground_truth.csv")}
    t0 = _time.perf_counter()
    res = run_benchmark(ds, methods="lch_ridge,lch_trees", write=False)
    wall = _time.perf_counter() - t0
    for rec in res.images:
        g = gt[(rec.scene, rec.variant)]
        # colours as the reader keeps them: float32 (the renders' precision)
        assert rec.rgb == pytest.approx([float(g[c]) for c in "rgb"], rel=1e-7)
        assert rec.noise_variance == pytest.approx(float(g["noise_variance"]), rel=1e-7)
        assert rec.noise_seed == (int(g["noise_seed"]) if g["noise_seed"] else None)
        assert rec.setup is None and rec.lights == ()  # no manifest, one light
    ridge, trees = res.methods
    assert any(not np.allclose(a, b) for a, b in zip(ridge.estimates, trees.estimates))
    for mr in res.methods:
        assert 0.0 < mr.training_s <= wall
    canon = {s: read_exr(ds / "renders" / "vtk" / s / "canonical.exr")[0] for s in ("scene_00000", "scene_00001")}
    for i, rec in enumerate(res.images[:4]):
        img, _ = read_exr(rec.path)
        want = delta_e_corrected(img, ridge.estimates[i], np.asarray(rec.rgb), canon[rec.scene])
        assert ridge.errors["ciede2000"][i] == pytest.approx(want, abs=1e-9)
    # only scene 1 has cluster images: scene 1's fold falls back to every cluster image, off-CTC ones never
    path = ds / "renders" / "vtk" / "ground_truth.csv"
    rows = [r for r in _read_csv(path) if r["variant"] == "canonical" or r["scene"] == "scene_00001"
            or r["variant"].startswith("offctc")]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    fits: list[int] = []
    real_fit = B.HistogramRegressor.fit

    def spy(self, features, illuminants):
        fits.append(len(illuminants))
        return real_fit(self, features, illuminants)

    monkeypatch.setattr(B.HistogramRegressor, "fit", spy)
    run_benchmark(ds, methods="lch_ridge", write=False)
    n_cluster = sum(1 for r in rows if r["variant"].startswith("cluster"))
    assert sorted(fits) == [n_cluster, n_cluster]  # fold 0: scene 1's clusters; fold 1 (fallback): the same
