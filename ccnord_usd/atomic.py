"""Atomic file writes: write to a temporary name beside the target, then rename.

A process killed at any point leaves either the old file or the new one, never a
partial file.  Temporary names start with ``.tmp-`` and are ignored (and cleaned)
by readers of a dataset folder.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

TMP_PREFIX = ".tmp-"


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    The temporary path keeps ``path``'s suffix so writers that pick a format from
    the extension (USD, OpenEXR, PNG) still work.  On an exception the temporary
    file is removed and ``path`` is untouched.
    """
    target = Path(path)
    with temporary_beside(target) as tmp_path:
        yield tmp_path
        # The file was created 0600; give it the permissions an ordinary open() would.
        os.chmod(tmp_path, 0o666 & ~_umask())
        os.replace(tmp_path, target)


@contextlib.contextmanager
def temporary_beside(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Create an empty ``.tmp-<stem>-<random><suffix>`` file (mode 0600) beside ``path``; remove it on exit.

    Unless the body renamed it away, the file is gone when the block ends, however it ends.
    The name is chosen before the file exists, so an interrupt (Ctrl-C, or SIGTERM raised as
    ``cli_errors.Terminated``) at any bytecode leaves nothing behind: before the file is
    created the unlink finds nothing, after, it removes the file.  (``tempfile.mkstemp``
    creates the file before it returns its name, which leaves a window.)
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp_path: Path | None = None
    try:
        while tmp_path is None:
            candidate = target.parent / f"{TMP_PREFIX}{target.stem}-{secrets.token_hex(8)}{target.suffix}"
            tmp_path = candidate
            try:
                os.close(os.open(candidate, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
            except FileExistsError:  # another writer's temporary: never ours to remove
                tmp_path = None
        yield tmp_path
    finally:
        if tmp_path is not None:
            with contextlib.suppress(FileNotFoundError):
                tmp_path.unlink()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (fsync before the rename)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def remove_stale_temporaries(folder: str | os.PathLike[str]) -> int:
    """Delete ``.tmp-*`` files left under ``folder`` by a killed run; return how many."""
    count = 0
    for p in Path(folder).rglob(TMP_PREFIX + "*"):
        if p.is_file():
            p.unlink()
            count += 1
    return count
