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

from ccnord_usd.constancy._image import abs_planes64
from ccnord_usd.constancy.methods._correlate import convolve1d_nearest

#: Replaces exact zeros before logarithms and in angle computations (MATLAB ``eps``).
EPS = float(np.finfo(np.float64).eps)

#: Gaussian factor below which ``DerivGauss.m`` truncates its kernel.
GAUSSIAN_DIE_OFF = 1e-6


def gray_pixel_planes(image: np.ndarray) -> np.ndarray:
    """Validated (3, H, W) float64 planes of an (H, W, 3) image, negatives replaced by their magnitude.

    The image is not rescaled (the methods' thresholds are absolute and their
    rankings depend on round-off).  Negative values (noise) become ``abs()``,
    the project's policy for methods that need non-negative pixels (the
    ``"abs"`` of :func:`~ccnord_usd.constancy._image.apply_negative_policy`,
    as van de Weijer's ``general_cc.m``); the reference gray-pixel code takes
    their logarithm and fails.  NaN / Inf raise
    :class:`~ccnord_usd.constancy._image.InvalidImageError`.  Inside
    :func:`~ccnord_usd.constancy._image.shared_image_work` the planes are shared (read-only).
    """
    return abs_planes64(image)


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


def derivative_magnitude(
    channel: np.ndarray,
    sigma: float = 0.5,
    *,
    squared: bool = False,
    out: np.ndarray | None = None,
    work: np.ndarray | None = None,
) -> np.ndarray:
    """``DerivGauss.m``: sqrt(ax^2 + ay^2) of a 2-D float64 array (``squared``: ax^2 + ay^2).

    ``ax`` is the convolution with the kernel ``-x G(x) G(y) / (pi sigma^2)``
    (x = column), ``ay`` with its transpose; edges are replicated.  The 2-D
    kernel is separable, so it is applied as two 1-D convolutions.  Finite
    input gives finite output (for magnitudes below about 1e150).  ``out``
    (the result) and ``work`` (two scratch planes, shape (2, H, W)) may be
    given to reuse memory; neither may be ``channel``.
    """
    kd, kg = derivative_kernels(sigma)
    a = np.asarray(channel, dtype=np.float64)
    ax = np.empty(a.shape) if out is None else out
    tmp, ay = np.empty((2, *a.shape)) if work is None else work
    convolve1d_nearest(a, kg, axis=0, output=tmp)  # scipy's convolve1d bits, in bands (._correlate)
    convolve1d_nearest(tmp, kd, axis=1, output=ax)
    convolve1d_nearest(a, kg, axis=1, output=tmp)
    convolve1d_nearest(tmp, kd, axis=0, output=ay)
    np.multiply(ax, ax, out=ax)
    np.multiply(ay, ay, out=ay)
    ax += ay
    return ax if squared else np.sqrt(ax, out=ax)


def box7(a: np.ndarray) -> np.ndarray:
    """7x7 mean filter with wrap-around borders (MATLAB ``imfilter(a, fspecial('average', 7), 'circular')``).

    Like the reference, the sum of the 49 products ``a * (1/49)`` (summed along
    rows, then columns, as direct sums of 2 + 2 + 2 + 1 terms, not a running sum): a window of zeros gives
    exactly 0 and a constant window the constant up to a few ulp.  The
    reference masks pixels that are exactly 0 after this filter.
    """
    h, wd = a.shape
    x = np.empty((h + 6, wd + 6))  # wrap-around padding by 3, then the products a * (1/49)
    np.multiply(a, 1.0 / 49.0, out=x[3 : h + 3, 3 : wd + 3])
    if h >= 3 and wd >= 3:
        x[3 : h + 3, :3] = x[3 : h + 3, wd : wd + 3]
        x[3 : h + 3, wd + 3 :] = x[3 : h + 3, 3:6]
        x[:3] = x[h : h + 3]
        x[h + 3 :] = x[3:6]
    else:
        x = np.pad(np.asarray(a, dtype=np.float64) * (1.0 / 49.0), 3, mode="wrap")
    out = np.empty((h, wd))
    for r0 in range(0, h, BOX7_BAND):  # bands of output rows: the temporaries stay in cache
        r1 = min(r0 + BOX7_BAND, h)
        xb = x[r0 : r1 + 6]  # the band's rows and the 6 below it (the row sums are recomputed there)
        s2 = xb[:, :-1] + xb[:, 1:]  # sums of 2, 4, then 4 + 2 + 1 = 7 terms along rows, then along columns
        s4 = s2[:, :-2] + s2[:, 2:]
        rows = s4[:, :wd] + s2[:, 4 : 4 + wd]
        rows += xb[:, 6 : 6 + wd]
        n = r1 - r0
        s2 = rows[:-1] + rows[1:]
        s4 = s2[:-2] + s2[2:]
        ob = out[r0:r1]
        np.add(s4[:n], s2[4 : 4 + n], out=ob)
        ob += rows[6 : 6 + n]
    return out


#: Output rows per band of :func:`box7` (the same sums, element by element, as whole-image passes).
BOX7_BAND = 24


def reference_kernel(sigma: float = 0.5) -> np.ndarray:
    """``DerivGauss.m``'s 2-D kernel with its own arithmetic (rows y, columns x, ``meshgrid`` layout)."""
    w = derivative_kernels(sigma)[0].size // 2
    ssq = float(sigma) ** 2
    x, y = np.meshgrid(np.arange(-w, w + 1.0), np.arange(-w, w + 1.0))
    return -x * np.exp(-(x * x + y * y) / (2.0 * ssq)) / (math.pi * ssq)


def squared_derivative_at(channel: np.ndarray, flat_index: np.ndarray, sigma: float = 0.5) -> np.ndarray:
    """ax^2 + ay^2 of ``DerivGauss.m`` at the given pixels only (flat C-order indices of ``channel``).

    Summed like Octave's ``conv2`` (kernel column outer, row inner) with
    replicated edges (clipped indices), so it equals the reference's value.
    """
    k = reference_kernel(sigma)
    n = k.shape[0]
    w = n // 2
    h, wd = channel.shape
    r, c = np.divmod(np.asarray(flat_index, dtype=np.intp), wd)
    rows = [np.clip(r + w - i, 0, h - 1) * wd for i in range(n)]  # output (r, c) adds k[i, j] * a[r + w - i, c + w - j]
    cols = [np.clip(c + w - j, 0, wd - 1) for j in range(n)]
    flat = channel.ravel()
    near = {(i, j): flat[rows[i] + cols[j]] for i in range(n) for j in range(n)}
    ax = np.zeros(r.size)
    ay = np.zeros(r.size)
    for j in range(n):
        for i in range(n):
            if k[i, j] != 0.0:
                ax += k[i, j] * near[i, j]
            if k[j, i] != 0.0:
                ay += k[j, i] * near[i, j]
    return ax * ax + ay * ay


def log_chroma_grayness(
    planes: np.ndarray, sigma: float = 0.5, *, delta: float = 0.0, need: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grayness Index map of ``GPconstancy_GI.m`` for a (3, H, W) float64 non-negative image.

    Steps: 7x7 mean filter of each channel; pixels that are exactly 0 after it
    are flagged and set to ``eps``; ``gi = sqrt(|d log(r / (r+g+b))|^2 +
    |d log(b / (r+g+b))|^2)`` with :func:`derivative_magnitude`.

    Parameters
    ----------
    delta
        Low-contrast threshold: a pixel is low contrast when every channel's
        derivative magnitude of the filtered image is ``<= delta``.
    need
        Pixels whose low-contrast status is wanted (None: all).  The first
        channel is filtered everywhere; the others only where the pixel is
        still a candidate (at the pixels themselves, in the reference's
        order, when they are few), which saves two full filters on most images.

    Returns
    -------
    gi, low, zero
        The GI map (not yet masked or filtered); the low-contrast pixels among
        ``need``; pixels with a zero channel after the filter (the reference
        masks them).
    """
    sm = np.empty_like(planes, dtype=np.float64)
    for c in range(3):
        sm[c] = box7(planes[c])
    zero = (sm[0] == 0.0) | (sm[1] == 0.0) | (sm[2] == 0.0)
    sm[sm == 0.0] = EPS
    work = np.empty((2, *sm.shape[1:]))
    buf = np.empty(sm.shape[1:])
    d2 = float(delta) ** 2
    low = derivative_magnitude(sm[0], sigma, squared=True, out=buf, work=work) <= d2
    if need is not None:
        low &= need
    for c in (1, 2):
        idx = np.flatnonzero(low)
        if idx.size == 0:
            break
        if idx.size > low.size // 8:
            low &= derivative_magnitude(sm[c], sigma, squared=True, out=buf, work=work) <= d2
        else:
            low.ravel()[idx] = squared_derivative_at(sm[c], idx, sigma) <= d2
    log_norm = np.log(sm[0] + sm[1] + sm[2])
    gr = derivative_magnitude(np.log(sm[0]) - log_norm, sigma, work=work)
    gb = derivative_magnitude(np.log(sm[2]) - log_norm, sigma, out=buf, work=work)
    np.multiply(gr, gr, out=gr)
    np.multiply(gb, gb, out=gb)
    gr += gb
    return np.sqrt(gr, out=gr), low, zero


def _angle_from_magnitudes(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Angle between (m_R, m_G, m_B) (exact zeros -> eps) and (1, 1, 1), ``GetGreyidx_angular.m``'s arithmetic; flat mask."""
    flat = (m[0] < EPS) & (m[1] < EPS) & (m[2] < EPS)
    m[m == 0.0] = EPS
    norm = np.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
    u = 1.0 / math.sqrt(3.0)
    cosang = (m[0] / norm) * u + (m[1] / norm) * u + (m[2] / norm) * u
    np.clip(cosang, -1.0, 1.0, out=cosang)  # real(acos(.)) of a dot product just above 1 is 0
    return np.arccos(cosang), flat


def log_planes(planes: np.ndarray) -> np.ndarray:
    """``log`` of (3, H, W) non-negative planes, exact zeros replaced by ``eps`` first (no log(0))."""
    logs = np.array(planes, dtype=np.float64, copy=True)
    logs[logs == 0.0] = EPS
    return np.log(logs, out=logs)


def angular_grayness(
    planes: np.ndarray, sigma: float = 0.5, *, unfiltered: bool = False, logs: np.ndarray | None = None
):
    """Angular gray-pixel map of ``GetGreyidx_angular.m`` (second output) for a (3, H, W) float64 image.

    Per pixel the angle (radians) between ``(|d log R|, |d log G|, |d log B|)``
    (exact zeros of R, G, B and of the derivatives replaced by ``eps``) and
    (1, 1, 1); pixels where all three derivatives are below ``eps`` (flat) get
    the map's largest angle; then a 7x7 mean filter (wrap-around borders).
    Masking by the caller comes after this filter, as in the reference.
    The sums run in a faster order than the reference's (equal up to
    round-off; :class:`ReferenceOrderGrayness` recomputes chosen pixels in its
    order).  ``unfiltered=True`` also returns the angles before the filter and
    before the flat pixels are replaced, and computes the angle in a faster
    form (equal up to round-off; for ranking before such a recomputation).  ``logs``: :func:`log_planes` of
    ``planes`` if already computed.
    """
    if logs is None:
        logs = log_planes(planes)
    m = np.empty_like(logs)
    work = np.empty((2, *logs.shape[1:]))
    for c in range(3):
        derivative_magnitude(logs[c], sigma, out=m[c], work=work)
    if unfiltered:  # a faster form of the same angle (equal up to round-off), for ranking before a recomputation
        flat = (m[0] < EPS) & (m[1] < EPS) & (m[2] < EPS)
        np.maximum(m, EPS, out=m)
        norm = np.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
        cosang = m[0] + m[1]
        cosang += m[2]
        cosang /= norm
        cosang *= 1.0 / math.sqrt(3.0)
        np.minimum(cosang, 1.0, out=cosang)
        angle = np.arccos(cosang, out=cosang)
    else:
        angle, flat = _angle_from_magnitudes(m)
    raw = angle.copy() if unfiltered else angle
    if flat.any():
        angle[flat] = angle.max()
    if unfiltered:  # a running-sum mean filter: equal up to round-off, recomputed where it matters
        return ndimage.uniform_filter(angle, size=7, mode="wrap"), raw
    return box7(angle)


class ReferenceOrderGrayness:
    """The angular gray-pixel map at chosen pixels, summed in the order of the reference's ``conv2``.

    Octave's ``conv2(A, B, 'valid')`` (used by ``imfilter``) adds the products
    ``B(i, j) * A(..)`` one at a time, kernel column ``j`` outer, row ``i``
    inner, skipping zero weights.  Near zero the angle is acos of a dot product
    close to 1, so round-off of the derivative sums moves it by up to about
    1e-3 relative, enough to reorder MSGP's candidates and seeds.  Summing in
    the reference's order gives its values bit for bit; doing it only at the
    pixels that can be candidates keeps the cost small.
    """

    def __init__(self, planes: np.ndarray, sigma: float = 0.5, *, logs: np.ndarray | None = None) -> None:
        # the 2-D kernel with DerivGauss.m's own arithmetic (the separable factors round differently)
        self.kernel = reference_kernel(sigma)
        w = self.kernel.shape[0] // 2
        self.w = w
        self.h, self.width = planes.shape[1:]
        self.pw = self.width + 2 * w
        if logs is None:
            logs = log_planes(planes)
        self.logs = [np.pad(logs[c], w, mode="edge").ravel() for c in range(3)]
        # kernel entries in the reference's order (column j outer, row i inner), zero weights skipped
        mb = nb = 2 * w + 1
        self._terms_x = [(i, j, float(self.kernel[i, j])) for j in range(nb) for i in range(mb) if self.kernel[i, j] != 0.0]
        self._terms_y = [(i, j, float(self.kernel.T[i, j])) for j in range(nb) for i in range(mb) if self.kernel.T[i, j] != 0.0]
        self.flat_value = 0.0

    def raw_angle_at(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unfiltered angle at the pixels (rows, cols), flat pixels not yet replaced; and the flat mask."""
        base = rows * self.pw + cols
        n = 2 * self.w + 1
        m = np.empty((3, base.size))
        for c in range(3):
            flat_log = self.logs[c]
            # the 5x5 neighbourhood once: A(r + n-1-i, k + n-1-j) for every kernel entry (i, j)
            nb = {(i, j): flat_log[base + ((n - 1 - i) * self.pw + (n - 1 - j))] for i in range(n) for j in range(n)}
            ax = np.zeros(base.size)
            for i, j, b in self._terms_x:
                ax += b * nb[i, j]
            ay = np.zeros(base.size)
            for i, j, b in self._terms_y:
                ay += b * nb[i, j]
            m[c] = np.sqrt(ax * ax + ay * ay)
        return _angle_from_magnitudes(m)

    def angle_at(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Unfiltered angle at the pixels (rows, cols); flat pixels get :attr:`flat_value`."""
        angle, flat = self.raw_angle_at(rows, cols)
        angle[flat] = self.flat_value
        return angle

    def filtered_at(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """The 7x7-filtered (wrap-around) angle at the pixels (rows, cols), in the reference's order."""
        h, w = self.h, self.width
        rows = np.asarray(rows, dtype=np.intp)
        cols = np.asarray(cols, dtype=np.intp)
        # output (r, k) adds (1/49) * angle((r + 3 - i) mod h, (k + 3 - j) mod w), j outer, i inner
        row_off = [((rows + 3 - i) % h) * w for i in range(7)]
        col_off = [(cols + 3 - j) % w for j in range(7)]
        need = np.zeros(h * w, dtype=bool)
        for ro in row_off:
            for co in col_off:
                need[ro + co] = True
        q = np.flatnonzero(need)
        angle = np.zeros(h * w)
        angle[q] = self.angle_at(q // w, q % w)
        weight = 1.0 / 49.0
        out = np.zeros(rows.size)
        for j in range(7):
            co = col_off[j]
            for i in range(7):
                out += weight * angle[row_off[i] + co]
        return out


def grayest_threshold(values: np.ndarray, k: int) -> float:
    """The ``k``-th smallest of ``values`` (1-based; ``sort(v)(k)``); pixels ``<=`` it are the chosen ones."""
    flat = values.ravel()
    k = max(1, min(int(k), flat.size))
    return float(np.partition(flat, k - 1)[k - 1])


def number_of_gray_pixels(npre_percent: float, height: int, width: int) -> int:
    """``floor(Npre * H * W / 100)`` evaluated in the reference's order, at least 1."""
    return max(1, int(math.floor(float(npre_percent) * height * width / 100.0)))
