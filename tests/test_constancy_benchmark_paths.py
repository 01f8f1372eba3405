"""The benchmark's paths its other tests left unchecked (mutants of benchmark.py that survived, docs/mutation.md):
multi-light images scored per pixel (direct, per-pixel and learned methods, per_pixel.csv), the records' setup and
lights, the reader cache's version key (a dataset rendered again in one process), a given executor left open, a
Dask scheduler address checked, the run-time bookkeeping (a counting clock), a derived image named when a
plug-in fails on it, and the report's metric sentence.

In-process and fast (12x16 images, real EXR files read by the dataset reader), so bench/mutation.py can run
them per mutant.  The expected per-pixel errors are computed here with numpy from the reader's ground-truth map
(``illuminant_map``, lit mask), not with the benchmark's functions.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import textwrap
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import ccnord_usd
from ccnord_usd.constancy import benchmark as B
from ccnord_usd.constancy.benchmark import benchmark_markdown, run_benchmark
from ccnord_usd.errors import InputError
from ccnord_usd.exr import read_exr, write_exr
from tests.test_constancy_benchmark import write_synthetic_dataset
from tests.test_constancy_scenes import mondrian, rng

H, W = 12, 16
SETUPS = ("closeup", "indoor")


def _write_rows(path: Path, rows: list[list[str]]) -> None:
    with open(path, "w", newline="") as fh:
        csv.writer(fh).writerows(rows)


def write_two_light_dataset(root: Path, scenes: int = 2) -> Path:
    """A two-light dataset in the render pipeline's layout: per scene two white per-light renders (one lit from
    the left, one from the right, an unlit corner), their sum as the stored canonical image, and cluster/off-CTC
    rows derived from the per-light renders (``lights`` column); a manifest giving each scene's setup."""
    rd = root / "renders" / "vtk"
    rows = [["scene", "variant", "file", "r", "g", "b", "noise_variance", "noise_seed", "lights"]]
    falloff = np.linspace(1.0, 0.05, W)[None, :, None]
    for s in range(scenes):
        scene = f"scene_{s:05d}"
        albedo = mondrian(H, W, 6, purpose=f"ml-bench:{s}")
        lights = [albedo * falloff, albedo * falloff[:, ::-1]]
        for img in lights:
            img[:3, :4] = 0.0  # unlit by either light
        for k, img in enumerate(lights):
            write_exr(rd / scene / f"canonical_light{k}.exr", img.astype(np.float32))
        write_exr(rd / scene / "canonical.exr", (lights[0] + lights[1]).astype(np.float32))
        rows.append([scene, "canonical", f"renders/vtk/{scene}/canonical.exr", "1.0", "1.0", "1.0", "0", "", "1.0 1.0 1.0;1.0 1.0 1.0"])
        g = rng(f"ml-bench-lights:{s}")
        for v in ("cluster_00", "cluster_01", "offctc_00"):
            pair = [np.float32(g.uniform(0.2, 1.0, 3)) for _ in range(2)]
            pair = [c / c.max() for c in pair]
            rows.append([scene, v, "", *(repr(float(x)) for x in pair[0]), "0", "",
                         ";".join(" ".join(repr(float(x)) for x in c) for c in pair)])
    _write_rows(rd / "ground_truth.csv", rows)
    (root / "manifest.json").write_text(json.dumps({"scenes": [{"name": f"scene_{s:05d}", "setup": SETUPS[s % 2]}
                                                               for s in range(scenes)]}))
    return root


def _angles(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Degrees between ``estimate`` ((3,) or (H, W, 3)) and ``truth`` (H, W, 3) at every pixel (float64)."""
    e = np.broadcast_to(np.asarray(estimate, np.float64), truth.shape)
    t = np.asarray(truth, np.float64)
    cos = (e * t).sum(-1) / (np.linalg.norm(e, axis=-1) * np.linalg.norm(t, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _summary(errors: np.ndarray) -> dict[str, float]:
    err = np.sort(errors.reshape(-1))
    q = math.ceil(0.25 * err.size)
    return {"pixel_mean": float(err.mean()), "pixel_median": float(np.median(err)), "pixel_worst25": float(err[-q:].mean())}


@pytest.fixture(scope="module")
def two_lights(tmp_path_factory) -> Path:
    return write_two_light_dataset(tmp_path_factory.mktemp("ml-bench") / "ds")


def test_multi_light_images_are_scored_per_pixel_by_every_kind_of_method(two_lights, tmp_path):
    reports = tmp_path / "reports"
    res = run_benchmark(two_lights, methods="gray_world,local_gray_world,lch_ridge", reports_dir=reports)
    ds = ccnord_usd.open_dataset(two_lights)
    gt = {(r["scene"], r["variant"]): r for r in csv.DictReader(open(two_lights / "renders" / "vtk" / "ground_truth.csv"))}
    assert len(res.images) == 6
    for rec in res.images:  # the records carry the ground truth's lights and the manifest's setup
        want = [[float(x) for x in part.split()] for part in gt[(rec.scene, rec.variant)]["lights"].split(";")]
        assert np.allclose(rec.lights, want, rtol=1e-7, atol=0) and len(rec.lights) == 2
        assert rec.setup == SETUPS[int(rec.scene[-1]) % 2]
    gw, lgw, ridge = res.methods
    for i, rec in enumerate(res.images):
        entry = ds.entries[ds.keys().index((rec.scene, rec.variant))]
        truth = ds.illuminant_map(entry)
        lit = ds.light_renders(rec.scene, 2)[2]
        assert 0 < lit.sum() < lit.size
        img = ds.image(entry)
        # a global method: its estimate at every lit pixel
        assert gw.pixel_kind[i] == "global"
        assert gw.pixel_errors[i] == pytest.approx(_summary(_angles(gw.estimates[i], truth)[lit]), abs=2e-3)
        # the per-pixel method: scored per pixel; its global estimate is the mean unit vector over the lit pixels
        local = ccnord_usd.constancy.pixelwise.local_gray_world(img).astype(np.float64)
        assert lgw.pixel_kind[i] == "per-pixel"
        assert lgw.pixel_errors[i] == pytest.approx(_summary(_angles(local, truth)[lit]), abs=2e-3)
        unit = local[lit] / np.linalg.norm(local[lit], axis=1, keepdims=True)
        mean = unit.mean(axis=0)
        assert lgw.estimates[i] == pytest.approx(mean / np.linalg.norm(mean), abs=1e-6)
        assert np.linalg.norm(lgw.estimates[i]) == pytest.approx(1.0, abs=1e-9)
        # a learned method: its prediction at every lit pixel
        assert ridge.pixel_kind[i] == "global"
        assert ridge.pixel_errors[i] == pytest.approx(_summary(_angles(ridge.estimates[i], truth)[lit]), abs=2e-3)
    # per_pixel.csv: one row per method and multi-light image, the numbers above
    assert res.reports["per_pixel"] == reports / "per_pixel.csv"
    rows = list(csv.DictReader(open(reports / "per_pixel.csv")))
    assert len(rows) == 3 * 6
    for row in rows:
        mr = next(m for m in res.methods if m.spec.name == row["method"])
        i = next(j for j, r in enumerate(res.images) if (r.scene, r.variant) == (row["scene"], row["variant"]))
        assert row["lights"] == "2" and row["estimate"] == mr.pixel_kind[i]
        for k in ("pixel_mean", "pixel_median", "pixel_worst25"):
            assert float(row[k]) == pytest.approx(mr.pixel_errors[i][k], abs=1e-6)


def test_a_dataset_rendered_again_in_one_process_is_read_again(tmp_path):
    """One scene whose variants are derived from its canonical image, the reader's one-scene cache holding it:
    a re-render that changes the canonical image and images.json (the recorded hashes), not the ground truth,
    and then a ground truth changed alone each give the numbers of a fresh reader."""
    ds = write_synthetic_dataset(tmp_path / "ds", scenes=1, h=H, w=W)
    rd = ds / "renders" / "vtk"
    rows = list(csv.reader(open(rd / "ground_truth.csv")))
    for row in rows[2:]:
        row[2] = ""  # derived from the canonical image
    _write_rows(rd / "ground_truth.csv", rows)
    (rd / "images.json").write_text('{"images": {"canonical": "1"}}')
    strip = lambda result: [{k: v for k, v in r.items() if k != "runtime_s"} for r in result.rows()]  # noqa: E731
    before = strip(run_benchmark(ds, methods="gray_world", write=False))
    can, _ = read_exr(rd / "scene_00000" / "canonical.exr")
    write_exr(rd / "scene_00000" / "canonical.exr", can * np.linspace(1.0, 0.1, H)[:, None, None] * np.float32([1.0, 0.7, 0.4]))
    (rd / "images.json").write_text('{"images": {"canonical": "2"}}')
    again = strip(run_benchmark(ds, methods="gray_world", write=False))
    shutil.copytree(ds, tmp_path / "fresh")  # copies of each state, benchmarked at the end (the cache holds one reader)
    # and a ground truth changed alone (a row's light colour; images.json the same) is read again too
    rows[2][3:6] = rows[3][3:6]
    _write_rows(rd / "ground_truth.csv", rows)
    third = strip(run_benchmark(ds, methods="gray_world", write=False))
    shutil.copytree(ds, tmp_path / "fresh2")
    assert again != before and again == strip(run_benchmark(tmp_path / "fresh", methods="gray_world", write=False))
    assert third != again and third == strip(run_benchmark(tmp_path / "fresh2", methods="gray_world", write=False))


def test_a_given_executor_is_not_closed_a_scheduler_address_is_checked_and_one_light_has_no_mask(tmp_path):
    from ccnord_usd.render.executor import SerialExecutor

    class CountingExecutor(SerialExecutor):
        closed = 0

        def close(self) -> None:
            CountingExecutor.closed += 1
            super().close()

    ds = write_synthetic_dataset(tmp_path / "ds", scenes=1, h=H, w=W)
    ex = CountingExecutor()
    res = run_benchmark(ds, methods="local_gray_world", write=False, executor=ex)
    assert len(res.images) > 0 and CountingExecutor.closed == 0
    # one light: no lit mask, a per-pixel method's global estimate is the mean unit vector over every pixel
    reader = ccnord_usd.open_dataset(ds, include_canonical=False)
    for rec, est in zip(res.images, res.methods[0].estimates):
        local = ccnord_usd.constancy.pixelwise.local_gray_world(reader[rec.scene, rec.variant]["image"]).astype(np.float64)
        mean = (local / np.linalg.norm(local, axis=-1, keepdims=True)).reshape(-1, 3).mean(axis=0)
        assert est == pytest.approx(mean / np.linalg.norm(mean), abs=1e-6)
    assert not res.methods[0].pixel_errors  # no per-pixel truth for one light
    with pytest.raises(InputError, match="not 'local' or a Dask scheduler address"):
        run_benchmark(ds, methods="gray_world", write=False, scheduler="no-such-scheduler")


def test_run_times_by_a_counting_clock(tmp_path, monkeypatch):
    """Every ``perf_counter`` read of the benchmark module advances a fake clock by 1 s: a direct method takes
    1 s per image, a learned one 1 s of features plus 1 s of prediction shared by its fold's images, and its
    training 1 s per fold."""
    ds = write_synthetic_dataset(tmp_path / "ds", scenes=3, h=H, w=W)
    rd = ds / "renders" / "vtk"
    rows = list(csv.reader(open(rd / "ground_truth.csv")))
    keep = [r for r in rows if r[0] != "scene_00002" or r[1] in ("canonical", "cluster_00")]  # a fold of one image
    _write_rows(rd / "ground_truth.csv", keep)
    ticks = iter(range(10**6))
    monkeypatch.setattr(B, "time", SimpleNamespace(perf_counter=lambda: float(next(ticks))))
    res = run_benchmark(ds, methods="gray_world,lch_ridge", write=False)
    gw, ridge = res.methods
    assert gw.seconds == [1.0] * len(res.images)
    per_fold = {s: sum(1 for r in res.images if r.scene == s) for s in {r.scene for r in res.images}}
    assert per_fold["scene_00002"] == 1 and len(per_fold) == 3
    assert ridge.seconds == pytest.approx([1.0 + 1.0 / per_fold[r.scene] for r in res.images], abs=1e-12)
    assert ridge.training_s == 3.0


def test_a_plugin_failing_on_a_derived_image_names_its_scene_and_variant(tmp_path, monkeypatch):
    (tmp_path / "plug_mod_derived.py").write_text(textwrap.dedent("""
        def boom(img, mask=None):
            raise RuntimeError("kaputt")
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    ds = write_two_light_dataset(tmp_path / "ds", scenes=1)
    with pytest.raises(InputError) as info:
        run_benchmark(ds, methods="plug_mod_derived:boom", write=False)
    assert str(info.value) == "estimator 'plug_mod_derived:boom' failed on scene_00000 cluster_00: kaputt"


def test_the_report_says_what_each_metric_is(two_lights):
    md = benchmark_markdown(run_benchmark(two_lights, methods="gray_world", write=False))
    assert ("AE = recovery angular error, RE = reproduction angular error (degrees); \u0394E00 = mean CIEDE2000 between the "
            "image corrected with the estimate and with the ground truth (von Kries, same mean luminance as the canonical "
            "render, lit pixels; see docs/benchmark.md). B.25% / W.25% = mean of the best / worst quarter.") in md
