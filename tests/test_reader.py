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


# --- verify_renders in process on a one-scene dataset (issue 16) ------------------------------------------
# Each check of ccnord_usd.verify.verify_renders against a tampered copy, without regenerating (milliseconds
# each, so that mutation testing can run them once per mutant).

GT = "renders/vtk/ground_truth.csv"
CANON = "renders/vtk/scene_00000/canonical.exr"
DERIVED = [f"renders/vtk/scene_00000/{v} (derived)" for v in sorted(VARIANT_NAMES[1:])]


@pytest.fixture(scope="module")
def one_rendered(tmp_path_factory):
    """One generated scene (16x12) rendered with VTK, canonical image stored, 25 variants derived."""
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.render.pipeline import render_dataset
    from ccnord_usd.spec import spec_from_recipe

    d = tmp_path_factory.mktemp("one_rendered") / "ds"
    generate_dataset(d, spec_from_recipe(11, 1, resolution=(16, 12), texture_size=32), quiet=True)
    render_dataset(d, options=RenderOptions(supersampling=1, resolution=(16, 12)), workers=1, quiet=True)
    return d


def _renders_report(d: Path, record: dict | None = None):
    from ccnord_usd.manifest import load_manifest
    from ccnord_usd.verify import VerifyReport, verify_renders

    report = VerifyReport()
    verify_renders(d, "vtk", load_manifest(d)["renders"]["vtk"] if record is None else record, report)
    return report


def _forge_gt(d: Path, edit) -> None:
    """Edit ground_truth.csv rows (list of cell lists, header first) and record the new hash in the manifest."""
    import hashlib

    from ccnord_usd.manifest import load_manifest, write_manifest

    path = d / GT
    rows = [line.split(",") for line in path.read_text().splitlines()]
    rows = edit(rows)
    path.write_text("\n".join(",".join(r) for r in rows) + "\n")
    m = load_manifest(d)
    m["renders"]["vtk"]["ground_truth"]["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    write_manifest(d, m)


def _record(d: Path) -> dict:
    from ccnord_usd.manifest import load_manifest

    return load_manifest(d)["renders"]["vtk"]


def test_verify_renders_counts_each_image_the_ground_truth_each_scene_and_each_derived_variant(one_rendered, tmp_path):
    d = tmp_path / "d"
    shutil.copytree(one_rendered, d)
    rep = _renders_report(d)
    # 1 stored image + 1 ground-truth file + 1 scene's rows against its stage + 25 derived variants
    assert (rep.ok, rep.checked, rep.differing, rep.missing) == (True, 28, [], [])
    from ccnord_usd.verify import verify_dataset

    full = verify_dataset(d)  # the renders section is not part of the regenerated manifest
    assert full.ok and full.checked == len(_manifest_files(d)) + 1 + 28, full.to_json()


def _manifest_files(d: Path) -> dict:
    from ccnord_usd.manifest import load_manifest

    return load_manifest(d)["files"]


def test_verify_renders_a_changed_or_missing_canonical_and_what_follows(one_rendered, tmp_path):
    d = tmp_path / "d"
    shutil.copytree(one_rendered, d)
    data = bytearray((d / CANON).read_bytes())
    data[-50] ^= 0x01
    (d / CANON).write_bytes(bytes(data))
    rep = _renders_report(d)
    # the stored file differs, so every variant derived from it does too (it is not re-derived)
    assert rep.differing == [CANON, *DERIVED] and rep.missing == [] and rep.checked == 28
    (d / CANON).unlink()
    rep = _renders_report(d)
    assert rep.missing == [CANON]
    assert len(rep.differing) == 1 and rep.differing[0].startswith(f"{GT} (") and "does not exist" in rep.differing[0]


def test_verify_renders_the_ground_truth_file_missing_or_changed(one_rendered, tmp_path):
    d = tmp_path / "d"
    shutil.copytree(one_rendered, d)
    gt = (d / GT).read_bytes()
    (d / GT).write_bytes(gt + b"\n")
    rep = _renders_report(d)
    assert (rep.differing, rep.missing, rep.checked) == ([GT], [], 2)  # stops at the ground truth
    (d / GT).unlink()
    rep = _renders_report(d)
    assert (rep.differing, rep.missing, rep.checked) == ([], [GT], 2)
    (d / GT).write_bytes(gt)
    # defaults of a record: folder renders/<backend>, file ground_truth.csv; no ground truth: images only
    record = _record(d)
    assert _renders_report(d, {k: v for k, v in record.items() if k != "folder"}).checked == 28
    assert _renders_report(d, {**record, "ground_truth": {"sha256": record["ground_truth"]["sha256"]}}).ok
    old = _renders_report(d, {k: v for k, v in record.items() if k != "ground_truth"})
    assert (old.ok, old.checked) == (True, 1)
    (d / CANON).write_bytes(b"")
    old = _renders_report(d, {k: v for k, v in record.items() if k != "ground_truth"})
    assert old.differing == [CANON]


@pytest.mark.parametrize("column,value", [(3, "0.5"), (5, "0.25"), (6, "0.0001"), (7, "12345")])
def test_verify_renders_a_forged_row_against_its_stage_and_its_probe(one_rendered, tmp_path, column, value):
    """A ground-truth row edited (colour r or b, noise variance or seed) with its hash forged to match is
    caught twice: it differs from what the stage says, and re-deriving with it misses the recorded probe."""
    d = tmp_path / "d"
    shutil.copytree(one_rendered, d)
    noisy = column == 7

    def edit(rows):
        k = next(i for i, r in enumerate(rows) if r[1] != "canonical" and i > 0 and (r[7] != "") == noisy)
        edit.variant = rows[k][1]
        rows[k][column] = value
        if column == 6:
            rows[k][7] = "77"  # a noise variance needs a seed
        return rows

    _forge_gt(d, edit)
    rep = _renders_report(d)
    v = edit.variant
    assert rep.differing == [f"{GT} (scene_00000 {v}: colour or noise differs from the stage)",
                             f"renders/vtk/scene_00000/{v} (derived)"], rep.differing
    assert rep.missing == []


def test_verify_renders_derived_rows_and_manifest_entries_that_do_not_match(one_rendered, tmp_path):
    from ccnord_usd.manifest import load_manifest, write_manifest

    d = tmp_path / "d"
    shutil.copytree(one_rendered, d)
    good = load_manifest(d)
    # a derived variant the manifest does not list
    m = json.loads(json.dumps(good))
    del m["renders"]["vtk"]["derived"]["scene_00000"]["variants"]["cluster_03"]
    rep = _renders_report(d, m["renders"]["vtk"])
    assert rep.differing == [f"{GT} (scene_00000 cluster_03: derived row not in the manifest)"] and rep.checked == 27
    # a forged probe
    m = json.loads(json.dumps(good))
    m["renders"]["vtk"]["derived"]["scene_00000"]["variants"]["cluster_05"] = "0" * 64
    rep = _renders_report(d, m["renders"]["vtk"])
    assert rep.differing == ["renders/vtk/scene_00000/cluster_05 (derived)"] and rep.missing == []
    # derived from a file that is not a stored, recorded image: every variant is missing its base
    for base in ("renders/vtk/scene_00000/other.exr", ""):
        m = json.loads(json.dumps(good))
        m["renders"]["vtk"]["derived"]["scene_00000"]["from"] = base
        rep = _renders_report(d, m["renders"]["vtk"])
        assert rep.missing == DERIVED and rep.differing == []
    m = json.loads(json.dumps(good))
    del m["renders"]["vtk"]["images"][CANON]
    rep = _renders_report(d, m["renders"]["vtk"])
    assert rep.missing == DERIVED and rep.differing == [] and rep.checked == 27
    # a listed variant without a row, and a derived row that names a file
    write_manifest(d, good)
    _forge_gt(d, lambda rows: [r for r in rows if r[1] != "cluster_04"])
    rep = _renders_report(d)
    assert rep.missing == ["renders/vtk/scene_00000/cluster_04 (derived)"] and rep.differing == []
    shutil.copy2(one_rendered / GT, d / GT)
    write_manifest(d, good)

    def name_a_file(rows):
        k = next(i for i, r in enumerate(rows) if r[1] == "cluster_06")
        rows[k][2] = CANON
        return rows

    _forge_gt(d, name_a_file)
    rep = _renders_report(d)
    assert rep.differing == ["renders/vtk/scene_00000/cluster_06 (derived)"] and rep.missing == []


def test_verify_renders_rows_whose_stage_is_gone_or_unreadable(one_rendered, tmp_path):
    d = tmp_path / "d"
    shutil.copytree(one_rendered, d)
    stage = d / "stages" / "scene_00000.usda"
    text = stage.read_bytes()
    stage.rename(d / "stages" / "scene_00001.usda")
    rep = _renders_report(d)
    assert f"{GT} (scene_00000: no such stage)" in rep.differing
    (d / "stages" / "scene_00001.usda").unlink()
    assert _renders_report(d).differing == []  # no stages at all: verify_dataset reports them missing
    stage.write_text("#usda 1.0\n")
    rep = _renders_report(d)
    assert len(rep.differing) == 1 and rep.differing[0].startswith(f"{GT} (scene_00000: ") and rep.missing == []
    stage.write_bytes(text)
    assert _renders_report(d).ok
