"""A failed or interrupted ``ccnord export`` keeps its finished files, leaves nothing half-made, and its rerun resumes.

Real rendered dataset (hand-written stages, VTK), real EXR files; the faults are a stored canonical image
made unreadable (real bad input) and a real SIGINT raised while the export runs.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
from pathlib import Path

import pytest

from ccnord_usd.errors import InputError
from ccnord_usd.hashing import sha256_file
from tests.faults.conftest import cli, error_lines


@pytest.fixture()
def ds_copy(hand_rendered, tmp_path) -> Path:
    d = tmp_path / "ds"
    shutil.copytree(hand_rendered, d)
    return d


def _canonical(ds: Path, scene: str) -> Path:
    return ds / "renders" / "vtk" / scene / "canonical.exr"


def _check_tidy(out: Path) -> dict[str, str]:
    """No temporary, no lock, no empty folder under ``out``; every recorded file exists with its hash.
    Returns the record's files."""
    assert not list(out.rglob(".tmp-*")) and not (out / ".ccnord-lock").exists()
    assert not [p for p in out.rglob("*") if p.is_dir() and not any(p.iterdir())]
    files = json.loads((out / "export.json").read_text())["files"]
    for rel, sha in files.items():
        assert sha256_file(out / rel) == sha, rel
    on_disk = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file() and p.name != "export.json")
    assert on_disk == sorted(files)
    return files


def test_unreadable_input_mid_way_keeps_and_records_the_finished_files(ds_copy, tmp_path, capsys):
    bad = _canonical(ds_copy, "scene_00001")
    good = bad.read_bytes()
    bad.write_bytes(b"not an EXR file")
    out = tmp_path / "out"
    rc, _, err = cli(capsys, "export", ds_copy, out, "--variants", "all", "--quiet")
    assert rc == 2
    lines = error_lines(err)
    assert len(lines) == 1 and str(bad) in lines[0]
    files = _check_tidy(out)
    assert sorted(files) == [f"scene_00000/{v}.exr" for v in ("canonical", "cluster_00", "cluster_01", "offctc_00")]
    assert not (out / "scene_00001").exists()
    stamps = {rel: (out / rel).stat().st_mtime_ns for rel in files}
    bad.write_bytes(good)  # the input repaired: the rerun writes only what is missing
    rc, stdout, err = cli(capsys, "export", ds_copy, out, "--variants", "all", "--quiet", "--json")
    assert rc == 0, err
    info = json.loads(stdout)
    assert (info["written"], info["skipped"]) == (4, 4)
    assert {rel: (out / rel).stat().st_mtime_ns for rel in files} == stamps
    assert len(_check_tidy(out)) == 8


def test_failure_before_the_first_file_leaves_no_folder(ds_copy, tmp_path, capsys):
    _canonical(ds_copy, "scene_00000").write_bytes(b"")
    out = tmp_path / "new" / "out"
    rc, _, err = cli(capsys, "export", ds_copy, out, "--quiet")
    assert rc == 2 and "canonical.exr" in error_lines(err)[0]
    assert not out.exists()
    # the same through the Python function (no CLI lock): the folder it made is gone too
    from ccnord_usd.cli.export import export_dataset

    with pytest.raises(InputError, match="canonical.exr"):
        export_dataset(ds_copy, out, quiet=True)
    assert not out.exists()
    # bad selections fail before anything is made
    for extra in (["--variants", "cluster_99"], ["--variants", "nonsense!"], ["--scenes", "5:1"]):
        rc, _, err = cli(capsys, "export", ds_copy, out, *extra)
        assert rc == 2 and len(error_lines(err)) == 1, err
        assert not out.exists(), extra


def test_sigint_mid_way_leaves_no_half_made_scene_folder_and_the_rerun_resumes(ds_copy, tmp_path, capsys, monkeypatch):
    import ccnord_usd.exr as exr

    real_write_exr = exr.write_exr

    def write_then_interrupt(path, *args, **kwargs):
        if Path(path).parent.name == "scene_00001":  # the second scene: its folder is made, then Ctrl-C
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            os.kill(os.getpid(), signal.SIGINT)  # Python's handler raises KeyboardInterrupt at the next bytecode
        real_write_exr(path, *args, **kwargs)

    out = tmp_path / "out"
    monkeypatch.setattr(exr, "write_exr", write_then_interrupt)
    # Python's own Ctrl-C handler, whatever an earlier test in this process left installed (in the
    # whole suite one left SIGINT ignored, and this test then saw exit 0)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        rc, _, err = cli(capsys, "export", ds_copy, out, "--quiet")
    finally:
        signal.signal(signal.SIGINT, previous)
    monkeypatch.undo()
    assert rc == 130 and "interrupted" in err
    assert not (out / "scene_00001").exists()
    assert len(_check_tidy(out)) == 4
    rc, stdout, err = cli(capsys, "export", ds_copy, out, "--quiet", "--json")
    assert rc == 0, err
    assert (json.loads(stdout)["written"], json.loads(stdout)["skipped"]) == (4, 4)
    assert len(_check_tidy(out)) == 8


@pytest.mark.parametrize("delay_s", [0.0, 0.01, 0.02])
def test_sigterm_at_any_point_leaves_a_folder_the_rerun_completes(ds_copy, tmp_path, delay_s):
    """A real ``python -m ccnord_usd export`` process terminated ``delay_s`` after its record exists (wherever
    that lands: before, between or after the 8 images, which take about 30 ms here): exit 143 or 0, a tidy
    folder, and the rerun's files are byte for byte those of an uninterrupted export."""
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "ccnord_usd", "export", str(ds_copy), str(out), "--quiet"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not (out / "export.json").exists() and p.poll() is None and time.monotonic() - t0 < 120:
        time.sleep(0.005)
    time.sleep(delay_s)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode in (0, 143), err
    assert "Traceback" not in err
    if (out / "export.json").exists():
        _check_tidy(out)
    else:  # terminated before its first file: nothing left, not even the folder
        assert not out.exists()
    rc = subprocess.run([sys.executable, "-m", "ccnord_usd", "export", str(ds_copy), str(out), "--quiet"],
                        capture_output=True, text=True).returncode
    fresh = tmp_path / "fresh"
    assert rc == 0 and subprocess.run([sys.executable, "-m", "ccnord_usd", "export", str(ds_copy), str(fresh), "--quiet"]).returncode == 0
    files = _check_tidy(out)
    assert len(files) == 8
    assert {rel: (out / rel).read_bytes() for rel in files} == {rel: (fresh / rel).read_bytes() for rel in files}
