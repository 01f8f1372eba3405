"""Per-pixel grayness measures shared by Grayness Index and MSGP (gray-pixel methods).

A gray surface under one light has the same log-contrast in every channel (the
light is a constant offset in log space), so channel differences of log
derivatives vanish at gray pixels.  These measures select pixels by very small
differences (on an evenly shaded surface the log-chroma derivative is zero up
to round-off), so everything here runs in float64: float32 round-off changes
which pixels win.

The conventions follow the authors' MATLAB code (Yang et al.'s ``DerivGauss.m``,
Qian et al.'s ``GPconstancy_GI.m`` and ``GetGreyidx_angular.m``):

* derivative of Gaussian: the 2-D kernel ``-x exp(-(x^2 + y^2) / (2 sigma^2)) /
  (pi sigma^2)`` on the integer grid ``|x|, |y| <= w`` with ``w`` the largest of
  1..50 whose Gaussian factor exceeds 1e-6 (``w = 2`` for sigma 0.5), applied as
  a convolution with replicated edges (``imfilter(.., 'conv', 'replicate')``);
  on a unit ramp its response is 0.4425 for sigma 0.5 (the kernel is not
  normalised, unlike scipy's ``gaussian_filter(order=1)``, which gives 0.860);
* 7x7 mean filter with wrap-around borders (``imfilter(.., 'circular')``);
* exact zeros become MATLAB's ``eps`` (2.2e-16) before a logarithm.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from ccnord_usd.constancy._image import as_linear_image

#: Replaces exact zeros before logarithms and in angle computations (MATLAB ``eps``).
EPS = float(np.finfo(np.float64).eps)

#: Gaussian factor below which ``DerivGauss.m`` truncates its kernel.
GAUSSIAN_DIE_OFF = 1e-6


def gray_pixel_planes(image: np.ndarray) -> np.ndarray:
    """Validated (3, H, W) float64 planes of an (H, W, 3) image, negatives replaced by their magnitude.

    The image is not rescaled (the methods' thresholds are absolute and their
    rankings depend on round-off).  Negative values (noise) become ``abs()``,
    the policy of van de Weijer's ``general_cc.m``; the reference gray-pixel
    code takes their logarithm and fails.  NaN / Inf raise
    :class:`~ccnord_usd.constancy._image.InvalidImageError`.
    """
    planes = as_linear_image(image, clip_negative=False, planes=True)
    return np.abs(planes, out=planes)


def derivative_kernels(sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """The two 1-D factors of ``DerivGauss.m``'s 2-D kernel ``-x G(x) G(y) / (pi sigma^2)``.

    Returns
    -------
    derivative, smoothing
        ``-x exp(-x^2 / (2 sigma^2)) / (pi sigma^2)`` and ``exp(-y^2 / (2 sigma^2))``
        on ``-w..w`` (float64, not normalised: the reference does not normalise).
    """
    if not sigma > 0:
        raise ValueError(f"sigma must be > 0, got {sigma}")
    ssq = float(sigma) ** 2
    pw = np.arange(1, 51, dtype=np.float64)
    above = np.flatnonzero(np.exp(-(pw * pw) / (2.0 * ssq)) > GAUSSIAN_DIE_OFF)
    width = int(pw[above[-1]]) if above.size else 1
    x = np.arange(-width, width + 1, dtype=np.float64)
    gauss = np.exp(-(x * x) / (2.0 * ssq))
    return -x * gauss / (math.pi * ssq), gauss


def derivative_magnitude(channel: np.ndarray, sigma: float = 0.5) -> np.ndarray:
    """``DerivGauss.m``: sqrt(ax^2 + ay^2) of a 2-D float64 array.

    ``ax`` is the convolution with the kernel ``-x G(x) G(y) / (pi sigma^2)``
    (x = column), ``ay`` with its transpose; edges are replicated.  The 2-D
    kernel is separable, so it is applied as two 1-D convolutions.  Finite
    input gives finite output (for magnitudes below about 1e150).
    """
    kd, kg = derivative_kernels(sigma)
    a = np.asarray(channel, dtype=np.float64)
    ax = ndimage.convolve1d(ndimage.convolve1d(a, kg, axis=0, mode="nearest"), kd, axis=1, mode="nearest")
    ay = ndimage.convolve1d(ndimage.convolve1d(a, kg, axis=1, mode="nearest"), kd, axis=0, mode="nearest")
    np.multiply(ax, ax, out=ax)
    np.multiply(ay, ay, out=ay)
    ax += ay
    return np.sqrt(ax, out=ax)


def box7(a: np.ndarray) -> np.ndarray:
    """7x7 mean filter with wrap-around borders (MATLAB ``imfilter(a, fspecial('average', 7), 'circular')``).

    Like the reference, the sum of the 49 products ``a * (1/49)`` (summed along
    rows, then columns; direct sums, not a running sum): a window of zeros gives
    exactly 0 and a constant window the constant up to a few ulp.  The
    reference masks pixels that are exactly 0 after this filter.
    """
    w = 1.0 / 49.0
    x = np.pad(np.asarray(a, dtype=np.float64) * w, 3, mode="wrap")
    h, wd = a.shape
    rows = x[:, 0:wd].copy()
    for k in range(1, 7):
        rows += x[:, k : k + wd]
    out = rows[0:h].copy()
    for k in range(1, 7):
        out += rows[k : k + h]
    return out


def replace_zeros(a: np.ndarray) -> np.ndarray:
    """``a`` with exact zeros replaced by :data:`EPS` (a copy; the reference's ``R(R==0) = eps``)."""
    out = np.array(a, dtype=np.float64, copy=True)
    out[out == 0.0] = EPS
    return out


def log_chroma_grayness(planes: np.ndarray, sigma: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grayness Index map of ``GPconstancy_GI.m`` for a (3, H, W) float64 non-negative image.

    Steps: 7x7 mean filter of each channel; pixels that are exactly 0 after it
    are flagged and set to ``eps``; ``gi = sqrt(|d log(r / (r+g+b))|^2 +
    |d log(b / (r+g+b))|^2)`` with :func:`derivative_magnitude`.

    Returns
    -------
    gi, contrast, zero
        The GI map (not yet masked or filtered); per pixel the largest channel
        derivative magnitude of the filtered image (the reference's low-contrast
        test is ``contrast <= delta``); pixels with a zero channel after the
        filter (the reference masks them).
    """
    sm = np.empty_like(planes, dtype=np.float64)
    for c in range(3):
        sm[c] = box7(planes[c])
    zero = (sm[0] == 0.0) | (sm[1] == 0.0) | (sm[2] == 0.0)
    sm[sm == 0.0] = EPS
    contrast = derivative_magnitude(sm[0], sigma)
    for c in (1, 2):
        np.maximum(contrast, derivative_magnitude(sm[c], sigma), out=contrast)
    log_norm = np.log(sm[0] + sm[1] + sm[2])
    gr = derivative_magnitude(np.log(sm[0]) - log_norm, sigma)
    gb = derivative_magnitude(np.log(sm[2]) - log_norm, sigma)
    np.multiply(gr, gr, out=gr)
    np.multiply(gb, gb, out=gb)
    gr += gb
    return np.sqrt(gr, out=gr), contrast, zero


def angular_grayness(planes: np.ndarray, sigma: float = 0.5) -> np.ndarray:
    """Angular gray-pixel map of ``GetGreyidx_angular.m`` (second output) for a (3, H, W) float64 image.

    Per pixel the angle (radians) between ``(|d log R|, |d log G|, |d log B|)``
    (exact zeros of R, G, B and of the derivatives replaced by ``eps``) and
    (1, 1, 1); pixels where all three derivatives are below ``eps`` (flat) get
    the map's largest angle; then a 7x7 mean filter (wrap-around borders).
    Masking by the caller comes after this filter, as in the reference.
    """
    m = np.empty_like(planes, dtype=np.float64)
    for c in range(3):
        m[c] = derivative_magnitude(np.log(replace_zeros(planes[c])), sigma)
    flat = (m[0] < EPS) & (m[1] < EPS) & (m[2] < EPS)
    m[m == 0.0] = EPS
    norm = np.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
    u = 1.0 / math.sqrt(3.0)
    cosang = (m[0] / norm) * u + (m[1] / norm) * u + (m[2] / norm) * u
    np.clip(cosang, -1.0, 1.0, out=cosang)  # real(acos(.)) of a dot product just above 1 is 0
    angle = np.arccos(cosang)
    if flat.any():
        angle[flat] = angle.max()
    return box7(angle)


def grayest_threshold(values: np.ndarray, k: int) -> float:
    """The ``k``-th smallest of ``values`` (1-based; ``sort(v)(k)``); pixels ``<=`` it are the chosen ones."""
    flat = values.ravel()
    k = max(1, min(int(k), flat.size))
    return float(np.partition(flat, k - 1)[k - 1])


def number_of_gray_pixels(npre_percent: float, height: int, width: int) -> int:
    """``floor(Npre * H * W / 100)`` evaluated in the reference's order, at least 1."""
    return max(1, int(math.floor(float(npre_percent) * height * width / 100.0)))
