"""The writer lock (ccnord_usd/lock.py) with real processes and real lock files: hosts, zombies, paths."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ccnord_usd.errors import InputError
from ccnord_usd.lock import LOCK_NAME, dataset_lock, pid_alive, read_holder, remove_orphaned_folders


def _dead_pid() -> int:
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def test_pid_alive_for_live_dead_zombie_and_impossible_pids():
    assert pid_alive(os.getpid())
    assert not pid_alive(_dead_pid())
    assert not pid_alive(0) and not pid_alive(-3)
    zombie = subprocess.Popen([sys.executable, "-c", "pass"])
    deadline = time.monotonic() + 30
    while pid_alive(zombie.pid) and time.monotonic() < deadline:  # exited, not reaped: a zombie
        time.sleep(0.05)
    try:
        assert Path(f"/proc/{zombie.pid}").exists() and not pid_alive(zombie.pid)
    finally:
        zombie.wait()


def test_a_lock_of_another_host_is_never_taken_over(tmp_path):
    lock = tmp_path / LOCK_NAME
    lock.write_text(json.dumps({"pid": _dead_pid(), "host": "render-farm-7", "command": "ccnord render d"}))
    with pytest.raises(InputError) as info:
        with dataset_lock(tmp_path, "ccnord render d"):
            pass
    msg = str(info.value)
    assert "another ccnord run is writing here" in msg and "on host render-farm-7" in msg and "'ccnord render d'" in msg
    assert json.loads(lock.read_text())["host"] == "render-farm-7"  # untouched


def test_one_process_cannot_lock_twice_and_the_lock_is_released(tmp_path):
    with dataset_lock(tmp_path, "ccnord generate x") as path:
        holder = read_holder(path)
        assert (holder.pid, holder.host, holder.command) == (os.getpid(), socket.gethostname(), "ccnord generate x")
        with pytest.raises(InputError, match="already locked by this process"):
            with dataset_lock(tmp_path, "ccnord render x"):
                pass
        assert read_holder(path) == holder  # the refused second lock left the first in place
    assert not (tmp_path / LOCK_NAME).exists()


def test_stale_and_garbled_locks_are_taken_over(tmp_path):
    for text in (json.dumps({"pid": _dead_pid(), "host": socket.gethostname(), "command": "ccnord render d"}), "{half a"):
        (tmp_path / LOCK_NAME).write_text(text)
        with dataset_lock(tmp_path, "ccnord render d") as path:
            assert read_holder(path).pid == os.getpid()
        assert not (tmp_path / LOCK_NAME).exists()


def test_folder_creation_and_removal(tmp_path):
    new = tmp_path / "a" / "b"
    with pytest.raises(RuntimeError):
        with dataset_lock(new, "ccnord generate a/b"):
            assert new.is_dir()
            raise RuntimeError("failed before writing")
    assert not new.exists()  # a command that failed before writing leaves no empty folder
    with dataset_lock(new, "ccnord generate a/b"):
        (new / "manifest.json").write_text("{}")
    assert (new / "manifest.json").is_file() and not (new / LOCK_NAME).exists()
    missing = tmp_path / "missing"
    with dataset_lock(missing, "ccnord render missing", create=False) as path:
        assert path is None
    assert not missing.exists()


def test_bad_folders_are_one_line_errors(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="exists and is not a folder"):
        with dataset_lock(tmp_path / "file", "ccnord generate file"):
            pass
    bad = Path(os.fsdecode(bytes(tmp_path) + b"/caf\xe9"))  # not UTF-8: USD could not name its files
    with pytest.raises(InputError) as info:
        with dataset_lock(bad, "ccnord generate"):
            pass
    assert "not valid UTF-8" in str(info.value) and "\\xe9" in str(info.value) and not bad.exists()


def test_orphaned_folders_of_dead_processes_are_removed(tmp_path):
    dead = tmp_path / f"ccnord-verify-{_dead_pid()}-x1"
    live = tmp_path / f"ccnord-verify-{os.getpid()}-x2"
    other = tmp_path / "ccnord-verify-notapid-x3"
    for d in (dead, live, other):
        (d / "sub").mkdir(parents=True)
    assert remove_orphaned_folders(tmp_path, "ccnord-verify-") == 1
    assert not dead.exists() and live.is_dir() and other.is_dir()
    assert remove_orphaned_folders(tmp_path / "nowhere", "ccnord-verify-") == 0
