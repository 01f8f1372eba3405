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
