"""Spectral integration: camera responses ``raw_c = sum_lambda S_c(lambda) E(lambda) R(lambda)``.

With the sensitivities ``S`` of :mod:`ccnord_usd.spectral.cameras` and SPDs ``E`` normalised by
:func:`ccnord_usd.spectral.lights.normalise_spd` the sum needs no band width or other constant (every
normalisation divides it out).  The response of a perfect white (``R = 1``) is the camera's ground truth
of the light (:func:`white_response`).

Exact and vectorised: the products ``S_c E`` are formed once (``(31, 3)``), then accumulated band by band
in float64 in a fixed order (no BLAS reduction, so results do not depend on threads), and returned as float32.
"""

from __future__ import annotations

import numpy as np

from ccnord_usd.spectral.grid import BAND_COUNT

__all__ = ["weighted_sensitivities", "camera_response", "white_response"]

#: Pixels per block of the band-by-band accumulation.
_CHUNK = 16384


def weighted_sensitivities(sensitivities: np.ndarray, spd: np.ndarray) -> np.ndarray:
    """``(31, 3)`` float64 ``S_c(lambda) E(lambda)``.

    Raises
    ------
    ValueError
        For shapes other than ``(31, 3)`` and ``(31,)``, or non-finite values.
    """
    s = np.asarray(sensitivities, dtype=np.float64)
    e = np.asarray(spd, dtype=np.float64)
    if s.shape != (BAND_COUNT, 3) or e.shape != (BAND_COUNT,):
        raise ValueError(f"need sensitivities ({BAND_COUNT}, 3) and an SPD ({BAND_COUNT},), got {s.shape} and {e.shape}")
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(e))):
        raise ValueError("sensitivities and SPD must be finite")
    return s * e[:, None]


def camera_response(sensitivities: np.ndarray, spd: np.ndarray, reflectance: np.ndarray, *, dtype=np.float32) -> np.ndarray:
    """Camera raw RGB of surfaces of reflectance ``reflectance`` under ``spd``.

    Parameters
    ----------
    sensitivities
        ``(31, 3)`` camera sensitivities (:class:`ccnord_usd.spectral.cameras.Camera`).
    spd
        ``(31,)`` light SPD (normalised).
    reflectance
        ``(..., 31)`` reflectances (unitless; values outside [0, 1] are used as given, NaN propagates).
    dtype
        Output type (float32 default; float64 for reference computations).  Accumulation is float64 always.

    Returns
    -------
    numpy.ndarray
        ``(..., 3)`` raw values, in units where a perfect white under D65 has largest channel 1.
    """
    w = weighted_sensitivities(sensitivities, spd)
    r = np.asarray(reflectance)
    if r.shape[-1:] != (BAND_COUNT,):
        raise ValueError(f"reflectance must end in {BAND_COUNT} bands, got shape {r.shape}")
    flat = r.reshape(-1, BAND_COUNT)
    acc = np.empty((flat.shape[0], 3), dtype=np.float64)
    for start in range(0, flat.shape[0], _CHUNK):  # blocks that stay in cache
        bands = np.ascontiguousarray(flat[start : start + _CHUNK].T, dtype=np.float64)  # (31, n): one row per band
        for c in range(3):
            total = bands[0] * w[0, c]
            for k in range(1, BAND_COUNT):  # fixed order: bit-identical across runs and thread counts
                total += bands[k] * w[k, c]
            acc[start : start + _CHUNK, c] = total
    return acc.reshape(*r.shape[:-1], 3).astype(dtype, copy=False)


def white_response(sensitivities: np.ndarray, spd: np.ndarray) -> np.ndarray:
    """``(3,)`` float64 raw response of a perfect white (R = 1): the camera-specific ground truth of the light."""
    return weighted_sensitivities(sensitivities, spd).sum(axis=0)
