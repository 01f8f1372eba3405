"""Per-pixel colour constancy (issue 14 item 4): error maps, summaries, the local baseline, the benchmark.

The benchmark runs on a real generated and VTK-rendered 2-light dataset (1 scene, 48x33).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.cli import main
from ccnord_usd.constancy.methods import gray_world
from ccnord_usd.constancy.pixelwise import (
    angular_error_map,
    global_from_pixels,
    local_gray_world,
    pixel_estimate,
    pixel_metrics,
    summarize_pixels,
)
from ccnord_usd.constancy.registry import resolve_method
from ccnord_usd.errors import InputError
from ccnord_usd.reader import open_dataset


def test_angular_error_map_basics() -> None:
    truth = np.zeros((2, 3, 3), dtype=np.float32)
    truth[..., 0] = 1.0
    assert np.all(angular_error_map(np.array([2.0, 0.0, 0.0]), truth) == 0.0)  # scale does not matter
    err = angular_error_map(np.array([0.0, 1.0, 0.0]), truth)
    assert err.shape == (2, 3) and np.allclose(err, 90.0)
    est = truth.copy()
    est[0, 0] = (1.0, 1.0, 0.0)
    est[1, 2] = 0.0  # no colour: the largest angle
    err = angular_error_map(est, truth)
    assert err[0, 0] == pytest.approx(45.0, abs=1e-4) and err[1, 2] == pytest.approx(90.0) and err[0, 1] == 0.0


def test_summaries_over_lit_pixels() -> None:
    err = np.arange(1, 9, dtype=np.float64).reshape(2, 4)
    s = summarize_pixels(err)
    assert s == {"pixel_mean": 4.5, "pixel_median": 4.5, "pixel_worst25": 7.5}
    lit = err < 5
    assert summarize_pixels(err, lit) == {"pixel_mean": 2.5, "pixel_median": 2.5, "pixel_worst25": 4.0}
    assert all(np.isnan(v) for v in summarize_pixels(err, np.zeros_like(lit)).values())


def test_local_gray_world_follows_a_two_coloured_scene() -> None:
    img = np.zeros((40, 80, 3), dtype=np.float32)
    img[:, :40] = (0.8, 0.4, 0.2)
    img[:, 40:] = (0.1, 0.3, 0.6)
    est = local_gray_world(img, window=9)
    assert est.shape == img.shape and est.dtype == np.float32
    assert np.allclose(est[20, 5], (0.8, 0.4, 0.2)) and np.allclose(est[20, 75], (0.1, 0.3, 0.6))
    assert np.all(angular_error_map(est, img)[:, list(range(30)) + list(range(50, 80))] < 1e-3)
    black = local_gray_world(np.zeros((8, 8, 3), dtype=np.float32))
    assert np.all(black == 1.0)  # a black image: defined, neutral


def test_pixel_estimates_are_checked() -> None:
    assert pixel_estimate("m", np.ones(3), (4, 5, 3)) is None
    with pytest.raises(InputError, match="'m'.*shape"):
        pixel_estimate("m", np.ones((4, 4, 3)), (4, 5, 3))
    bad = np.ones((4, 5, 3))
    bad[1, 1, 1] = -1
    with pytest.raises(InputError, match="negative"):
        pixel_estimate("m", bad, (4, 5, 3))
    e = np.zeros((2, 2, 3))
    e[0, 0] = (1, 0, 0)
    e[0, 1] = (0, 2, 0)
    assert np.allclose(global_from_pixels(e), (0.5, 0.5, 0.0))
    assert resolve_method("local_gray_world").estimate is not None


@pytest.fixture(scope="module")
def dataset2(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("px") / "d"
    assert main(["generate", str(d), "--scenes", "1", "--seed", "4", "--resolution", "48x33", "--lights", "2",
                 "--generator-version", "0.2.0", "-q"]) == 0
    assert main(["render", str(d), "--workers", "1", "--json"]) == 0
    return d


def test_per_pixel_truth_scores_zero_and_a_global_truth_does_not(dataset2: Path) -> None:
    ds = open_dataset(dataset2)
    rec = ds["scene_00000", "cluster_05"]
    m, lit = rec["illuminant_map"], rec["lit"]
    assert lit.mean() > 0.5
    assert pixel_metrics(m, m, lit)["pixel_worst25"] < 1e-2
    key = pixel_metrics(rec["lights"][0], m, lit)
    assert key["pixel_mean"] > 0.5  # the key light alone is not the truth of a mixed image
    assert key["pixel_worst25"] >= key["pixel_median"]


def test_benchmark_on_a_two_light_dataset_writes_per_pixel_metrics(dataset2: Path) -> None:
    assert main(["benchmark", str(dataset2), "--methods", "gray_world,local_gray_world", "--quiet"]) == 0
    reports = dataset2 / "reports"
    with open(reports / "per_pixel.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 * 25
    assert {r["estimate"] for r in rows if r["method"] == "local_gray_world"} == {"per-pixel"}
    assert {r["estimate"] for r in rows if r["method"] == "gray_world"} == {"global"}
    row = next(r for r in rows if r["method"] == "gray_world" and r["variant"] == "offctc_03")
    rec = open_dataset(dataset2)["scene_00000", "offctc_03"]
    est = np.asarray(gray_world(rec["image"]), dtype=np.float64)
    want = pixel_metrics(est / np.linalg.norm(est), rec["illuminant_map"], rec["lit"])
    for k, v in want.items():
        assert float(row[k]) == pytest.approx(v, abs=2e-6)
    md = (reports / "benchmark.md").read_text()
    assert "Multi-light images: per-pixel angular error" in md and "| Local GW | per-pixel |" in md


def test_single_light_benchmark_writes_no_per_pixel_file(tmp_path: Path) -> None:
    d = tmp_path / "d"
    assert main(["generate", str(d), "--scenes", "1", "--seed", "4", "--resolution", "32x22", "--generator-version", "0.2.0", "-q"]) == 0
    assert main(["render", str(d), "--workers", "1", "--json"]) == 0
    assert main(["benchmark", str(d), "--methods", "gray_world", "--quiet"]) == 0
    assert not (d / "reports" / "per_pixel.csv").exists()
    assert "Multi-light" not in (d / "reports" / "benchmark.md").read_text()
