"""Checks that run before the first expensive step, so a command fails in seconds, not after hours.

Each check raises :class:`~ccnord_usd.errors.InputError` with one line naming the path and the
problem (the CLI maps it onto exit 2).
"""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

from ccnord_usd.errors import InputError


def check_writable_folder(folder: str | Path, what: str = "output folder") -> Path:
    """Make sure files can be created in ``folder`` (created with its parents when missing).

    Writes and removes one empty temporary file, so a read-only file system, a permission
    problem, a path under a regular file or a full inode table shows up now.
    """
    d = Path(folder)
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-probe-", dir=d)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        reason = {errno.EROFS: "read-only file system", errno.ENOTDIR: "a part of the path is a file, not a folder",
                  errno.ENOSPC: "no space left on the device"}.get(exc.errno or 0, exc.strerror or str(exc))
        raise InputError(f"{d}: {what} is not writable ({reason})") from exc
    return d
