"""Spectral relight: camera-raw images from a white-light shading image and per-pixel reflectances.

For one light and direct transport every raw pixel is

    raw_c(x) = shading(x) * sum_lambda S_c(lambda) E(lambda) R_x(lambda)

with ``shading`` the render of the scene with every albedo 1 under a white light (the geometry, the
``I / pi`` of the light, ``cos / d^2`` and the shadows; issue 14's shading pass), ``R_x`` the surface's
reflectance spectrum, ``E`` the light's SPD and ``S_c`` the camera.  So one shading render serves every
camera and every SPD without re-rendering.

Two ways to give ``R_x``:

- palette indices and weights per pixel (``(H, W, K)`` each; a texel that mixes palette entries, as the
  texture generator does): the responses of the ``P`` palette spectra are computed once per (camera, SPD)
  (:class:`PaletteResponses`, ``P x 31 x 3`` multiply-adds) and each pixel is ``K`` multiply-adds per
  channel of table rows, in float64, in a fixed order (one compiled loop: a sparse matrix product);
- spectra per pixel (``(H, W, 31)``): :func:`ccnord_usd.spectral.integrate.camera_response`.

Both return float32 ``(H, W, 3)``; black shading gives 0, NaN shading propagates.  bench/bench_spectral.py
measures the cost at 1400x965.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccnord_usd.spectral.grid import BAND_COUNT
from ccnord_usd.spectral.integrate import camera_response, white_response

__all__ = ["PaletteResponses", "palette_responses", "relight_palette", "relight_spectra"]


@dataclass(frozen=True)
class PaletteResponses:
    """Camera responses of every palette spectrum under one SPD.

    Attributes
    ----------
    responses
        ``(P, 3)`` float64 raw response of each palette entry (read-only).
    white
        ``(3,)`` float64 response of a perfect white (the camera's ground truth of the light).
    """

    responses: np.ndarray
    white: np.ndarray


def palette_responses(sensitivities: np.ndarray, spd: np.ndarray, spectra: np.ndarray) -> PaletteResponses:
    """Responses of ``spectra`` (``(P, 31)``) through a camera under an SPD (float64)."""
    resp = camera_response(sensitivities, spd, spectra, dtype=np.float64)
    resp.setflags(write=False)
    white = white_response(sensitivities, spd)
    white.setflags(write=False)
    return PaletteResponses(responses=resp, white=white)


def _shading(shading: np.ndarray) -> np.ndarray:
    s = np.asarray(shading)
    if s.ndim == 3 and s.shape[2] == 1:
        s = s[..., 0]
    if s.ndim != 2:
        raise ValueError(f"shading must be (H, W) or (H, W, 1), got shape {s.shape}")
    return s


def relight_palette(shading: np.ndarray, indices: np.ndarray, weights: np.ndarray, responses: PaletteResponses) -> np.ndarray:
    """Raw image from shading and per-pixel palette indices and weights.

    Parameters
    ----------
    shading
        ``(H, W)`` white-light shading (float32 or float64, >= 0).
    indices
        ``(H, W)`` or ``(H, W, K)`` integer palette indices in ``[0, P)``.
    weights
        Same shape as ``indices``: each entry's weight (the texel's reflectance is ``sum_k w_k R_k``; weights
        need not sum to 1: a darkened mix has a sum below 1).
    responses
        :func:`palette_responses` of the camera and SPD.

    Returns
    -------
    numpy.ndarray
        ``(H, W, 3)`` float32.

    Raises
    ------
    ValueError
        For mismatched shapes or an index outside the palette.
    """
    s = _shading(shading)
    idx = np.asarray(indices)
    w = np.asarray(weights)
    if idx.ndim == 2:
        idx, w = idx[..., None], w[..., None]
    if idx.shape != w.shape or idx.shape[:2] != s.shape or idx.ndim != 3:
        raise ValueError(f"indices {idx.shape} and weights {w.shape} must match shading {s.shape} (+ K)")
    if not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(f"indices must be integers, got {idx.dtype}")
    p = responses.responses.shape[0]
    if idx.size and (int(idx.min()) < 0 or int(idx.max()) >= p):
        raise ValueError(f"palette index outside [0, {p})")
    n, k = s.size, idx.shape[2]
    if k == 0 or n == 0:
        return np.zeros((*s.shape, 3), dtype=np.float32)
    # One compiled loop instead of 3 K numpy passes: the (n, P) sparse matrix of K non-zeros per row
    # (w_k * shading at column idx_k) times the (P, 3) response table.  scipy's CSR product adds each row's
    # entries to 0 in column order, k = 0 .. K-1, in float64: the same products and the same order of sums as
    # the former per-channel gathers (bench/bench_spectral.py keeps that version and checks the bits agree;
    # the one difference: a pixel whose every term is -0.0 or +0.0 is now +0.0, as 0 + (-0.0) = +0.0).
    data = np.multiply(w, s[..., None], dtype=np.float64).reshape(n * k)  # shading folded into each weight
    index_dtype = np.int32 if n * k < np.iinfo(np.int32).max else np.int64
    columns = np.ascontiguousarray(idx, dtype=index_dtype).reshape(n * k)
    rows = np.arange(0, n * k + 1, k, dtype=index_dtype)
    from scipy.sparse import csr_array  # imported on first use, like the other heavy modules

    table = np.ascontiguousarray(responses.responses, dtype=np.float64)
    raw = csr_array((data, columns, rows), shape=(n, p)) @ table
    return raw.astype(np.float32).reshape(*s.shape, 3)


def relight_spectra(shading: np.ndarray, spectra: np.ndarray, sensitivities: np.ndarray, spd: np.ndarray) -> np.ndarray:
    """Raw image from shading and per-pixel reflectance spectra ``(H, W, 31)``; float32 ``(H, W, 3)``."""
    s = _shading(shading)
    r = np.asarray(spectra)
    if r.shape != (*s.shape, BAND_COUNT):
        raise ValueError(f"spectra {r.shape} must be shading {s.shape} + ({BAND_COUNT},)")
    raw = camera_response(sensitivities, spd, r, dtype=np.float64)
    raw *= s[..., None].astype(np.float64, copy=False)
    return raw.astype(np.float32)
