"""SIGTERM is handled like Ctrl-C: temporaries removed, one line, exit 143; verify leaves no temporary folder."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time


def _start(argv, env=None):
    return subprocess.Popen([sys.executable, "-m", "ccnord_usd", *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, **(env or {})})


def _wait_for(pred, timeout=120.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return True
        time.sleep(0.02)
    return False


def test_sigterm_render(tmp_path, generated):
    d = tmp_path / "ds"
    shutil.copytree(generated, d)
    p = _start(["render", str(d), "--workers", "1"])
    assert _wait_for(lambda: (d / "renders").exists() or p.poll() is not None)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=120)
    if p.returncode == 0:  # finished before the signal arrived: nothing to check
        return
    assert p.returncode == 143, err
    assert "terminated" in err and "Traceback" not in err and "leaked" not in err
    assert not list(d.rglob(".tmp-*")) and not (d / ".ccnord-lock").exists()


def test_sigterm_verify_removes_its_temporary_folder(tmp_path, generated):
    d = tmp_path / "ds"
    shutil.copytree(generated, d)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    p = _start(["verify", str(d), "-q"], env={"TMPDIR": str(tmp)})
    assert _wait_for(lambda: any(tmp.glob("ccnord-verify-*")) or p.poll() is not None)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=120)
    assert p.returncode in (0, 143), err
    assert not list(tmp.glob("ccnord-verify-*"))


def test_kill9_verify_folder_removed_by_the_next_verify(tmp_path, generated):
    d = tmp_path / "ds"
    shutil.copytree(generated, d)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {"TMPDIR": str(tmp)}
    p = _start(["verify", str(d), "-q"], env=env)
    assert _wait_for(lambda: any(tmp.glob("ccnord-verify-*")) or p.poll() is not None)
    p.kill()
    p.communicate()
    left = list(tmp.glob("ccnord-verify-*"))
    r = subprocess.run([sys.executable, "-m", "ccnord_usd", "verify", str(d), "-q"], capture_output=True, text=True,
                       env={**os.environ, **env})
    assert r.returncode == 0, r.stderr
    assert not list(tmp.glob("ccnord-verify-*")), left


def _raise_terminated(signum, frame):
    from ccnord_usd.cli_errors import Terminated

    raise Terminated()


def test_sigterm_just_after_the_temporary_is_created_leaks_nothing(tmp_path, monkeypatch):
    """A SIGTERM raised the moment the temporary file exists (before any other bytecode) leaves no file behind."""
    import pytest

    import ccnord_usd.atomic as atomic

    real_open = os.open

    def open_then_signal(path, flags, *args, **kwargs):
        fd = real_open(path, flags, *args, **kwargs)
        if ".tmp-" in str(path):
            os.kill(os.getpid(), signal.SIGTERM)  # its Python handler raises at the next bytecode, in the caller
        return fd

    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    monkeypatch.setattr(atomic.os, "open", open_then_signal)
    try:
        with pytest.raises(KeyboardInterrupt):
            atomic.atomic_write_text(tmp_path / "out.txt", "x")
    finally:
        monkeypatch.undo()
        signal.signal(signal.SIGTERM, previous)
    assert list(tmp_path.iterdir()) == []


def test_interrupted_render_removes_the_temporaries_of_its_run(tmp_path, generated):
    """An interrupt during a local render (here raised by the progress callback) leaves no ``.tmp-*`` file behind."""
    import pytest

    from ccnord_usd.render.pipeline import render_dataset

    d = tmp_path / "ds"
    shutil.copytree(generated, d)
    orphan = d / "renders" / "vtk" / "scene_00000" / ".tmp-canonical-orphan.exr"

    def interrupt(result):
        orphan.parent.mkdir(parents=True, exist_ok=True)
        orphan.write_bytes(b"half")  # as a worker killed mid-write would leave it
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        render_dataset(d, workers=1, quiet=True, on_scene=interrupt)
    assert not orphan.exists() and not list(d.rglob(".tmp-*"))
