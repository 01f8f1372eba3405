"""Checks that run before the first expensive step, so a command fails in seconds, not after hours.

Each check raises :class:`~ccnord_usd.errors.InputError` with one line naming the path and the
problem (the CLI maps it onto exit 2).
"""

from __future__ import annotations

import errno
from pathlib import Path

from ccnord_usd.atomic import temporary_beside
from ccnord_usd.errors import InputError


def check_writable_folder(folder: str | Path, what: str = "output folder") -> Path:
    """Make sure files can be created in ``folder`` (created with its parents when missing).

    Writes and removes one empty temporary file, so a read-only file system, a permission
    problem, a path under a regular file or a full inode table shows up now.
    """
    d = Path(folder)
    try:
        d.mkdir(parents=True, exist_ok=True)
        with temporary_beside(d / "probe"):
            pass
    except OSError as exc:
        reason = {errno.EROFS: "read-only file system", errno.ENOTDIR: "a part of the path is a file, not a folder",
                  errno.ENOSPC: "no space left on the device"}.get(exc.errno or 0, exc.strerror or str(exc))
        raise InputError(f"{d}: {what} is not writable ({reason})") from exc
    return d


def check_finite_non_negative(image, where: str) -> None:
    """Refuse a rendered image with NaN, infinite or negative pixels (an invariant of every backend).

    Raises
    ------
    ccnord_usd.render.pipeline.RenderFailed
        Naming ``where`` and how many pixels are bad (the CLI maps it onto exit 2).
    """
    import numpy as np

    from render_backends.base import BackendError

    bad_nan = int(np.count_nonzero(~np.isfinite(image)))
    bad_neg = int(np.count_nonzero(image < 0))
    if bad_nan or bad_neg:
        raise BackendError(f"{where}: backend returned {bad_nan} NaN/inf and {bad_neg} negative values "
                           f"of {image.size} (images must be finite and non-negative); nothing written")


def check_user_assets(spec) -> None:
    """Load every user mesh and texture a spec names once, before anything is generated.

    A bad file then fails ``generate`` in its first second (one line naming it) instead of after
    some stages are written.  Meshes are loaded at 0.1 m and textures at the spec's
    ``texture_size``; the generator loads them again at their drawn sizes.

    Raises
    ------
    InputError
        From :mod:`ccnord_usd.scene.user_assets`, naming the file and the problem.
    """
    if not (spec.user_meshes or spec.user_textures):
        return
    from ccnord_usd.scene import user_assets

    if spec.user_meshes:
        for path in user_assets.list_user_meshes(Path(spec.user_meshes)):
            user_assets.load_user_mesh(path, 0.1)
    if spec.user_textures:
        for path in user_assets.list_user_textures(Path(spec.user_textures)):
            user_assets.load_user_texture(path, int(spec.texture_size))
