"""``ccnord export`` on a real rendered dataset (hand-written stages, VTK): round trips, resume, refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import ccnord_usd
from ccnord_usd.cli.export import read_png16
from ccnord_usd.exr import read_exr
from render_backends.base import RenderOptions
from tests.conftest import run_ccnord
from tests.test_render_pipeline import make_dataset


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    from ccnord_usd.render.pipeline import render_dataset

    root = make_dataset(tmp_path_factory.mktemp("export") / "d", 2)
    render_dataset(root, options=RenderOptions(supersampling=1, resolution=(40, 28)), workers=1, quiet=True)
    return root


def test_exr_export_is_bit_exact_and_resumes(rendered, tmp_path):
    out = tmp_path / "exr"
    r = run_ccnord("export", str(rendered), str(out), "--variants", "all", "--format", "exr", "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert (info["images"], info["written"], info["skipped"]) == (8, 8, 0)
    ds = ccnord_usd.open_dataset(rendered)
    for rec in ds:
        pixels, header = read_exr(out / rec["scene"] / f"{rec['variant']}.exr")
        assert np.array_equal(pixels, rec["image"])
        assert header["ccnord:variant"] == rec["variant"]
    assert sorted(json.loads((out / "export.json").read_text())["files"]) == sorted(f"{s}/{v}.exr" for s, v in ds.keys())
    # resume: a deleted file is rewritten, the others are kept; temporaries are removed
    (out / "scene_00001" / "offctc_00.exr").unlink()
    (out / "scene_00000" / ".tmp-x-1.exr").write_bytes(b"partial")
    stamp = (out / "scene_00000" / "cluster_00.exr").stat().st_mtime_ns
    r = run_ccnord("export", str(rendered), str(out), "--variants", "all", "--format", "exr", "--json")
    info = json.loads(r.stdout)
    assert (info["written"], info["skipped"], info["temporaries_removed"]) == (1, 7, 1)
    assert (out / "scene_00000" / "cluster_00.exr").stat().st_mtime_ns == stamp
    # another selection into the same folder is refused without --force, nothing written
    r = run_ccnord("export", str(rendered), str(out), "--variants", "cluster", "--format", "png16")
    assert r.returncode == 2 and "another export" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not list(out.rglob("*.png"))


def test_png16_round_trips_within_its_quantisation_step(rendered, tmp_path):
    out = tmp_path / "png"
    r = run_ccnord("export", str(rendered), str(out), "--variants", "cluster_01,offctc_00", "--format", "png16", "--scenes", "1:2")
    assert r.returncode == 0, r.stderr
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*.png")) == ["scene_00001/cluster_01.png", "scene_00001/offctc_00.png"]
    ds = ccnord_usd.open_dataset(rendered)
    for variant in ("cluster_01", "offctc_00"):
        want = np.clip(ds["scene_00001", variant]["image"].astype(np.float64), 0.0, 1.0)
        got = read_png16(out / "scene_00001" / f"{variant}.png")
        assert got.shape == want.shape
        assert np.abs(got - want).max() <= 0.5 / 65535 + 1e-12
    # negatives and values above 1 are clipped to codes 0 and 65535
    from ccnord_usd.cli.export import png16_codes

    assert png16_codes(np.array([[[-0.01, 0.5, 1.7]]])).tolist() == [[[0, 32768, 65535]]]
    from PIL import Image

    with Image.open(out / "scene_00001" / "cluster_01.png") as im:  # a valid PNG for other readers
        assert im.size == (40, 28) and im.text["ccnord:scale"] == "1/65535"


def test_export_errors(rendered, tmp_path):
    r = run_ccnord("export", "--help")
    assert r.returncode == 0 and "png16" in r.stdout
    cases = [
        (["--format", "tiff"], "invalid choice"),
        (["--scenes", "x"], "expected A:B"),
        (["--variants", "cluster_99"], "selects no image"),
    ]
    for extra, message in cases:
        r = run_ccnord("export", str(rendered), str(tmp_path / "o"), *extra)
        assert r.returncode == 2 and message in r.stderr, r.stderr
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())  # nothing written (the lock may leave the folder)
    r = run_ccnord("export", str(rendered), str(rendered / "renders" / "vtk" / "x"))
    assert r.returncode == 2 and "refused" in r.stderr
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "mine.txt").write_text("user file")
    r = run_ccnord("export", str(rendered), str(tmp_path / "full"))
    assert r.returncode == 2 and "not empty" in r.stderr
    assert sorted(p.name for p in (tmp_path / "full").iterdir()) == ["mine.txt"]
