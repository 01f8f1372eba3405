"""A per-process cache of decoded stage assets (textures, mesh arrays), keyed by file identity.

Generated datasets share their textures (``assets/textures/*.png``) and meshes
(``assets/meshes/*.usdc``) across scenes, so a process that reads many stages decodes
the same files again and again.  :class:`AssetCache` keeps the decoded arrays, least
recently used first out, within a byte bound, so that a 10,000-scene run does not grow.

Staleness: every key holds the identity of each file it was decoded from,
:func:`file_identity` = (path, device, inode, size in bytes, mtime and ctime in ns).
A file rewritten in place or replaced (atomic rename: a new inode) gets a new identity,
so a changed file is never served from the cache.  A file modified less than
:data:`SETTLE_NS` before it is looked at has no identity (None: the caller reads it and
does not cache it): file timestamps advance in clock ticks (about 4 ms on Linux, 2 s on
some network file systems), so a rewrite within the same tick and with the same size
would otherwise look unchanged (git calls this a racy entry).

Values are stored as they are given: callers pass read-only arrays
(``arr.flags.writeable = False``), so no cached value can be changed by a user of it.
Nothing here affects what is computed, only whether it is computed again: the cached
arrays are the very arrays the first read produced.
"""

from __future__ import annotations

import os
import time
from collections import OrderedDict
from collections.abc import Hashable

#: Bytes of decoded assets one process keeps (a 256x256 float32 RGB texture is 0.75 MiB; a generated
#: scene's meshes a few MiB).
ASSET_CACHE_BYTES: int = 256 * 1024 * 1024

#: A file modified less than this long ago (ns, by the wall clock) is not cached (module docstring).
SETTLE_NS: int = 2_000_000_000

FileIdentity = tuple[str, int, int, int, int, int]


def file_identity(path: str | os.PathLike[str], now_ns: int | None = None, settle_ns: int = SETTLE_NS) -> FileIdentity | None:
    """The identity of the file at ``path``: (path, st_dev, st_ino, size, mtime_ns, ctime_ns).

    Parameters
    ----------
    path
        A file path (symbolic links followed: the device and inode are the target's, so a link
        pointed elsewhere is another identity).
    now_ns
        The present time in ns since the epoch (default: ``time.time_ns()``).
    settle_ns
        How long (ns) the file must have been unchanged (0: no such condition).

    Returns
    -------
    tuple or None
        None when the file cannot be stat'ed or was modified (or had its inode changed) less
        than ``settle_ns`` before ``now_ns``, or (``settle_ns`` > 0) has a timestamp in the future:
        such a file is read but not cached.
    """
    real = os.fspath(path)
    try:
        st = os.stat(real)
    except OSError:
        return None
    if settle_ns > 0:
        now = time.time_ns() if now_ns is None else int(now_ns)
        if now - max(st.st_mtime_ns, st.st_ctime_ns) < settle_ns:
            return None
    return (real, st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


class AssetCache:
    """Least-recently-used values bounded by their total size in bytes.

    Parameters
    ----------
    max_bytes
        Bound on the sum of the stored values' sizes; 0 or less stores nothing.  A single value
        larger than the bound is not stored.
    settle_ns
        The ``settle_ns`` of :func:`file_identity` for the files behind this cache's keys.

    Attributes
    ----------
    hits, misses
        Counts of :meth:`get` calls that found / did not find their key.
    """

    def __init__(self, max_bytes: int = ASSET_CACHE_BYTES, settle_ns: int = SETTLE_NS):
        self.max_bytes = int(max_bytes)
        self.settle_ns = int(settle_ns)
        self._items: OrderedDict[Hashable, tuple[object, int]] = OrderedDict()
        self._bytes = 0
        self.hits = 0
        self.misses = 0

    @property
    def nbytes(self) -> int:
        """Total size of the stored values in bytes."""
        return self._bytes

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._items

    def get(self, key: Hashable) -> object | None:
        """The value stored under ``key`` (now the most recently used), or None."""
        item = self._items.get(key)
        if item is None:
            self.misses += 1
            return None
        self._items.move_to_end(key)
        self.hits += 1
        return item[0]

    def put(self, key: Hashable, value: object, nbytes: int) -> None:
        """Store ``value`` (of ``nbytes`` bytes, >= 0) under ``key``, evicting the least recently used
        values until the total fits :attr:`max_bytes`; a value larger than the bound is not stored."""
        nbytes = max(0, int(nbytes))
        old = self._items.pop(key, None)
        if old is not None:
            self._bytes -= old[1]
        if nbytes > self.max_bytes or self.max_bytes <= 0:
            return
        self._items[key] = (value, nbytes)
        self._bytes += nbytes
        while self._bytes > self.max_bytes:
            _, (_, size) = self._items.popitem(last=False)
            self._bytes -= size

    def clear(self) -> None:
        """Drop every value (the hit and miss counts stay)."""
        self._items.clear()
        self._bytes = 0


_PROCESS_CACHE = AssetCache(ASSET_CACHE_BYTES)


def process_cache() -> AssetCache:
    """The calling process's one :class:`AssetCache` (what :func:`render_backends.usd_scene.read_scene` uses)."""
    return _PROCESS_CACHE
