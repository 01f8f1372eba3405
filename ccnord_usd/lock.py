"""One writer per dataset folder: an exclusive lock file ``DIR/.ccnord-lock``.

The commands that write into a dataset folder (``generate``, ``render``, ``benchmark``; ``export``
locks its output folder) hold the lock while they run.  The file holds one JSON line: the pid,
the host name and the command line of the holder.  A second writer gets an
:class:`~ccnord_usd.errors.InputError` naming the holder (pid, command), so two runs can never
interleave their files.  A lock left by a process that no longer runs (``kill -9``, a power cut)
on the same host is *stale* and is taken over; a lock of another host is never taken over (its
pid cannot be checked from here): remove the file by hand once that run is gone.

Creating the file is atomic (``O_CREAT | O_EXCL``); taking over a stale lock renames a fresh
lock file over it and then reads it back, so of two processes taking over the same stale lock
exactly one wins.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from ccnord_usd.errors import InputError

#: Name of the lock file inside the locked folder.
LOCK_NAME = ".ccnord-lock"


@dataclass(frozen=True)
class LockHolder:
    """Who holds a lock (as read from the lock file)."""

    pid: int
    host: str
    command: str

    def describe(self) -> str:
        where = "" if self.host == socket.gethostname() else f" on host {self.host}"
        return f"pid {self.pid}{where}, command {self.command!r}"


def pid_alive(pid: int) -> bool:
    """True when a process ``pid`` exists on this host (zombies count as gone)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    try:  # a zombie (killed, not yet reaped by its parent) holds nothing
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as f:
            return f.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except OSError:
        return True


def read_holder(path: Path) -> LockHolder | None:
    """The holder recorded in lock file ``path`` (None when missing or unreadable)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return LockHolder(int(data["pid"]), str(data.get("host", "")), str(data.get("command", "")))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _is_stale(holder: LockHolder | None) -> bool:
    if holder is None:
        return True  # a half-written or garbled lock file: its writer died while writing it
    return holder.host == socket.gethostname() and not pid_alive(holder.pid)


@contextlib.contextmanager
def dataset_lock(folder: str | Path, command: str, *, create: bool = True) -> Iterator[Path | None]:
    """Hold the exclusive lock of ``folder`` (created if missing) while the block runs.

    Parameters
    ----------
    folder
        The dataset (or output) folder.
    command
        The command line shown to a second writer.
    create
        Create a missing ``folder``; without it a missing folder is not locked (the command
        itself then reports it).

    Raises
    ------
    InputError
        When another live process holds the lock (the message names its pid and command), or the
        folder cannot hold a lock file (the OSError's path and reason).
    """
    d = Path(folder)
    try:
        str(d.resolve()).encode("utf-8")
    except UnicodeEncodeError:  # USD writes and resolves layer paths as UTF-8
        shown = str(d).encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
        raise InputError(f"{shown}: the path is not valid UTF-8 (USD needs UTF-8 file names); choose another folder") from None
    if d.exists() and not d.is_dir():
        raise InputError(f"{d}: exists and is not a folder")
    if not d.is_dir() and not create:
        yield None
        return
    created = not d.exists()
    d.mkdir(parents=True, exist_ok=True)
    path = d / LOCK_NAME
    me = LockHolder(os.getpid(), socket.gethostname(), " ".join(command.split()))
    text = json.dumps({"pid": me.pid, "host": me.host, "command": me.command}, sort_keys=True) + "\n"
    for _ in range(5):
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            holder = read_holder(path)
            if holder is not None and holder.pid == me.pid and holder.host == me.host:
                raise InputError(f"{d}: already locked by this process ({holder.command!r})")
            if not _is_stale(holder):
                raise InputError(f"{d}: another ccnord run is writing here ({holder.describe()}); wait for it to end"  # type: ignore[union-attr]
                                 f" (or remove {path} if that process is gone)")
            tmp = d / f"{LOCK_NAME}.{me.pid}"
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, path)  # take over the stale lock
            if read_holder(path) == me:
                break
            continue
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        break
    else:  # pragma: no cover - five lost races in a row
        raise InputError(f"{path}: could not take the lock")
    try:
        yield path
    finally:
        if read_holder(path) == me:
            with contextlib.suppress(OSError):
                path.unlink()
                if created and not any(d.iterdir()):
                    d.rmdir()  # a command that failed before writing leaves no empty folder behind


#: Commands that write into a folder, and the argparse attribute that names it.
LOCKED_FOLDERS = {"generate": "dir", "render": "dataset", "benchmark": "dataset", "export": "out"}

#: Commands whose folder the lock creates (the others need it to exist already).
CREATES_FOLDER = ("generate", "export")


def lock_for_command(command: str, args: object, argv: list[str]) -> contextlib.AbstractContextManager:
    """The lock a CLI command takes (a no-op for commands that write no dataset folder)."""
    attr = LOCKED_FOLDERS.get(command)
    folder = getattr(args, attr, None) if attr else None
    if folder is None:
        return contextlib.nullcontext()
    return dataset_lock(folder, "ccnord " + " ".join(argv), create=command in CREATES_FOLDER)


def remove_orphaned_folders(parent: str | Path, prefix: str) -> int:
    """Delete ``parent/<prefix><pid>-*`` folders whose process is gone (a ``kill -9``-ed verify's
    temporary regeneration); returns how many.  Folders of live processes and other names stay."""
    import re
    import shutil

    root = Path(parent)
    pattern = re.compile(re.escape(prefix) + r"(\d+)-")
    removed = 0
    try:
        candidates = list(root.iterdir())
    except OSError:
        return 0
    for p in candidates:
        m = pattern.match(p.name)
        if m and p.is_dir() and not pid_alive(int(m.group(1))):
            shutil.rmtree(p, ignore_errors=True)
            removed += 1
    return removed
