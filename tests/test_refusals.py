"""Bad input that used to escape as a bare ValueError (a traceback, exit 1) is one line naming the file, exit 2:
stored images whose size is not their scene's (the dataset reader, through ``benchmark`` and ``export``), and
stages the VTK backend refuses (the same error class as the Blender backend's).  Real CLI, USD, VTK and EXR."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.errors import InputError
from ccnord_usd.exr import read_exr, write_exr
from render_backends.base import BackendError, RenderOptions, StageInputError
from tests.conftest import REPO, run_ccnord

PLANE = REPO / "stages" / "examples" / "plane_point_light.usda"


def _shrink(path: Path) -> None:
    """Replace an EXR by its top-left 10x10 pixels (as a file from another render would be)."""
    img, _ = read_exr(path)
    write_exr(path, np.ascontiguousarray(img[:10, :10]), {})


def _refused(r, path: Path) -> str:
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr and "ValueError" not in r.stderr, r.stderr
    assert str(path) in lines[0] and "10x10" in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def datasets(tmp_path_factory) -> tuple[Path, Path]:
    """(one-light dataset with every variant stored, two-light dataset with its per-light renders), 40x28."""
    root = tmp_path_factory.mktemp("refusals")
    one, two = root / "one", root / "two"
    for args in (("generate", str(one), "--scenes", "1", "--seed", "4", "--resolution", "40x28", "-q"),
                 ("render", str(one), "--workers", "1", "--variants", "canonical,cluster_00,offctc_01", "--materialize"),
                 ("generate", str(two), "--scenes", "1", "--seed", "4", "--resolution", "40x28", "--lights", "2", "-q"),
                 ("render", str(two), "--workers", "1", "--variants", "canonical,cluster_00,offctc_01")):
        r = run_ccnord(*args)
        assert r.returncode == 0, r.stderr
    return one, two


def test_a_stored_variant_of_another_size_is_refused_by_benchmark_and_export(datasets, tmp_path):
    d = tmp_path / "one"
    shutil.copytree(datasets[0], d)
    bad = d / "renders" / "vtk" / "scene_00000" / "cluster_00.exr"
    _shrink(bad)
    line = _refused(run_ccnord("benchmark", str(d), "--methods", "gray_world", "--quiet"), bad)
    assert "the canonical image of scene_00000 is 40x28" in line
    assert not (d / "reports").exists()  # nothing written
    _refused(run_ccnord("export", str(d), str(tmp_path / "out"), "--quiet"), bad)


def test_a_per_light_render_of_another_size_is_refused_by_benchmark_and_export(datasets, tmp_path):
    d = tmp_path / "two"
    shutil.copytree(datasets[1], d)
    bad = d / "renders" / "vtk" / "scene_00000" / "canonical_light1.exr"
    assert bad.is_file()
    _shrink(bad)
    line = _refused(run_ccnord("benchmark", str(d), "--methods", "gray_world", "--quiet"), bad)
    assert "is 40x28" in line and "ccnord verify" in line
    assert not (d / "reports").exists()
    _refused(run_ccnord("export", str(d), str(tmp_path / "out"), "--quiet"), bad)
    # the reader gives the same error to a library user
    from ccnord_usd import open_dataset

    ds = open_dataset(d, variants="cluster_00")
    with pytest.raises(InputError, match="canonical_light1.exr: image is 10x10"):
        ds[0]


def test_the_vtk_backend_refuses_a_bad_stage_with_the_error_class_of_the_other_backends(tmp_path):
    """A stage with a non-positive focal length: render() and render_passes() raise StageInputError (an
    InputError and a BackendError, as the Blender backend's refusals; still a ValueError) on one line naming
    the file; render-stage says the same in one line, exit 2."""
    from render_backends.vtk_backend.backend import VTKBackend
    from render_backends.vtk_backend.passes import render_passes

    bad = tmp_path / "bad_camera.usda"
    bad.write_text(PLANE.read_text(encoding="utf-8").replace("float focalLength = 0.35", "float focalLength = -0.35"),
                   encoding="utf-8")
    backend = VTKBackend()
    try:
        for call in (lambda: backend.render(bad, None, RenderOptions(resolution=(16, 12), supersampling=1)),
                     lambda: render_passes(backend, bad, None, RenderOptions(resolution=(16, 12), supersampling=1),
                                           ("albedo",))):
            with pytest.raises(StageInputError) as info:
                call()
            assert isinstance(info.value, InputError) and isinstance(info.value, BackendError)
            assert isinstance(info.value, ValueError)
            message = str(info.value)
            assert message.startswith(str(bad)) and "focalLength" in message and "\n" not in message
        image = backend.render(PLANE, None, RenderOptions(resolution=(16, 12), supersampling=1))  # still usable
        assert image.shape == (12, 16, 3) and float(image.max()) > 0.0
    finally:
        backend.close()
    r = run_ccnord("render-stage", str(bad), "-o", str(tmp_path / "o.exr"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and str(bad) in r.stderr, r.stderr
    assert not (tmp_path / "o.exr").exists()
