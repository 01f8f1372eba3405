"""NaN or Inf in an image that benchmark or export reads: one line naming the stored file it came from, exit 2.

A derived image has no file of its own; its error names the stored canonical image (or per-light render)
it is computed from, or the ground truth when the derivation itself overflows.  Real datasets (VTK renders,
EXR files edited with the project's EXR writer), real CLI.
"""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest

import ccnord_usd
from ccnord_usd.errors import InputError
from ccnord_usd.exr import read_exr, write_exr
from tests.faults.conftest import cli, error_lines


@pytest.fixture(scope="module")
def two_lights(tmp_path_factory) -> Path:
    """One generated two-light scene, canonical and cluster_00 (derived from the per-light renders), 40x28."""
    from ccnord_usd.cli import main

    d = tmp_path_factory.mktemp("nan") / "ml"
    assert main(["generate", str(d), "--scenes", "1", "--seed", "4", "--resolution", "40x28", "--lights", "2", "-q"]) == 0
    assert main(["render", str(d), "--workers", "1", "--variants", "canonical,cluster_00", "--json"]) == 0
    return d


def _poke(path: Path, value: float, count: int = 1) -> None:
    """Set the first ``count`` red values of an EXR to ``value`` (its header kept)."""
    img, header = read_exr(path)
    img = img.copy()
    img.reshape(-1, 3)[:count, 0] = value
    write_exr(path, img, {k: str(v) for k, v in header.items() if isinstance(k, str) and k.startswith("ccnord:")})


def _one_line(err: str) -> str:
    lines = error_lines(err)
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_nan_in_the_canonical_image_is_named_for_a_derived_variant(hand_rendered, tmp_path, capsys):
    d = tmp_path / "d"
    shutil.copytree(hand_rendered, d)
    canonical = d / "renders" / "vtk" / "scene_00001" / "canonical.exr"
    _poke(canonical, np.nan, 3)
    out = tmp_path / "out"
    rc, _, err = cli(capsys, "export", d, out, "--variants", "cluster_00", "--scenes", "1:2", "--quiet")
    assert rc == 2
    line = _one_line(err)
    assert f"{canonical}: 3 NaN/Inf value(s)" in line and "scene_00001 cluster_00 is derived" in line
    assert not out.exists()  # nothing written
    rc, _, err = cli(capsys, "benchmark", d, "--methods", "gray_world", "--quiet")
    assert rc == 2
    line = _one_line(err)
    assert str(canonical) in line and "3 NaN/Inf" in line and "is derived" in line
    assert not (d / "reports").exists()
    # the stored canonical row names its own file; the other scene is untouched and exports
    rc, _, err = cli(capsys, "export", d, out, "--variants", "canonical", "--quiet")
    assert rc == 2 and f"{canonical}: 3 NaN/Inf value(s) in the stored image of scene_00001 canonical" in _one_line(err)
    ds = ccnord_usd.open_dataset(d, scenes="0:1")
    assert all(np.isfinite(ds.finite_image(e)).all() for e in ds.entries)


def test_inf_in_a_per_light_render_is_named(two_lights, tmp_path, capsys):
    d = tmp_path / "ml"
    shutil.copytree(two_lights, d)
    light1 = d / "renders" / "vtk" / "scene_00000" / "canonical_light1.exr"
    _poke(light1, np.inf)
    rc, _, err = cli(capsys, "export", d, tmp_path / "out", "--variants", "cluster_00", "--quiet")
    assert rc == 2
    line = _one_line(err)
    assert line.split(": ")[2] == str(light1) and "1 NaN/Inf value(s)" in line and "scene_00000 cluster_00 is derived" in line


def test_an_overflowing_derivation_names_the_ground_truth(hand_rendered, tmp_path):
    d = tmp_path / "d"
    shutil.copytree(hand_rendered, d)
    canonical = d / "renders" / "vtk" / "scene_00000" / "canonical.exr"
    _poke(canonical, 4.0)  # finite, but 4 x 3e38 does not fit in float32
    gt = d / "renders" / "vtk" / "ground_truth.csv"
    with open(gt, newline="") as fh:
        rows = list(csv.DictReader(fh))
        fields = list(rows[0])
    for row in rows:
        if (row["scene"], row["variant"]) == ("scene_00000", "cluster_00"):
            row["r"] = "3e38"
    with open(gt, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fields)
        writer.writeheader()
        writer.writerows(rows)
    ds = ccnord_usd.open_dataset(d, variants="cluster_00", scenes="0:1")
    with np.errstate(over="ignore"):
        assert not np.isfinite(ds.image(ds.entries[0])).all()  # the plain reader keeps the values (NaN propagates)
        with pytest.raises(InputError) as info:
            ds.finite_image(ds.entries[0])
    msg = str(info.value)
    assert msg.startswith(f"{gt}: scene_00000 cluster_00 derived from {canonical}") and "overflow" in msg
    assert "largest input value 4" in msg and "\n" not in msg
