"""Reports per render folder (ccnord_usd/report/folders.py): the vtk renders keep DIR/reports/, another backend
writes DIR/reports/<backend>/, and a report of other renders is never overwritten silently.  Real CLI, real VTK and
real Blender renders of one generated dataset."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from ccnord_usd.dataset_files import removable_files
from ccnord_usd.report.folders import report_renders, reports_folder
from render_backends.blender_backend.backend import DEFAULT_PYTHON, ENV_VAR
from tests.conftest import run_ccnord

needs_blender = pytest.mark.skipif(not DEFAULT_PYTHON.is_file() and not os.environ.get(ENV_VAR),
                                   reason=f"Blender venv {DEFAULT_PYTHON} absent (bin/setup creates it) and ${ENV_VAR} unset")
VARIANTS = "canonical,cluster_00,offctc_00"


@pytest.fixture(scope="module")
def two_backends(tmp_path_factory) -> Path:
    """A 2-scene dataset at 48x32 rendered by VTK and by Blender (4 samples)."""
    if not DEFAULT_PYTHON.is_file() and not os.environ.get(ENV_VAR):
        pytest.skip("Blender venv absent")
    d = tmp_path_factory.mktemp("reports") / "d"
    for args in (("generate", str(d), "--scenes", "2", "--seed", "3", "--resolution", "48x32", "-q"),
                 ("render", str(d), "--workers", "1", "--variants", VARIANTS),
                 ("render", str(d), "--workers", "1", "--variants", VARIANTS, "--backend", "blender", "--samples", "4")):
        r = run_ccnord(*args)
        assert r.returncode == 0, r.stderr
    return d


def _one_line_error(r, *parts: str) -> None:
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for p in parts:
        assert p in lines[0], lines[0]


def test_reports_folder_keeps_reports_for_the_default_backend_only(tmp_path):
    assert reports_folder(tmp_path, "vtk") == tmp_path / "reports"
    assert reports_folder(tmp_path, "blender") == tmp_path / "reports" / "blender"
    assert reports_folder(tmp_path, "vtk-spectral-sony") == tmp_path / "reports" / "vtk-spectral-sony"
    md = tmp_path / "a.md"
    md.write_text("# Colour-constancy benchmark: x (blender renders)\n\nrest (vtk renders)\n", encoding="utf-8")
    assert report_renders(md) == "blender"  # the title line only
    md.write_text("# Scene statistics: my (odd) name (vtk-spectral-c canonical renders, 4 images)\n", encoding="utf-8")
    assert report_renders(md) == "vtk-spectral-c"
    md.write_bytes(b"\xff\xfe not utf-8\n")
    assert report_renders(md) is None and report_renders(tmp_path / "missing.md") is None


@needs_blender
def test_benchmark_and_stats_of_two_backends_write_two_folders(two_backends):
    d = two_backends
    for cmd in (("benchmark", str(d), "--methods", "gray_world,gray_edge_1"), ("stats", str(d), "--sheet-scenes", "1")):
        r = run_ccnord(*cmd)
        assert r.returncode == 0, r.stderr
    vtk = {n: (d / "reports" / n).read_bytes() for n in ("benchmark.md", "benchmark.csv", "per_image.csv", "stats.md", "stats.csv")}
    for cmd in (("benchmark", str(d), "--methods", "gray_world,gray_edge_1", "--backend", "blender"),
                ("stats", str(d), "--sheet-scenes", "1", "--backend", "blender")):
        r = run_ccnord(*cmd)
        assert r.returncode == 0, r.stderr
        assert str(d / "reports" / "blender") in r.stdout
    for name, data in vtk.items():  # the vtk reports are untouched by the blender runs
        assert (d / "reports" / name).read_bytes() == data, name
    own = d / "reports" / "blender"
    assert {"benchmark.md", "benchmark.csv", "per_image.csv", "error_vs_runtime.png", "stats.md", "stats.csv",
            "contact_sheet.png"} <= {p.name for p in own.iterdir()}
    assert report_renders(own / "benchmark.md") == "blender" and report_renders(own / "stats.md") == "blender"
    assert report_renders(d / "reports" / "benchmark.md") == "vtk" and report_renders(d / "reports" / "stats.md") == "vtk"
    assert (own / "per_image.csv").read_bytes() != vtk["per_image.csv"]  # other pixels, other estimates
    # generate --force removes every backend's reports (they are the dataset's own files)
    listed = set(removable_files(d))
    assert {f"reports/blender/{n}" for n in ("benchmark.md", "stats.md", "contact_sheet.png")} <= listed
    assert {"reports/benchmark.md", "reports/stats.csv"} <= listed


@needs_blender
def test_a_report_of_other_renders_is_refused_before_work_and_replaced_with_force(two_backends, tmp_path):
    """A blender report in DIR/reports/ (as a run before per-backend folders left it): the vtk benchmark and
    stats refuse it in one line, exit 2, and leave every file as it was; --force replaces it."""
    d = tmp_path / "d"
    shutil.copytree(two_backends, d)
    for cmd in (("benchmark", str(d), "--methods", "gray_world", "--backend", "blender"),
                ("stats", str(d), "--sheet-scenes", "0", "--backend", "blender")):
        assert run_ccnord(*cmd).returncode == 0
    reports = d / "reports"
    for name in ("benchmark.md", "stats.md"):
        shutil.copyfile(reports / "blender" / name, reports / name)  # the old layout: blender's report in reports/
    for cmd, name in ((("benchmark", str(d), "--methods", "gray_world"), "benchmark.md"),
                      (("stats", str(d), "--sheet-scenes", "0"), "stats.md")):
        before = {p: p.read_bytes() for p in reports.rglob("*") if p.is_file()}
        r = run_ccnord(*cmd)
        _one_line_error(r, str(reports / name), "'blender'", str(reports / "blender"), "--force")
        assert {p: p.read_bytes() for p in reports.rglob("*") if p.is_file()} == before
        r = run_ccnord(*cmd, "--force")
        assert r.returncode == 0, r.stderr
        assert report_renders(reports / name) == "vtk"
    # the blender run finds its own reports in its own folder and rewrites them without --force
    r = run_ccnord("benchmark", str(d), "--methods", "gray_world", "--backend", "blender")
    assert r.returncode == 0, r.stderr


def test_a_markdown_report_that_names_no_renders_is_overwritten(tmp_path):
    """Only a title naming other renders stops a run; a user's unrelated notes.md is never looked at, and a
    reports/benchmark.md without such a title (hand-written) is replaced as before."""
    from ccnord_usd.report.folders import check_report_replaces_own

    md = tmp_path / "reports" / "benchmark.md"
    md.parent.mkdir()
    md.write_text("my own notes\n", encoding="utf-8")
    check_report_replaces_own(tmp_path, "vtk", md, force=False)
    md.write_text("# Colour-constancy benchmark: d (vtk renders)\n", encoding="utf-8")
    check_report_replaces_own(tmp_path, "vtk", md, force=False)
    from ccnord_usd.errors import InputError

    with pytest.raises(InputError, match="'vtk' renders, not of 'blender'"):
        check_report_replaces_own(tmp_path, "blender", md, force=False)
    check_report_replaces_own(tmp_path, "blender", md, force=True)
