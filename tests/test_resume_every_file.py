"""``render``'s resume checks every file a scene's record claims, not only the variant images.

A file that a scene's ``record.json`` lists (a stored variant, a per-light white render of a
multi-light scene, an intrinsic pass) but whose bytes are no longer the recorded ones (replaced by
a 10x10 image, scaled) must be rendered again by the next ``render``, never reported "already
done"; afterwards the folder holds the bytes of an uninterrupted run.  Real CLI, USD, VTK and EXR.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.exr import read_exr, write_exr
from tests.conftest import run_ccnord


def _tree_bytes(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative path -> bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _render(d: Path, *extra: str) -> dict:
    r = run_ccnord("render", str(d), "--workers", "1", "--variants", "canonical,cluster_00,offctc_01", "--json", *extra)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def two_lights(tmp_path_factory) -> tuple[Path, dict[str, bytes]]:
    """A two-light dataset (1 scene, 40x28) rendered with the albedo pass, and its render folder's bytes."""
    d = tmp_path_factory.mktemp("resume") / "two"
    r = run_ccnord("generate", str(d), "--scenes", "1", "--seed", "4", "--resolution", "40x28", "--lights", "2", "-q")
    assert r.returncode == 0, r.stderr
    _render(d, "--passes", "albedo,shading")
    return d, _tree_bytes(d / "renders" / "vtk")


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _shrink(path: Path) -> None:
    """Replace an EXR by its top-left 10x10 pixels, keeping its ccnord header (a file from another render)."""
    img, header = read_exr(path)
    write_exr(path, np.ascontiguousarray(img[:10, :10]), _ccnord(header))


def _ccnord(header: dict) -> dict:
    return {k: v for k, v in header.items() if isinstance(k, str) and k.startswith("ccnord:")}


def test_an_untouched_dataset_is_all_skipped(two_lights, tmp_path):
    d = _copy(two_lights[0], tmp_path / "d")
    out = _render(d, "--passes", "albedo,shading")
    assert out["images_written"] == 0 and out["images_skipped"] == 1  # the canonical: the others are derived
    assert _tree_bytes(d / "renders" / "vtk") == two_lights[1]


def test_a_replaced_per_light_render_is_rendered_again(two_lights, tmp_path):
    d = _copy(two_lights[0], tmp_path / "d")
    path = d / "renders" / "vtk" / "scene_00000" / "canonical_light1.exr"
    _shrink(path)
    out = _render(d, "--passes", "albedo,shading")
    assert out["images_written"] == 1, out  # the canonical, mixed from the per-light renders, is made again
    assert read_exr(path)[0].shape == (28, 40, 3)
    assert _tree_bytes(d / "renders" / "vtk") == two_lights[1]


def test_a_scaled_per_light_render_is_rendered_again(two_lights, tmp_path):
    """Same size, other values (the header is the same too): only the hash tells."""
    d = _copy(two_lights[0], tmp_path / "d")
    path = d / "renders" / "vtk" / "scene_00000" / "canonical_light1.exr"
    img, header = read_exr(path)
    write_exr(path, img * np.float32(1.5), _ccnord(header))
    _render(d, "--passes", "albedo,shading")
    assert _tree_bytes(d / "renders" / "vtk") == two_lights[1]


def test_a_replaced_pass_is_rendered_again(two_lights, tmp_path):
    d = _copy(two_lights[0], tmp_path / "d")
    for name in ("albedo.exr", "shading_1.exr"):
        path = d / "renders" / "vtk" / "scene_00000" / name
        assert path.is_file()
        path.write_bytes(path.read_bytes()[:-7] + b"0000000")
    _render(d, "--passes", "albedo,shading")
    assert _tree_bytes(d / "renders" / "vtk") == two_lights[1]


def test_a_replaced_stored_variant_is_rendered_again(tmp_path):
    d = tmp_path / "one"
    r = run_ccnord("generate", str(d), "--scenes", "1", "--seed", "4", "--resolution", "40x28", "-q")
    assert r.returncode == 0, r.stderr
    _render(d, "--materialize", "--passes", "albedo")
    before = _tree_bytes(d / "renders" / "vtk")
    for name in ("canonical.exr", "cluster_00.exr"):
        _shrink(d / "renders" / "vtk" / "scene_00000" / name)
    out = _render(d, "--materialize", "--passes", "albedo")  # the record keeps its passes section too
    assert out["images_written"] == 2, out
    assert _tree_bytes(d / "renders" / "vtk") == before
