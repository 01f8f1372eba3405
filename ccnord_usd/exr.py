"""Linear float32 OpenEXR images with the project's header attributes.

Images are written as float32 R, G, B channels with lossless ZIP compression and
the ``chromaticities`` attribute of linear Rec.709/sRGB primaries with a D65
white point (the project's rendering space).  Extra header attributes are
strings under the ``ccnord:`` prefix.  Writes are atomic (temporary name, then
rename) and byte-deterministic for the same pixels, header and OpenEXR version.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ccnord_usd.atomic import atomic_path
from ccnord_usd.errors import InputError

#: Rec.709 / sRGB primaries and D65 white: (red x, y, green x, y, blue x, y, white x, y).
REC709_CHROMATICITIES: tuple[float, ...] = (0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3290)


#: Lossless compressions :func:`write_exr` offers (name -> OpenEXR constant name).  ``zip`` is
#: readable by every OpenEXR version; ``zstd`` needs OpenEXR >= 3.4 readers and, on a 1400x965
#: render, gives 9.7 MB instead of 15.1 MB and reads about twice as fast (bench/bench_reader.py).
EXR_COMPRESSIONS = {"zip": "ZIP_COMPRESSION", "zstd": "ZSTD_COMPRESSION"}


def write_exr(path: str | os.PathLike[str], rgb: np.ndarray, attributes: Mapping[str, str] | None = None,
              compression: str = "zip") -> None:
    """Write an (H, W, 3) image as float32 RGB OpenEXR (ZIP, or ``compression``), atomically.

    Parameters
    ----------
    path
        Target file; its folder is created.
    rgb
        (H, W, 3) array; converted to float32 (values are kept as they are:
        negatives, values above 1, NaN and Inf are written unchanged).
    attributes
        Extra header attributes; keys and values are strings.
    compression
        A key of :data:`EXR_COMPRESSIONS` (both lossless; default ``zip``).
    """
    import OpenEXR

    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"{path}: expected an (H, W, 3) image, got shape {img.shape}")
    img = img.astype(np.float32, copy=False)
    header: dict[str, object] = {
        "compression": getattr(OpenEXR, EXR_COMPRESSIONS[compression]),
        "type": OpenEXR.scanlineimage,
        "chromaticities": tuple(float(c) for c in REC709_CHROMATICITIES),
    }
    for key in sorted(attributes or {}):
        header[str(key)] = str(attributes[key])
    channels = {c: np.ascontiguousarray(img[..., i]) for i, c in enumerate("RGB")}
    with atomic_path(path) as tmp:
        with OpenEXR.File(header, channels) as f:
            f.write(str(tmp))


def read_exr(path: str | os.PathLike[str]) -> tuple[np.ndarray, dict[str, object]]:
    """Read an RGB OpenEXR file.

    Returns
    -------
    rgb, header
        (H, W, 3) float32 pixels and the header as a dict (string attributes
        as str).

    Raises
    ------
    InputError
        If the file is missing, not an OpenEXR file, or has no R, G, B channels.
    """
    import OpenEXR

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such image")
    try:
        try:
            rgb, header = _read_rgb(OpenEXR.File(str(p)), p)
        except ValueError:  # R, G, B of different pixel types (valid OpenEXR) cannot be read as one RGB group
            rgb, header = _read_rgb(OpenEXR.File(str(p), separate_channels=True), p)
    except InputError:
        raise
    except Exception as exc:  # OpenEXR raises bare RuntimeError/IOError on malformed files
        raise InputError(f"{p}: not a readable OpenEXR file ({exc})") from exc
    return rgb.astype(np.float32, copy=False), header


def _read_rgb(exr_file, p: Path) -> tuple[np.ndarray, dict[str, object]]:
    """(H, W, 3) pixels and the header of an open ``OpenEXR.File`` (closed here)."""
    with exr_file as f:
        header = dict(f.header())
        channels = f.channels()
        if "RGB" in channels:
            rgb = np.asarray(channels["RGB"].pixels)
        elif all(c in channels for c in "RGB"):
            rgb = np.stack([np.asarray(channels[c].pixels, dtype=np.float32) for c in "RGB"], axis=-1)
        else:
            raise InputError(f"{p}: OpenEXR file has no R, G, B channels (has {sorted(channels)})")
    return rgb, header
