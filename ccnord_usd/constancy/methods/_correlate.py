"""1-D correlation with replicated edges, bit for bit ``scipy.ndimage.correlate1d(mode="nearest")``, in bands.

The methods' Gaussian and derivative filters (Gray-Edge, Weighted Gray-Edge, Grayness Index,
MSGP, DOCC) are ``scipy.ndimage.correlate1d`` / ``convolve1d`` calls: a scalar loop over each
line of the image (strided lines copied to a buffer first), about 40 % of the 11 methods' time
on a 1400x965 image.  Here the same sums are long numpy operations over bands of the image small
enough to stay in the L2 cache: along an outer axis (down the columns) on whole rows, along the
contiguous axis on a band of lines laid end to end, each padded by its edge samples (measured at
1400x965: 0.4-0.6x scipy's CPU time down the columns, 0.6-0.8x along the rows).  The terms are
added in the order scipy's C code (``NI_Correlate1D``) adds them, so every output value is the
same double:

* the kernel's symmetry is tested as scipy tests it (``|w[c + i] -+ w[c - i]| <= DBL_EPSILON``
  for every i, ``c`` the centre);
* symmetric: ``out = x[0] w[c]``, then for ``j = -c .. -1``: ``out += (x[j] + x[-j]) w[c + j]``;
* antisymmetric: the same with ``(x[j] - x[-j])``;
* otherwise: ``out = x[c] w[2c]``, then for ``j = -c .. c - 1``: ``out += x[j] w[c + j]``;

where ``x[j]`` is the input ``j`` samples along the axis, the edge sample beyond the edges
(``mode="nearest"``).  The sums run in float64 (float32 input is converted exactly, as scipy's
line buffer does) and are rounded once to the output's dtype.  numpy's element-wise operations
are correctly rounded whatever SIMD width it uses; scipy's x86-64 wheels are compiled for the
baseline instruction set, without fused multiply-adds, so the two agree bit for bit there
(``tests/test_constancy_correlate.py`` checks it against scipy on the machine it runs on: a
scipy built with fused multiply-adds, e.g. on ARM, would differ in the last bit).

Anything else (even kernels, other dtypes, an output that overlaps the input, arrays below
:data:`MIN_BANDED_SIZE`) goes to scipy itself: the same results.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

#: Elements per band (rows x row length): the band's input rows, its output and one scratch
#: array stay in a 1 MB L2 cache (16 rows of a 1400-pixel image; measured best of 8/16/32).
BAND_ELEMENTS = 16 * 1400
#: Arrays smaller than this go to scipy (the per-call cost of numpy's operations dominates there).
MIN_BANDED_SIZE = 1 << 16

_DBL_EPSILON = float(np.finfo(np.float64).eps)


def kernel_symmetry(weights: np.ndarray) -> int:
    """1 (symmetric), -1 (antisymmetric) or 0, as ``NI_Correlate1D`` decides it (odd lengths only)."""
    w = np.asarray(weights, dtype=np.float64)
    c = w.size // 2
    if w.size % 2 == 0:
        return 0
    right, left = w[c + 1 :], w[:c][::-1]
    if not (np.abs(right - left) > _DBL_EPSILON).any():
        return 1
    if not (np.abs(right + left) > _DBL_EPSILON).any():
        return -1
    return 0


def _band_sum(src: np.ndarray, base: int, n: int, w: np.ndarray, sym: int, out: np.ndarray, tmp: np.ndarray) -> None:
    """``out`` (n rows) = the correlation along axis 0 of rows ``base .. base + n - 1`` of ``src``
    (the c rows before and after them present in ``src``)."""
    c = w.size // 2

    def rows(j: int) -> np.ndarray:  # the band's rows shifted j rows along the axis
        return src[base + j : base + j + n]

    if sym == 0:
        np.multiply(rows(c), w[2 * c], out=out)
        for j in range(-c, c):
            np.multiply(rows(j), w[c + j], out=tmp)
            out += tmp
        return
    np.multiply(rows(0), w[c], out=out)
    combine = np.add if sym > 0 else np.subtract
    for j in range(-c, 0):
        combine(rows(j), rows(-j), out=tmp)
        tmp *= w[c + j]
        out += tmp


def _along_lines(lines: np.ndarray, w: np.ndarray, sym: int, dst: np.ndarray) -> None:
    """The correlation along the contiguous axis of (n, L) ``lines`` into ``dst``, in bands of lines.

    Each band is copied into one flat float64 buffer, every line padded by its edge sample ``c``
    times on both sides, and the sums run over the flat buffer at once (the values between two
    lines are computed too and dropped): one long numpy operation per term instead of one per line.
    """
    c = w.size // 2
    n_lines, length = lines.shape
    width = length + 2 * c
    n_band = max(1, min(n_lines, 2 * BAND_ELEMENTS // width))
    pad = np.empty((n_band, width))
    acc = np.empty(n_band * width)
    tmp = np.empty(n_band * width)
    for r0 in range(0, n_lines, n_band):
        n = min(n_band, n_lines - r0)
        p = pad[:n]
        p[:, c : c + length] = lines[r0 : r0 + n]
        p[:, :c] = p[:, c : c + 1]
        p[:, c + length :] = p[:, c + length - 1 : c + length]
        m = n * width - 2 * c  # outputs at flat positions c .. n * width - c - 1
        _band_sum(pad.reshape(-1)[: n * width], c, m, w, sym, acc[:m], tmp[:m])
        dst[r0 : r0 + n] = acc[: n * width].reshape(n, width)[:, :length]


def correlate1d_nearest(
    a: np.ndarray, weights: np.ndarray, axis: int = -1, output: np.ndarray | None = None, *, banded: bool | None = None
) -> np.ndarray:
    """``scipy.ndimage.correlate1d(a, weights, axis, output, mode="nearest")``, the same bits, faster.

    Parameters
    ----------
    a
        Real array (any shape).  NaN and Inf propagate as in scipy (the same operations).
    weights
        1-D kernel (float64 after conversion).
    axis
        The axis filtered.
    output
        Optional array of ``a``'s shape to write to (its dtype is the result's); None: ``a``'s dtype.
    banded
        None: the banded numpy path for C-contiguous float32 / float64 arrays of at least
        :data:`MIN_BANDED_SIZE` elements with an odd kernel and an output (float32 / float64,
        C-contiguous) that does not overlap ``a``; scipy otherwise.
        True: the banded path wherever it applies, whatever the size; False: scipy.

    Returns
    -------
    numpy.ndarray
        The output array.
    """
    arr = np.asarray(a)
    w = np.asarray(weights, dtype=np.float64)
    ax = axis + arr.ndim if axis < 0 else axis
    fits = (
        w.ndim == 1 and w.size % 2 == 1 and arr.ndim >= 1 and 0 <= ax < arr.ndim
        and arr.dtype in (np.float32, np.float64) and arr.flags.c_contiguous and arr.size > 0
        and (output is None or (isinstance(output, np.ndarray) and output.shape == arr.shape
                                and output.dtype in (np.float32, np.float64) and output.flags.c_contiguous
                                and not np.may_share_memory(output, arr)))
    )
    if not fits or banded is False or (banded is None and arr.size < MIN_BANDED_SIZE):
        return ndimage.correlate1d(arr, w, axis=axis, output=output, mode="nearest")
    out = np.empty(arr.shape, dtype=arr.dtype) if output is None else output
    length = arr.shape[ax]
    inner = int(np.prod(arr.shape[ax + 1 :], dtype=np.int64))
    sym = kernel_symmetry(w)
    c = w.size // 2
    if inner == 1:
        _along_lines(arr.reshape(-1, length), w, sym, out.reshape(-1, length))
        return out
    src3 = arr.reshape(-1, length, inner)
    dst3 = out.reshape(-1, length, inner)
    direct = arr.dtype == np.float64 and out.dtype == np.float64
    n_band = max(1, min(length, BAND_ELEMENTS // inner))  # whole rows of `inner` contiguous samples
    tmp = np.empty((n_band, inner))
    acc = None if direct else np.empty((n_band, inner))
    for src, dst in zip(src3, dst3):
        for r0 in range(0, length, n_band):
            n = min(n_band, length - r0)
            lo, hi = r0 - c, r0 + n + c
            if lo >= 0 and hi <= length:
                block, base = (src, r0) if arr.dtype == np.float64 else (src[lo:hi].astype(np.float64), c)
            else:  # the band and its neighbours, edge rows replicated, in float64
                idx = np.clip(np.arange(lo, hi), 0, length - 1)
                block, base = src.take(idx, axis=0).astype(np.float64, copy=False), c
            o = dst[r0 : r0 + n] if direct else acc[:n]  # type: ignore[index]
            _band_sum(block, base, n, w, sym, o, tmp[:n])
            if not direct:
                dst[r0 : r0 + n] = o
    return out


def convolve1d_nearest(
    a: np.ndarray, weights: np.ndarray, axis: int = -1, output: np.ndarray | None = None, *, banded: bool | None = None
) -> np.ndarray:
    """``scipy.ndimage.convolve1d(a, weights, axis, output, mode="nearest")``, the same bits (odd kernels banded).

    scipy's ``convolve1d`` is ``correlate1d`` with the kernel reversed (and, for even lengths, the
    origin moved: those go to scipy).  See :func:`correlate1d_nearest`.
    """
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1 or w.size % 2 == 0:
        return ndimage.convolve1d(a, w, axis=axis, output=output, mode="nearest")
    return correlate1d_nearest(a, w[::-1], axis, output, banded=banded)
