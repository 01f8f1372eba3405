"""One writer per dataset folder: a live holder is named and refused, a dead one's lock is taken over."""

from __future__ import annotations

import json
import socket
import subprocess
import sys

import pytest

from ccnord_usd.lock import LOCK_NAME
from tests.faults.conftest import cli, error_lines


def _write_lock(folder, pid, command="ccnord render x --variants canonical"):
    (folder / LOCK_NAME).write_text(json.dumps({"pid": pid, "host": socket.gethostname(), "command": command}) + "\n")


@pytest.fixture()
def live_pid():
    p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    yield p.pid
    p.kill()
    p.wait()


@pytest.mark.parametrize("argv", [
    ("render", "{d}", "--workers", "1"),
    ("generate", "{d}", "--scenes", "1", "--seed", "1", "--force"),
    ("benchmark", "{d}", "--methods", "gray_world", "--quiet"),
])
def test_second_writer_is_refused_naming_the_first(ren_copy, live_pid, capsys, argv):
    from tests.faults.conftest import tree_digest

    _write_lock(ren_copy, live_pid)
    before = tree_digest(ren_copy)
    rc, _, err = cli(capsys, *[a.format(d=ren_copy) for a in argv])
    assert rc == 2
    lines = error_lines(err)
    assert len(lines) == 1 and f"pid {live_pid}" in lines[0] and "ccnord render x --variants canonical" in lines[0], err
    assert tree_digest(ren_copy) == before  # nothing touched, the holder's lock kept


def test_export_locks_its_output(ren_copy, tmp_path, live_pid, capsys):
    out = tmp_path / "out"
    out.mkdir()
    _write_lock(out, live_pid, "ccnord export a b")
    rc, _, err = cli(capsys, "export", ren_copy, out, "--variants", "canonical")
    assert rc == 2 and f"pid {live_pid}" in err


def test_stale_lock_of_a_dead_process_is_taken_over(ren_copy, capsys):
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    _write_lock(ren_copy, p.pid)
    rc, out, err = cli(capsys, "render", ren_copy, "--workers", "1")
    assert rc == 0, err
    assert not (ren_copy / LOCK_NAME).exists()  # released after the run


def test_garbled_lock_is_stale(ren_copy, capsys):
    (ren_copy / LOCK_NAME).write_text('{"pid": ')
    assert cli(capsys, "render", ren_copy, "--workers", "1")[0] == 0


def test_two_real_renders_one_refused(ren_copy, capsys):
    """A real second ``ccnord render`` process while this one holds the lock."""
    from ccnord_usd.lock import dataset_lock

    with dataset_lock(ren_copy, "ccnord render holder"):
        r = subprocess.run([sys.executable, "-m", "ccnord_usd", "render", str(ren_copy), "--workers", "1"], capture_output=True, text=True)
    assert r.returncode == 2
    assert "ccnord render holder" in r.stderr and "pid" in r.stderr
