"""Weighted Gray-Edge: Gray-Edge with photometric edge weights favouring specular edges.

Follows Gijsenij's ``weightedGE.m`` with ``compute_spvar.m`` (found in a public
copy of Gijsenij's colour-constancy code; repository not identified).  Start
from the white estimate; in each iteration the image is divided by
``sqrt(3) e`` of the previous iteration's estimate ``e`` (cumulatively), and

* per channel, the 1st-order Gaussian-derivative magnitude ``|grad I_c|``
  (gDer's kernels, sigma = 2), the specular variant
  ``S = |(grad R + grad G + grad B) / sqrt(3)|`` and the colour gradient
  ``|grad| = sqrt(sum_c |grad I_c|^2)``;
* weight ``w = (S / |grad|)^kappa``, capped at 1;
* kept pixels: not within ``floor(sigma) + 1`` pixels of the border, inside the
  user mask, not next to a pixel whose largest channel *equals* the
  saturation level in the current (corrected) image (3x3 dilated; this only
  happens in the first iteration, when the image is not yet divided), and with
  a non-zero gradient;
* ``e_c = (sum (w |grad I_c|)^p)^(1/p)``, normalised; the total estimate is the
  product of the iterations' estimates.

It stops after ``max_iterations`` (10) or when an iteration's estimate is within
``tolerance_deg`` (0.05) degrees of white.  Because derivatives are linear, the
cumulative correction is applied to the derivatives (computed once).

Numerics: float64 (the stopping test compares angles of 0.05 degrees); the
image is divided by a power of two (exact).  Negative pixels: filtered signed,
as the reference does (the magnitudes are non-negative).

Deviations (kept): pixels with a zero gradient get weight 0 instead of the
reference's ``< eps`` mask on 8-bit-scaled values (the same sum: their edge
strength is 0); masks that remove every pixel fall back (a saturation mask
removing every candidate is ignored; a user mask plus border removing every
pixel gives every pixel), where the reference divides 0 by 0; an estimate
with a zero channel is a valid estimate (no light in that channel: a channel
that is 0 everywhere, or has no edge at any kept pixel, gets 0) and every
division by it, in the weights and in the saturation test's corrected image,
uses the channel floored at :data:`ESTIMATE_FLOOR` (1e-12 of the largest), so
neither meets 0/0 or x/0 (the reference divides by 0 and returns NaN).

Degenerate input: a black image, or one without any non-zero gradient inside
the border, gives the neutral ``(1, 1, 1) / sqrt(3)`` (no edges to weigh; the
project's rule for unusable statistics); NaN or infinite pixels are refused
(``InvalidImageError``, as every method).

References
----------
A. Gijsenij, Th. Gevers, J. van de Weijer, "Improving Color Constancy by
Photometric Edge Weighting", IEEE TPAMI 34(5), 2012.
"""

from __future__ import annotations

import math

import numpy as np

from ccnord_usd.constancy._image import (
    as_mask,
    dilate33,
    finish,
    integer_power,
    or_all,
    remove_border,
    shared,
    signed_planes64,
)
from ccnord_usd.constancy.methods._derivatives import derivative_planes

_SQRT3 = math.sqrt(3.0)
_INV_SQRT3 = 1.0 / math.sqrt(3.0)
#: Smallest divisor a channel of an estimate gives (its largest channel is at least 1 there): a zero
#: channel is divided by this instead of 0 (weights and saturation test alike).
ESTIMATE_FLOOR = 1e-12


class _ReferenceSaturation:
    """weightedGE.m's saturation test: ``max == level`` on its cumulatively corrected image, 3x3 dilated.

    The reference divides its image by ``sqrt(3) * ill`` in every iteration.  The
    corrected image is built only once some pixel could reach the level (the
    channel maxima divided by the divisors so far, with a margin for rounding)
    and is then divided in place each iteration, as the reference does.
    """

    def __init__(self, arr: np.ndarray, level: float, where: np.ndarray, xmax: np.ndarray | None = None) -> None:
        self.arr, self.level, self.where = arr, float(level), where
        if xmax is None:  # per channel maximum of the input (given by the caller when it has it)
            xmax = arr.reshape(-1, 3).max(axis=0)
        self.xmax = np.asarray(xmax, dtype=np.float64)
        self.divisors: list[np.ndarray] = []
        self.image: np.ndarray | None = None

    def drop(self, ill: np.ndarray) -> np.ndarray | None:
        """Bool over the candidate pixels: removed in this iteration (None: none, or all of them)."""
        # The first divisor is exactly 1: sqrt(3) * (1 / sqrt(3)).  A zero channel of ``ill`` is
        # floored like the weights' inverse (module docstring): no 0/0 NaN hides a saturated pixel.
        d = np.maximum(_SQRT3 * ill, ESTIMATE_FLOOR)
        self.divisors.append(d)
        if self.image is not None:
            self.image /= d[:, None, None]
        else:
            bound = self.xmax / np.prod(self.divisors, axis=0)
            if not float(bound.max()) * (1.0 + 1e-9) >= self.level:
                return None
            self.image = np.array(self.arr.transpose(2, 0, 1), dtype=np.float64, order="C")
            for step in self.divisors:
                self.image /= step[:, None, None]
        t = self.image
        sat = np.maximum(np.maximum(t[0], t[1]), t[2]) == self.level
        if not sat.any():
            return None
        out = dilate33(sat).ravel()[self.where]
        return None if out.all() else out


def _pixel_major_take(a: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``a[:, mask]`` for a (3, N) array and ``index = flatnonzero(mask)``: the same values and layout
    ((3, n) with strides (8, 24): numpy's result of a mask on the second axis), one row at a time."""
    out = np.empty((index.size, a.shape[0]), dtype=a.dtype)
    for c in range(a.shape[0]):
        out[:, c] = a[c].take(index)
    return out.T


#: Pixels per chunk of :func:`_edge_weights` (its temporaries, 128 kB each, stay in the L2 cache).
WEIGHT_CHUNK = 16384


def _edge_weights(
    inv: np.ndarray, dx: np.ndarray, dy: np.ndarray, mag2: np.ndarray, wexp: float | None, out: np.ndarray
) -> np.ndarray:
    """One iteration's specular weights ``min(S^2 / |grad|^2, 1)^wexp`` of the image corrected by ``inv``.

    Parameters
    ----------
    inv
        (3,) float64 per-channel factors of the correction (1 / the cumulative estimate).
    dx, dy, mag2
        (3, N) float64 derivatives of the candidate pixels and their squared magnitudes
        (``dx^2 + dy^2``, every pixel with some channel > 0).
    wexp
        Exponent of the squared ratio (``kappa p / 2``, or ``kappa / 2`` for ``p = inf``);
        None: ``kappa = 0``, every weight 1.
    out
        (N,) float64 array the weights are written to (returned).

    Notes
    -----
    ``S^2 = ((inv . dx)^2 + (inv . dy)^2) / 3`` and ``|grad|^2 = inv^2 . mag2`` per pixel
    (``S <= |grad|`` by Cauchy-Schwarz; the cap at 1 only removes round-off).  Computed per
    chunk of :data:`WEIGHT_CHUNK` pixels with the same element-wise operations as on whole
    rows (the same bits), so the chain of temporaries stays in cache instead of streaming ~15
    full-size arrays through memory per iteration.
    """
    if wexp is None:
        out.fill(1.0)
        return out
    inv2 = inv * inv
    n = out.shape[0]
    ones = np.ones(min(n, WEIGHT_CHUNK))  # the cap as an array: numpy's SIMD minimum skips a scalar (4x slower)
    for a in range(0, n, WEIGHT_CHUNK):
        b = min(a + WEIGHT_CHUNK, n)
        s2 = inv @ dx[:, a:b]  # sum_c of the corrected derivatives (sqrt(3) S)
        s2 *= s2
        sy = inv @ dy[:, a:b]
        sy *= sy
        s2 += sy
        s2 *= 1.0 / 3.0  # S^2 of the corrected image
        grad2 = inv2 @ mag2[:, a:b]  # |grad|^2 of the corrected image
        np.divide(s2, grad2, out=s2)  # grad2 > 0: zero gradients were dropped
        np.minimum(s2, ones[: b - a], out=s2)  # the weight is capped at 1
        out[a:b] = integer_power(s2, wexp, overwrite=True)
    return out


def weighted_gray_edge(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    kappa: float = 10.0,
    p: float = 5.0,
    sigma: float = 2.0,
    max_iterations: int = 10,
    tolerance_deg: float = 0.05,
    saturation_level: float | None = 1.0,
) -> np.ndarray:
    """Weighted Gray-Edge estimate (unit-norm RGB).

    Parameters
    ----------
    kappa
        Exponent of the specular weight (>= 0).
    p
        Minkowski norm of the weighted edges.
    sigma
        Gaussian derivative scale (> 0).
    max_iterations
        Bound on the refinement loop (>= 1; the reference's 10).
    tolerance_deg
        Stop when an iteration's estimate is within this angle of white.
    saturation_level
        Pixels whose largest channel in the current corrected image equals it
        are removed with their 3x3 neighbours (``None``: no saturation mask).

    Returns
    -------
    numpy.ndarray
        (3,) float64, unit length, non-negative.  A channel with no edge at any kept pixel
        (e.g. 0 everywhere) is 0 (divisions by it use :data:`ESTIMATE_FLOOR`); a black image or
        one without any non-zero gradient gives the neutral ``(1, 1, 1) / sqrt(3)``.

    Raises
    ------
    InvalidImageError
        NaN or infinite pixels, or an image that is not (H, W, 3).
    ValueError
        ``max_iterations`` < 1 or ``p`` <= 0.
    """
    if max_iterations < 1:
        raise ValueError(f"max_iterations must be >= 1, got {max_iterations}")
    if not p > 0:
        raise ValueError(f"Minkowski norm p must be > 0, got {p}")
    img, scale, arr = signed_planes64(image)  # float64 / 2**k (exact), signed; read-only, shared
    h, w = arr.shape[:2]
    border = int(math.floor(sigma)) + 1
    base = or_all(remove_border(as_mask(mask, (h, w)), border))
    # Derivatives of the candidate pixels (1-D float64 arrays), computed once.  Without a user
    # mask the candidates are the rectangle inside the border: sliced, not boolean-indexed
    # (the same pixels in the same order).
    rect = mask is None and h > 2 * border and w > 2 * border
    dx = np.empty((3, int(base.sum())))
    dy = np.empty_like(dx)
    for out, order in ((dx, (1, 0)), (dy, (0, 1))):
        planes = derivative_planes(image, sigma, *order)  # shared with the 1st-order Gray-Edge
        for c in range(3):
            d = planes[c]
            if rect:
                out[c].reshape(h - 2 * border, w - 2 * border)[...] = d[border : h - border, border : w - border]
            else:
                out[c] = d[base]
    # the input's channel maxima (exact: the planes are float64 / 2**k)
    xmax = shared(image, "signed_planes64_max", lambda: img.reshape(3, -1).max(axis=1) * scale)
    del img
    # Per chunk of WEIGHT_CHUNK pixels (the temporaries stay in cache): squared edge strengths,
    # then (scaled so that the strongest edge is 1: squares and powers cannot overflow) |grad I_c|^p.
    n = dx.shape[1]
    chunks = [slice(a, min(a + WEIGHT_CHUNK, n)) for a in range(0, n, WEIGHT_CHUNK)]
    mag2 = np.empty_like(dx)  # per channel squared edge strength
    for sl in chunks:
        np.multiply(dx[:, sl], dx[:, sl], out=mag2[:, sl])
        mag2[:, sl] += dy[:, sl] * dy[:, sl]
    peak2 = np.maximum(np.maximum(mag2[0], mag2[1]), mag2[2])
    moving = peak2 > 0.0  # zero gradients add nothing (the reference masks them: no 0/0)
    if not moving.any():
        return finish(np.zeros(3))  # no edges at all: nothing to weigh
    top = float(peak2.max())
    del peak2
    kept = None if moving.all() else np.flatnonzero(moving)
    if kept is not None:  # the moving pixels in order, laid out as ``dx[:, moving]`` lays them out (pixel-major:
        # the BLAS products below round by layout), from one index for the three arrays (about 4x faster)
        dx, dy, mag2 = (_pixel_major_take(a, kept) for a in (dx, dy, mag2))
        n = dx.shape[1]
        chunks = [slice(a, min(a + WEIGHT_CHUNK, n)) for a in range(0, n, WEIGHT_CHUNK)]
    inv_top_sqrt, inv_top = 1.0 / math.sqrt(top), 1.0 / top
    magp = np.empty_like(mag2)
    for sl in chunks:
        dx[:, sl] *= inv_top_sqrt
        dy[:, sl] *= inv_top_sqrt
        mag2[:, sl] *= inv_top
        mag = np.sqrt(mag2[:, sl])
        magp[:, sl] = mag if math.isinf(p) else integer_power(mag, p, overwrite=True)
    if math.isinf(p):
        wexp = kappa / 2.0  # the maximum of w |grad I_c|
    else:
        wexp = kappa * p / 2.0  # (w |grad I_c|)^p = min(S^2 / |grad|^2, 1)^(kappa p / 2) |grad I_c|^p
    # Where base pixels sit in the image, for the reference's saturation test (max == level, dilated).
    where = np.flatnonzero(base.ravel())
    if kept is not None:
        where = where[kept]
    saturation = None if saturation_level is None else _ReferenceSaturation(arr, saturation_level, where, xmax)
    ill = np.full(3, _INV_SQRT3)  # the previous iteration's estimate (white to start)
    total = np.ones(3)  # cumulative illuminant (product of the iterations' estimates)
    cos_tol = math.cos(math.radians(tolerance_deg))
    wp = np.empty(dx.shape[1])  # the weights (w |grad I_c|)^p / |grad I_c|^p of one iteration, reused
    for _ in range(int(max_iterations)):
        inv = 1.0 / np.maximum(total, ESTIMATE_FLOOR)  # a zero channel of the estimate must not give inf
        wp = _edge_weights(inv, dx, dy, mag2, wexp if kappa > 0 else None, wp)
        if saturation is not None:
            drop = saturation.drop(ill)
            if drop is not None:
                wp[drop] = 0.0  # removed from the sums
        if math.isinf(p):
            est = inv * (magp * wp).max(axis=1)
        else:
            est = inv * (magp @ wp) ** (1.0 / p)  # e_c = (sum (w |grad I_c| / total_c)^p)^(1/p)
        if not (np.isfinite(est).all() and est.max() > 0.0):
            break
        est = est / math.sqrt(float(est @ est))
        total = total * est
        total /= total.max()
        ill = est
        if float(est.sum()) * _INV_SQRT3 > cos_tol:
            break
    return finish(total)
