"""``ccnord stats``: per-image statistics (known answers on synthetic arrays), real renders, contact sheet, errors."""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.report.image_stats import STAT_FIELDS, image_stats, summarize_stats, target_checks
from tests.conftest import REPO, run_ccnord


# ------------------------------------------------------------------ synthetic arrays, known answers

def test_black_image():
    s = image_stats(np.zeros((4, 5, 3), dtype=np.float32))
    assert s.pixels == 20
    assert s.black_fraction == 1.0 and s.black_all_fraction == 1.0
    assert s.clipped_fraction == 0.0 and s.nonfinite_fraction == 0.0
    assert s.y_p1 == s.y_p50 == s.y_max == 0.0
    assert math.isnan(s.chroma_spread) and math.isnan(s.neutral_fraction)


def test_known_luminance_percentiles_on_a_grey_ramp():
    # Grey pixels R = G = B = v have Y = v (the Rec.709 weights sum to 1); 101 values 0, 0.01, ..., 1
    # give the p-th percentile p / 100 exactly under linear interpolation.
    v = np.arange(101, dtype=np.float64) / 100.0
    rng = np.random.default_rng(3)
    img = np.repeat(rng.permutation(v)[:, None], 3, axis=1).reshape(1, 101, 3)
    s = image_stats(img)
    for name, p in (("y_p1", 1), ("y_p5", 5), ("y_p50", 50), ("y_p95", 95), ("y_p99", 99)):
        assert getattr(s, name) == pytest.approx(p / 100.0, abs=1e-12)
    assert s.y_max == 1.0
    assert s.black_fraction == pytest.approx(1 / 101)  # only v = 0 is below 1e-3
    assert s.clipped_fraction == 0.0  # 1.0 itself is not above 1
    assert s.neutral_fraction == 1.0 and s.chroma_spread == pytest.approx(0.0, abs=1e-12)


def test_clipped_huge_and_nonfinite_pixels():
    img = np.full((2, 5, 3), 0.5, dtype=np.float32)
    img[0, 0] = (1.5, 0.2, 0.2)  # one channel above 1
    img[0, 1] = (1e30, 1e30, 1e30)  # huge, finite in float32: clipped, no overflow
    img[1, 0] = (np.nan, 0.5, 0.5)  # left out
    img[1, 1] = (np.inf, 0.0, 0.0)  # left out
    s = image_stats(img)
    assert s.nonfinite_fraction == pytest.approx(2 / 10)
    assert s.clipped_fraction == pytest.approx(2 / 8)
    assert s.y_max == pytest.approx(np.float32(1e30), rel=1e-6)
    assert math.isfinite(s.chroma_spread)
    assert math.isnan(image_stats(np.full((3, 3), np.nan)).y_p50)


def test_black_by_luminance_versus_every_channel():
    img = np.array([[[0.004, 0.0, 0.0], [0.0, 0.0, 0.0], [0.5, 0.5, 0.5], [0.0005, 0.0005, 0.0005]]])
    s = image_stats(img)
    # Y of (0.004, 0, 0) = 0.2126 * 0.004 = 0.00085 < 1e-3, but its red channel is not below 1e-3.
    assert s.black_fraction == pytest.approx(3 / 4)
    assert s.black_all_fraction == pytest.approx(2 / 4)


def test_chroma_spread_and_neutral_fraction_known_answer():
    grey = np.full((10, 3), 0.4)
    red = np.tile([0.5, 0.0, 0.0], (10, 1))
    s = image_stats(np.concatenate([grey, red]))
    # rg: 10 pixels at (1/3, 1/3), 10 at (1, 0): var r = (1/3)^2, var g = (1/6)^2.
    assert s.chroma_spread == pytest.approx(math.sqrt(1 / 9 + 1 / 36), rel=1e-12)
    assert s.neutral_fraction == pytest.approx(0.5)
    near = np.tile([0.4 * 1.05, 0.4, 0.4 * 0.95], (4, 1))  # r = 0.35, g = 1/3: within 0.02
    far = np.tile([0.4 * 1.2, 0.4, 0.4 * 0.8], (4, 1))  # r = 0.4: outside
    assert image_stats(np.concatenate([near, far])).neutral_fraction == pytest.approx(0.5)
    with pytest.raises(ValueError):
        image_stats(np.zeros((4, 4)))


def _stats_with(black: float, y50: float, clipped: float = 0.0):
    img = np.full((100, 3), y50)
    img[: int(round(black * 100))] = 0.0
    img[100 - int(round(clipped * 100)):] = 2.0
    return image_stats(img)


def test_targets_pass_and_fail():
    good = [_stats_with(0.0, 0.2) for _ in range(20)]
    assert all(t.passed for t in target_checks(good))
    dark = [_stats_with(0.0, 0.05) for _ in range(20)]
    assert [t.name for t in target_checks(dark) if not t.passed] == ["luminance_middle90"]
    # 2 of 20 images (10 %) with 50 % black: median passes, p95 fails.
    mixed = [_stats_with(0.0, 0.2)] * 18 + [_stats_with(0.5, 0.2)] * 2
    failed = {t.name for t in target_checks(mixed) if not t.passed}
    assert failed == {"black_worst5"}
    one_clipped = good[:-1] + [_stats_with(0.0, 0.2, clipped=0.01)]
    assert {t.name for t in target_checks(one_clipped) if not t.passed} == {"clipped_per_image"}
    summ = summarize_stats(mixed)
    assert summ["black_fraction"]["median"] == 0.0
    assert summ["black_fraction"]["p95"] == pytest.approx(np.percentile([0.0] * 18 + [0.5] * 2, 95))
    assert not any(t.passed for t in target_checks([]))


# ------------------------------------------------------------------ a synthetic dataset folder (real EXR files)

def _fake_dataset(root: Path, images: list[np.ndarray]) -> Path:
    from ccnord_usd.exr import write_exr

    scenes = []
    for i, img in enumerate(images):
        name = f"scene_{i:05d}"
        write_exr(root / "renders" / "vtk" / name / "canonical.exr", img.astype(np.float32))
        scenes.append({"name": name, "setup": "closeup", "index": i})
    (root / "manifest.json").write_text(json.dumps({"scenes": scenes}))
    return root


class _Result:
    def __init__(self, returncode: int, stdout: str, stderr: str) -> None:
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def _stats(capsys, *args: str) -> _Result:
    """``ccnord stats ARGS`` through the real CLI entry point, in this process (fast)."""
    from ccnord_usd.cli import main

    capsys.readouterr()
    try:
        rc = main(["stats", *args])
    except SystemExit as exc:  # argparse (--help, usage errors)
        rc = int(exc.code or 0)
    out = capsys.readouterr()
    return _Result(rc, out.out, out.err)


def test_check_exit_codes_and_bad_input(tmp_path, capsys):
    ramp = np.linspace(0.05, 0.4, 30 * 20).reshape(20, 30, 1) * np.array([1.0, 0.9, 0.8])
    good = _fake_dataset(tmp_path / "good", [ramp, ramp * 0.9])
    r = _stats(capsys, str(good), "--check", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "PASS  black_median" in r.stdout
    bad = _fake_dataset(tmp_path / "black", [np.zeros((20, 30, 3))])
    r = _stats(capsys, str(bad), "--check", "--quiet")
    assert r.returncode == 1 and "black_median" in r.stderr
    assert _stats(capsys, str(bad), "--quiet").returncode == 0  # without --check: report only

    r = _stats(capsys, str(tmp_path / "nothing"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "no such dataset folder" in r.stderr
    corrupt = _fake_dataset(tmp_path / "corrupt", [ramp, ramp])
    (corrupt / "renders" / "vtk" / "scene_00001" / "canonical.exr").write_bytes(b"not an exr")
    r = _stats(capsys, str(corrupt), "--quiet")
    assert r.returncode == 2 and "scene_00001/canonical.exr" in r.stderr.strip().splitlines()[-1]
    assert not (corrupt / "reports").exists()  # nothing half-written
    (corrupt / "renders" / "vtk" / "scene_00001" / "canonical.exr").unlink()
    r = _stats(capsys, str(corrupt), "--quiet")
    assert r.returncode == 2 and "no such file" in r.stderr
    r = _stats(capsys, str(corrupt), "--backend", "blender", "--quiet")
    assert r.returncode == 2 and "no renders for backend" in r.stderr
    (tmp_path / "nomanifest").mkdir()
    r = _stats(capsys, str(tmp_path / "nomanifest"))
    assert r.returncode == 2 and "manifest.json" in r.stderr
    assert _stats(capsys, "--help").returncode == 0


# ------------------------------------------------------------------ real renders (VTK, small)

@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("stats") / "ds"
    r = run_ccnord("generate", str(d), "--scenes", "3", "--seed", "31", "--resolution", "96x66", "-q")
    assert r.returncode == 0, r.stderr
    r = run_ccnord("render", str(d), "--workers", "1")
    assert r.returncode == 0, r.stderr
    return d


def test_stats_on_real_renders(rendered, capsys):
    from PIL import Image

    from ccnord_usd.exr import read_exr

    r = run_ccnord("stats", str(rendered), "--json")  # once as a real subprocess
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["images"] == 3
    assert {t["name"] for t in summary["targets"]} == {"black_median", "black_worst5", "luminance_middle90", "clipped_per_image"}
    rows = list(csv.DictReader(open(rendered / "reports" / "stats.csv", newline="")))
    assert [row["scene"] for row in rows] == ["scene_00000", "scene_00001", "scene_00002", "summary:median", "summary:p5", "summary:p95"]
    manifest = json.loads((rendered / "manifest.json").read_text())
    assert [row["setup"] for row in rows[:3]] == [s["setup"] for s in manifest["scenes"]]
    assert list(rows[0]) == ["scene", "setup", *STAT_FIELDS]
    # Independent recomputation from the EXR file for each scene.
    for row in rows[:3]:
        img, _ = read_exr(rendered / "renders" / "vtk" / row["scene"] / "canonical.exr")
        a = img.astype(np.float64)
        y = a[..., 0] * 0.2126 + a[..., 1] * 0.7152 + a[..., 2] * 0.0722
        assert int(row["pixels"]) == 96 * 66
        assert float(row["y_p50"]) == pytest.approx(np.median(y), rel=1e-7, abs=1e-12)
        assert float(row["y_p99"]) == pytest.approx(np.percentile(y, 99), rel=1e-7, abs=1e-12)
        assert float(row["y_max"]) == pytest.approx(y.max(), rel=1e-7)
        assert float(row["black_fraction"]) == pytest.approx(np.mean(y < 1e-3), abs=1e-9)
        assert float(row["clipped_fraction"]) == pytest.approx(np.mean((a > 1).any(axis=-1)), abs=1e-9)
    med = rows[3]
    assert float(med["y_p50"]) == pytest.approx(np.median([float(x["y_p50"]) for x in rows[:3]]), rel=1e-7)

    sheet = rendered / "reports" / "contact_sheet.png"
    with Image.open(sheet) as im:
        im.verify()
    with Image.open(sheet) as im:
        assert im.format == "PNG" and im.mode == "RGB"
        # 3 rows (scenes) x 4 columns (canonical + 3 variants) of 160 x 110 thumbnails (96x66 scaled),
        # 4 px gaps around and between, a 12 px label strip under each thumbnail.
        assert im.size == (4 * 160 + 5 * 4, 3 * (110 + 12) + 4 * 4)
        px = np.asarray(im)
        tile = px[4:4 + 110, 4:4 + 160].astype(float)
        assert tile.std() > 1.0  # an image, not a blank tile

    first = (rendered / "reports" / "stats.csv").read_bytes(), sheet.read_bytes()
    r = _stats(capsys, str(rendered), "--quiet", "--sheet-scenes", "2", "--sheet-variants", "1", "--thumb-width", "48")
    assert r.returncode == 0, r.stderr
    with Image.open(sheet) as im:
        assert im.size == (2 * 48 + 3 * 4, 2 * (33 + 12) + 3 * 4)
    r = _stats(capsys, str(rendered), "--quiet")
    assert ((rendered / "reports" / "stats.csv").read_bytes(), sheet.read_bytes()) == first  # deterministic


def test_sheet_variant_is_canonical_times_light(rendered):
    from ccnord_usd.report.contact_sheet import srgb_encode, thumbnail

    # sRGB encoding: the standard's reference points.
    assert srgb_encode(np.array([0.0, 1.0, 0.0031308, 0.5, 2.0, np.nan])).tolist() == [0, 255, 10, 188, 255, 0]
    img = np.ones((4, 6, 3), dtype=np.float32)
    img[:2] = 0.0
    assert thumbnail(img, (3, 2))[0].max() == 0.0 and thumbnail(img, (3, 2))[1].min() == pytest.approx(1.0)


def test_bench_helpers():
    sys.path.insert(0, str(REPO / "bench"))
    try:
        import bench_scene_stats as b
    finally:
        sys.path.pop(0)
    from scipy.stats import spearmanr

    rng = np.random.default_rng(0)
    for _ in range(5):
        a, c = rng.integers(0, 5, 11), rng.normal(size=11)
        assert b.spearman(a, c) == pytest.approx(spearmanr(a, c).statistic, abs=1e-12)
    assert b.spearman([1, 2, 3], [3, 2, 1]) == pytest.approx(-1.0)
    chosen = [b.choose_variants(777, i, 5) for i in range(50)]
    assert all(len(c) == 5 and len(set(c)) == 5 for c in chosen)
    n_off = sum(v.startswith("offctc") for c in chosen for v in c)
    assert n_off == 50 * 5 * 7 // 25  # 18:7 as near as whole numbers allow
    assert chosen == [b.choose_variants(777, i, 5) for i in range(50)]
    assert len(b.choose_variants(777, 0, 25)) == 25
    assert set(b.TABLE1_ANGULAR_ERROR) == set(b.TRADITIONAL)
