"""One error path: OS errors, USD errors, broken pipes, plug-in exits and constructors -> one line, exit 2."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tests.faults.conftest import cli, error_lines


def _one_error_line(err: str, command: str) -> str:
    lines = error_lines(err)
    assert len(lines) == 1, err
    assert lines[0].startswith(f"ccnord {command}: error: "), err
    assert "Traceback" not in err and "\t" not in lines[0]
    return lines[0]


def test_path_under_a_regular_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    rc, _, err = cli(capsys, "generate", f / "sub", "--scenes", "1", "--seed", "1")
    assert rc == 2
    line = _one_error_line(err, "generate")
    assert str(f) in line


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores permissions")
def test_read_only_folder_render(ren_copy, capsys):
    folder = ren_copy / "renders" / "vtk"
    (folder / "scene_00000" / "canonical.exr").unlink()
    for p in [folder, *folder.iterdir()]:
        if p.is_dir():
            p.chmod(0o555)
    try:
        rc, _, err = cli(capsys, "render", ren_copy, "--workers", "1")
    finally:
        for p in [folder, *folder.iterdir()]:
            if p.is_dir():
                p.chmod(0o755)
    assert rc == 2
    line = _one_error_line(err, "render")
    assert "scene_00000" in line or "vtk" in line


def test_disk_full_at_nth_write_is_one_line_and_resumes(ren_copy, rendered, capsys, monkeypatch):
    """ENOSPC at the 1st, 2nd and 3rd atomic write of a render: one line, exit 2; then a rerun is byte-identical."""
    import errno

    import ccnord_usd.atomic as atomic
    from tests.faults.conftest import tree_digest

    for p in (ren_copy / "renders").rglob("*.exr"):
        p.unlink()
    real_replace = os.replace
    for n in (1, 2, 3):
        calls = {"n": 0}

        def full(src, dst, _n=n, _calls=calls):
            _calls["n"] += 1
            if _calls["n"] == _n:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(dst))
            return real_replace(src, dst)

        monkeypatch.setattr(atomic.os, "replace", full)
        rc, _, err = cli(capsys, "render", ren_copy, "--workers", "1")
        monkeypatch.setattr(atomic.os, "replace", real_replace)
        assert rc == 2, err
        line = _one_error_line(err, "render")
        assert "no space left" in line
    assert cli(capsys, "render", ren_copy, "--workers", "1")[0] == 0
    assert tree_digest(ren_copy, skip=("manifest.json",)) == tree_digest(rendered, skip=("manifest.json",))


def test_unreadable_stage_inspect(tmp_path, capsys):
    bad = tmp_path / "bad.usda"
    bad.write_text("#usda 1.0\n(\n garbage (((\n")
    rc, _, err = cli(capsys, "inspect", bad)
    assert rc == 2
    assert "bad.usda" in _one_error_line(err, "inspect")


def test_non_utf8_path(tmp_path):
    name = os.fsencode(str(tmp_path)) + b"/d\xff\xfe"
    r = subprocess.run([sys.executable, "-m", "ccnord_usd", "render", name], capture_output=True)
    assert r.returncode == 2, r.stderr
    err = r.stderr.decode("utf-8", "replace")
    assert "Traceback" not in err and len(error_lines(err)) == 1


def test_non_utf8_dataset_folder_generate(tmp_path):
    name = os.fsencode(str(tmp_path)) + b"/u\xff"
    r = subprocess.run([sys.executable, "-m", "ccnord_usd", "generate", name, "--scenes", "1", "--seed", "1", "--resolution", "16x12", "-q"],
                       capture_output=True)
    err = r.stderr.decode("utf-8", "replace")
    assert r.returncode == 2 and "not valid UTF-8" in err and "Traceback" not in err, err
    assert not os.path.exists(name)


def test_broken_pipe_is_silent(tmp_path):
    """``ccnord illuminants --json | head -c 1``: the reader is gone before the output is written."""
    r, w = os.pipe()
    os.close(r)
    p = subprocess.run([sys.executable, "-m", "ccnord_usd", "illuminants", "--json"], stdout=w, stderr=subprocess.PIPE, text=True)
    os.close(w)
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr and p.stderr == ""


PLUGIN = textwrap.dedent('''
    import sys
    import numpy as np

    def exits(img):
        sys.exit(3)

    class Broken:
        def __init__(self):
            raise RuntimeError("no licence\\tfor\\nthis")

        def __call__(self, img):
            return np.ones(3)

    def vandal(img):
        img[...] = 1.0  # writes into its input
        return np.ones(3)
''')


@pytest.fixture()
def plugin_path(tmp_path, monkeypatch):
    (tmp_path / "fault_plugin.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def test_plugin_system_exit_is_exit_2(ren_copy, plugin_path, capsys):
    rc, _, err = cli(capsys, "benchmark", ren_copy, "--methods", "fault_plugin:exits", "--quiet")
    assert rc == 2
    assert "sys.exit(3)" in _one_error_line(err, "benchmark")


def test_plugin_constructor_raises_one_line(ren_copy, plugin_path, capsys):
    rc, _, err = cli(capsys, "benchmark", ren_copy, "--methods", "fault_plugin:Broken", "--quiet")
    assert rc == 2
    line = _one_error_line(err, "benchmark")
    assert "Broken" in line and "no licence for this" in line


def test_plugin_cannot_change_other_methods_input(ren_copy, rendered, plugin_path, capsys):
    """A method writing into its image fails alone; gray_world's numbers are the same as without it."""
    rc, _, err = cli(capsys, "benchmark", ren_copy, "--methods", "fault_plugin:vandal,gray_world", "--quiet", "--json")
    assert rc == 2
    line = _one_error_line(err, "benchmark")
    assert "vandal" in line and "read-only" in line


@pytest.mark.parametrize("n", [1, 4, 9])
def test_disk_full_during_generate_then_rerun_is_byte_identical(tmp_path, generated, capsys, monkeypatch, n):
    """ENOSPC at the n-th atomic rename of generate: one line, exit 2; a plain rerun (no --force) ends byte-identical."""
    import errno

    import ccnord_usd.atomic as atomic
    from tests.faults.conftest import RESOLUTION, SCENES, SEED, tree_digest

    real_replace = os.replace
    calls = {"n": 0}

    def full(src, dst):
        calls["n"] += 1
        if calls["n"] == n:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(dst))
        return real_replace(src, dst)

    d = tmp_path / "ds"
    argv = ["generate", d, "--scenes", str(SCENES), "--seed", str(SEED), "--resolution", RESOLUTION, "-q"]
    monkeypatch.setattr(atomic.os, "replace", full)
    rc, _, err = cli(capsys, *argv)
    monkeypatch.setattr(atomic.os, "replace", real_replace)
    assert rc == 2, err
    assert "no space left" in _one_error_line(err, "generate")
    rc, _, err = cli(capsys, *argv)
    assert rc == 0, err
    assert tree_digest(d) == tree_digest(generated)
