"""The storage model and the dataset reader on a real generated dataset rendered with VTK.

One generated dataset (2 scenes, all 26 variants, small resolution) is rendered twice: with
``--materialize`` (every variant's file) and without (canonical images only).  The reader's
derived images must equal the materialized files bit for bit, noisy ones included; ``verify``
must prove the stored files, the ground truth and the derived variants, and catch tampering.
"""

from __future__ import annotations

import csv
import json
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest

import ccnord_usd
from ccnord_usd.errors import InputError
from ccnord_usd.exr import read_exr
from ccnord_usd.illuminants.types import VARIANT_NAMES
from ccnord_usd.render.pipeline import format_rgb
from render_backends.base import RenderOptions

OPTIONS = RenderOptions(supersampling=1, resolution=(48, 34))


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    """(plain, materialized): the same generated dataset rendered both ways."""
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.render.pipeline import render_dataset
    from ccnord_usd.spec import spec_from_recipe

    base = tmp_path_factory.mktemp("reader")
    plain = base / "plain"
    generate_dataset(plain, spec_from_recipe(11, 2, resolution=(48, 34)), quiet=True)
    mat = base / "mat"
    shutil.copytree(plain, mat)
    s1 = render_dataset(plain, options=OPTIONS, workers=1, quiet=True)
    s2 = render_dataset(mat, options=OPTIONS, workers=1, quiet=True, materialize=True)
    assert (s1.images_written, s1.images_derived) == (2, 50)
    assert (s2.images_written, s2.images_derived) == (52, 0)
    return plain, mat


def test_plain_render_stores_only_the_canonical_images(datasets):
    plain, _ = datasets
    folder = plain / "renders" / "vtk"
    for scene in ("scene_00000", "scene_00001"):
        assert sorted(p.name for p in (folder / scene).iterdir()) == ["canonical.exr", "record.json"]
    with open(folder / "ground_truth.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 52 and list(rows[0]) == ["scene", "variant", "file", "r", "g", "b", "noise_variance", "noise_seed"]
    assert all((r["file"] == "") == (r["variant"] != "canonical") for r in rows)
    record = json.loads((folder / "images.json").read_text())
    assert sorted(record["images"]) == [f"renders/vtk/scene_0000{k}/canonical.exr" for k in range(2)]
    assert sorted(record["derived"]["scene_00001"]["variants"]) == sorted(VARIANT_NAMES[1:])


def test_derived_images_equal_materialized_files_bit_for_bit(datasets):
    plain, mat = datasets
    ds = ccnord_usd.open_dataset(plain)
    assert len(ds) == 52
    noisy = 0
    for rec in ds:
        f = mat / "renders" / "vtk" / rec["scene"] / f"{rec['variant']}.exr"
        pixels, header = read_exr(f)
        assert rec["image"].dtype == np.float32 and rec["image"].shape == (34, 48, 3)
        assert np.array_equal(rec["image"], pixels), (rec["scene"], rec["variant"])
        assert rec["stored"] == (rec["variant"] == "canonical")
        assert header["ccnord:illuminant"] == format_rgb(rec["illuminant"])
        assert header["ccnord:noise_seed"] == ("" if rec["noise_seed"] is None else str(rec["noise_seed"]))
        noisy += rec["noise_variance"] > 0
    assert noisy > 0, "the dataset has no noisy variant: the noise path is not exercised"
    # the materialized dataset reads the same through its files
    dm = ccnord_usd.open_dataset(mat)
    assert all(r["stored"] for r in dm)
    assert np.array_equal(dm["scene_00001", "offctc_06"]["image"], ds["scene_00001", "offctc_06"]["image"])


def test_indexing_filters_and_pickling(datasets):
    plain, _ = datasets
    ds = ccnord_usd.open_dataset(plain)
    first, last = ds[0], ds[-1]
    assert (first["scene"], first["variant"]) == ("scene_00000", "canonical")
    assert (last["scene"], last["variant"]) == ("scene_00001", "offctc_06")
    rec = ds["scene_00001", "cluster_03"]
    for key in ("image", "illuminant", "canonical", "scene", "variant", "noise_variance", "noise_seed", "setup"):
        assert key in rec
    assert rec["setup"] in ("closeup", "indoor")
    assert not rec["canonical"].flags.writeable and rec["image"].flags.writeable
    with pytest.raises(KeyError):
        ds["scene_00001", "cluster_99"]
    with pytest.raises(IndexError):
        ds[52]
    assert len(ds.filter(family="cluster")) == 36 and len(ds.filter(family="offctc")) == 14
    assert len(ds.filter(scenes="1:")) == 26 and len(ds.filter(scenes=(0, 1))) == 26
    noisy, clean = ds.filter(noise="noisy"), ds.filter(noise="clean")
    assert len(noisy) + len(clean) == 52 and all(r["noise_variance"] > 0 for r in noisy)
    setup = ds[0]["setup"]
    assert all(r["setup"] == setup for r in ds.filter(setup=setup))
    assert len(ds.filter(include_canonical=False)) == 50
    assert len(ccnord_usd.open_dataset(plain, variants="canonical,offctc_00")) == 4
    with pytest.raises(InputError):
        ds.filter(scenes="3-4")
    again = pickle.loads(pickle.dumps(ds))
    assert np.array_equal(again[7]["image"], ds[7]["image"])


def test_materialized_then_plain_rerun_removes_the_copies_and_matches_a_fresh_run(datasets, tmp_path):
    from ccnord_usd.render.pipeline import render_dataset

    plain, mat = datasets
    again = tmp_path / "again"
    shutil.copytree(mat, again)
    s = render_dataset(again, options=OPTIONS, workers=1, quiet=True)
    assert (s.images_written, s.images_skipped, s.images_derived) == (0, 2, 50)
    for name in ("images.json", "ground_truth.csv"):
        assert (again / "renders" / "vtk" / name).read_bytes() == (plain / "renders" / "vtk" / name).read_bytes()
    assert sorted(p.name for p in (again / "renders" / "vtk" / "scene_00000").iterdir()) == ["canonical.exr", "record.json"]


def _verify(root: Path):
    from ccnord_usd.verify import verify_dataset

    return verify_dataset(root)


def test_verify_proves_stored_and_derived_and_catches_tampering(datasets, tmp_path):
    plain, _ = datasets
    d = tmp_path / "v"
    shutil.copytree(plain, d)
    ok = _verify(d)
    assert ok.ok, ok.to_json()
    folder = d / "renders" / "vtk"
    # a tampered stored canonical
    can = folder / "scene_00001" / "canonical.exr"
    original = can.read_bytes()
    data = bytearray(original)
    data[-50] ^= 0x01
    can.write_bytes(bytes(data))
    rep = _verify(d)
    assert "renders/vtk/scene_00001/canonical.exr" in rep.differing
    assert any("scene_00001/cluster_00 (derived)" in x for x in rep.differing)
    can.write_bytes(original)
    # a tampered ground-truth row (a noise seed): the recorded hash catches it ...
    gt = folder / "ground_truth.csv"
    text = gt.read_text()
    rows = text.splitlines()
    k = next(i for i, r in enumerate(rows) if r.split(",")[-1].isdigit())
    cells = rows[k].split(",")
    cells[-1] = str(int(cells[-1]) + 1)
    rows[k] = ",".join(cells)
    gt.write_text("\n".join(rows) + "\n")
    rep = _verify(d)
    assert "renders/vtk/ground_truth.csv" in rep.differing
    # ... and so do the stage and the probe when the manifest's hash is forged to match
    import hashlib

    from ccnord_usd.manifest import load_manifest, write_manifest

    m = load_manifest(d)
    m["renders"]["vtk"]["ground_truth"]["sha256"] = hashlib.sha256(gt.read_bytes()).hexdigest()
    write_manifest(d, m)
    rep = _verify(d)
    scene, variant = cells[0], cells[1]
    assert any(f"{scene} {variant}: colour or noise differs from the stage" in x for x in rep.differing), rep.differing
    assert any(f"{scene}/{variant} (derived)" in x for x in rep.differing)


def test_reader_errors_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="no such dataset folder"):
        ccnord_usd.open_dataset(tmp_path / "missing")
    (tmp_path / "d" / "renders" / "vtk").mkdir(parents=True)
    with pytest.raises(InputError, match="ground_truth.csv"):
        ccnord_usd.open_dataset(tmp_path / "d")
    (tmp_path / "d" / "renders" / "vtk" / "ground_truth.csv").write_text(
        "scene,variant,file,r,g,b,noise_variance,noise_seed\nscene_00000,cluster_00,,1,0.5,0.2,0,\n")
    with pytest.raises(InputError, match="stores no canonical image"):
        ccnord_usd.open_dataset(tmp_path / "d")
