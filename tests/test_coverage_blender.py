"""The Blender backend's checks before a job, its life cycle, and the real worker's error replies.

The checks run in the parent before Blender is asked for anything (no Blender needed); the
worker tests start the real Blender worker (.venv-blender) or, to show how a Python without
``bpy`` is reported, the project's own Python.
"""

from __future__ import annotations

import stat
import sys
from pathlib import Path

import pytest

from render_backends.base import BackendError, RenderOptions
from render_backends.blender_backend.backend import DEFAULT_PYTHON, ENV_VAR, WORKER_SCRIPT, BlenderBackend, blender_command
from tests.conftest import REPO

EXAMPLE = REPO / "stages" / "examples" / "plane_point_light.usda"
needs_blender = pytest.mark.skipif(not DEFAULT_PYTHON.is_file(), reason="the Blender venv is not set up")


@pytest.mark.parametrize("options, words", [
    (RenderOptions(resolution=(0, 5)), "resolution 0x5"),
    (RenderOptions(resolution=(8, 8), extra={"pixel_filter": "lanczos"}), "pixel_filter 'LANCZOS' not one of ['BLACKMAN_HARRIS', 'BOX', 'GAUSSIAN']"),
    (RenderOptions(resolution=(8, 8), samples=0), "samples 0, bounces 0, threads 1 out of range"),
    (RenderOptions(resolution=(8, 8), bounces=-1), "bounces -1"),
])
def test_bad_options_are_refused_before_blender_starts(monkeypatch, tmp_path, options, words):
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "never-started"))  # reaching Blender would be a different error
    with BlenderBackend() as b:
        for call in (lambda: b.render(EXAMPLE, "orange", options), lambda: b.export_blend(EXAMPLE, None, options, tmp_path / "x.blend")):
            with pytest.raises(BackendError) as info:
                call()
            msg = str(info.value)
            assert words in msg and "\n" not in msg and "not found" not in msg
            assert "resolution" not in words or "plane_point_light.usda" in msg
    assert not (tmp_path / "x.blend").exists()


def test_a_closed_backend_refuses_and_its_folder_is_gone(tmp_path):
    with BlenderBackend() as b:
        workdir = b._workdir
        assert workdir.is_dir()
    assert not workdir.exists()
    opts = RenderOptions(resolution=(8, 8), samples=1)
    with pytest.raises(BackendError, match=r"cannot render .*plane_point_light.usda \(variant orange\): backend is closed"):
        b.render(EXAMPLE, "orange", opts)
    with pytest.raises(BackendError, match=r"cannot export .*\(variant as authored\): backend is closed"):
        b.export_blend(EXAMPLE, None, opts, tmp_path / "x.blend")
    assert not (tmp_path / "x.blend").exists()
    b.close()  # idempotent


def test_blender_command_forms(monkeypatch, tmp_path):
    plain = tmp_path / "not-executable"
    plain.write_text("")
    monkeypatch.setenv(ENV_VAR, str(plain))
    with pytest.raises(BackendError, match="is not executable"):
        blender_command()
    exe = tmp_path / "blender-5.0"  # a Blender executable runs the worker with --python
    exe.write_text("#!/bin/sh\n")
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    monkeypatch.setenv(ENV_VAR, str(exe))
    command, found = blender_command()
    assert found == exe
    assert command == [str(exe), "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(WORKER_SCRIPT), "--"]
    monkeypatch.setenv(ENV_VAR, sys.executable)  # any other executable is a Python that can import bpy
    assert blender_command()[0] == [sys.executable, "-B", str(WORKER_SCRIPT)]


def test_a_python_without_bpy_is_reported_by_the_real_worker(monkeypatch):
    """The project's own Python runs worker.py, which answers that it cannot import bpy."""
    monkeypatch.setenv(ENV_VAR, sys.executable)
    with BlenderBackend() as b:
        with pytest.raises(BackendError) as info:
            b.versions()
    msg = str(info.value)
    assert msg.startswith("Blender did not start: ") and "cannot import bpy" in msg and "\n" not in msg


@needs_blender
def test_the_real_worker_reports_bad_requests_and_stays_usable():
    with BlenderBackend() as b:
        versions = b.versions()
        assert versions["cycles_device"] == "CPU" and versions  # started
        worker = b._worker
        worker.send({"op": "no_such_op"})
        assert worker.receive(60.0) == {"ok": False, "error": "unknown op 'no_such_op'"}
        worker.send({"op": "render"})  # no job fields: the worker's exception becomes a one-line reply
        reply = worker.receive(60.0)
        assert reply["ok"] is False and reply["error"].startswith("KeyError") and "\n" not in reply["error"]
        worker.send({"op": "versions"})
        again = worker.receive(60.0)
        assert again["ok"] is True and again["versions"] == {k: v for k, v in versions.items() if k != "cycles_device"}
        assert worker.alive()


@needs_blender
def test_the_blender_worker_is_measured_by_coverage(monkeypatch, tmp_path):
    """The suite's coverage claim (.coveragerc): coverage starts inside the real worker and its data is saved."""
    import coverage

    rc = tmp_path / "rc"
    rc.write_text(f"[run]\nbranch = True\nparallel = True\ndata_file = {tmp_path / 'data' / '.coverage'}\n"
                  f"source = {WORKER_SCRIPT.parent}\n")
    (tmp_path / "data").mkdir()
    for var in ("COVERAGE_PROCESS_CONFIG", "COVERAGE_FILE"):  # the suite's own measurement, if any
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("COVERAGE_PROCESS_START", str(rc))
    with BlenderBackend() as b:
        b.versions()
    files = list((tmp_path / "data").glob(".coverage.*"))
    assert len(files) == 1  # one worker process, its data saved before its os._exit
    data = coverage.CoverageData(str(files[0]))
    data.read()
    lines = data.lines(str(WORKER_SCRIPT))
    source = WORKER_SCRIPT.read_text().splitlines()
    ready = next(i for i, ln in enumerate(source, 1) if '"ready": True' in ln)
    assert lines and ready in lines


def test_passes_refusals(monkeypatch):
    from render_backends.blender_backend.passes import render_passes

    opts = RenderOptions(resolution=(8, 8), samples=1)
    with BlenderBackend() as b:
        with pytest.raises(BackendError, match="blender: no pass 'glossy'"):
            render_passes(b, EXAMPLE, None, opts, ("depth", "glossy"))
        monkeypatch.setenv(ENV_VAR, sys.executable)  # a Python without bpy: the worker cannot start
        with pytest.raises(BackendError) as info:
            render_passes(b, EXAMPLE, "orange", opts, ("depth",))
        msg = str(info.value)
        assert "plane_point_light.usda (variant orange) passes" in msg and "cannot import bpy" in msg and "\n" not in msg
    with pytest.raises(BackendError, match=r"cannot render .* passes: backend is closed"):
        render_passes(b, EXAMPLE, None, opts, ("depth",))
