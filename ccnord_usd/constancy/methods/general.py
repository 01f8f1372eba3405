"""van de Weijer, Gevers and Gijsenij's general framework ``general_cc(njet, p, sigma)``.

The estimate of channel c is the Minkowski p-norm over the kept pixels of the
n-th order Gaussian-derivative edge strength of channel c (n = 0: the smoothed
channel itself), with gDer's kernels (:mod:`._derivatives`).  Gray World is
(0, 1, 0), Shades of Gray (0, p, 0), White Patch (0, inf, 0), Gray-Edge (1 or
2, p, sigma).  Kept pixels, as in ``general_cc.m``: not saturated (max channel
of the input >= ``saturation_level``, 3x3 dilated), not within
``floor(sigma) + 1`` pixels of the border (``set_border(mask, sigma + 1)``),
and inside the user mask.

Negative pixels (noise): ``general_cc.m`` takes ``abs()`` of the data whose
Minkowski norm it computes.  Without filtering (Gray World, Shades of Gray,
White Patch) that is ``|I|``, the shared policy of
:mod:`ccnord_usd.constancy._image`; with filtering the signed image is filtered
and the absolute value of the result is used (for derivatives the edge
magnitude is non-negative anyway), exactly as in the reference.

Deviations from ``general_cc.m`` (kept on purpose): a mask that removes every
pixel falls back to all pixels (the reference divides 0 by 0); ``sigma = 0``
with derivatives uses central differences (gDer's kernel is 0/0 there);
the Minkowski mean is taken instead of the sum (the same direction).

References
----------
J. van de Weijer, Th. Gevers, A. Gijsenij, "Edge-Based Color Constancy",
IEEE TIP 16(9), 2007 (and the authors' ``general_cc.m``).
"""

from __future__ import annotations

import math

import numpy as np

from ccnord_usd.constancy._image import (
    abs_planes64,
    as_mask,
    finish,
    minkowski_mean,
    minkowski_mean_given_max,
    or_all,
    remove_border,
    saturated_input_pixels,
    saturation_keep,
    validated_image_and_peak,
)
from ccnord_usd.constancy.methods._derivatives import derivative_planes


#: What the filtering path does with negative values before filtering: "keep" (signed), as general_cc.m.
FILTER_NEGATIVE = "keep"


def kept_pixels(
    img: np.ndarray, mask: np.ndarray | None, saturation_level: float | None, border: int, scale: float = 1.0
) -> np.ndarray:
    """User mask AND not saturated AND not in the border of a (3, H, W) image; all pixels if that is empty.

    ``scale``: ``img`` is the image divided by ``scale`` (see ``as_scaled_planes``).
    """
    keep = as_mask(mask, img.shape[1:])
    keep &= saturation_keep(img, saturation_level, scale=scale)
    remove_border(keep, border)
    return or_all(keep)


def general_cc(
    image: np.ndarray,
    njet: int = 0,
    p: float = 1.0,
    sigma: float = 0.0,
    mask: np.ndarray | None = None,
    *,
    saturation_level: float | None = 1.0,
) -> np.ndarray:
    """The general Gray-World / Shades-of-Gray / Gray-Edge estimator.

    Parameters
    ----------
    image
        (H, W, 3) linear RGB (see :mod:`ccnord_usd.constancy._image` for the conventions
        on negatives, HDR, NaN, masks and fallbacks).
    njet
        Derivative order: 0, 1 or 2.
    p
        Minkowski norm (> 0; ``math.inf`` for the maximum).  Values are divided
        by the channel maximum before powering, so large ``p`` cannot overflow.
    sigma
        Gaussian scale in pixels (0: no smoothing).
    mask
        (H, W) bool, True where pixels may be used.
    saturation_level
        Pixels whose largest channel (of the input as given) reaches it are
        removed (3x3 dilated).  The reference uses 255 on 8-bit-scaled data; the
        rendered datasets are exposure-scaled to [0, 1], so the default is 1.0.
        ``None``: no saturation mask.

    Notes
    -----
    Everything runs in float64.  With derivatives or smoothing (``njet > 0`` or
    ``sigma > 0``) the signed image divided by a power of two (exact) is filtered
    (:func:`~ccnord_usd.constancy.methods._derivatives.derivative_planes`; shared with
    the other Gray-Edge orders and Weighted Gray-Edge inside
    :func:`~ccnord_usd.constancy._image.shared_image_work`; before 2026-12-16 this was
    float32 planes divided by the peak, about 1e-5 degrees away).  Negative values:
    see the module docstring.

    Returns
    -------
    (3,) float64 unit-norm estimate.
    """
    if njet not in (0, 1, 2):
        raise ValueError(f"njet must be 0, 1 or 2, got {njet}")
    if not (p > 0 or math.isinf(p)):
        raise ValueError(f"Minkowski norm p must be > 0, got {p}")
    if sigma < 0:
        raise ValueError(f"sigma must be >= 0, got {sigma}")
    arr, peak = validated_image_and_peak(image)
    # The saturation test on the input values (signed, before any scaling), 3x3 dilated.
    keep = as_mask(mask, arr.shape[:2])
    keep &= ~saturated_input_pixels(image, saturation_level, dilate=True)
    keep = or_all(remove_border(keep, int(math.floor(sigma)) + 1))
    if not peak > 0.0:
        return finish(np.zeros(3))  # black image
    everything = bool(keep.all())
    if njet == 0 and sigma == 0:
        planes = abs_planes64(image)  # plain statistics of |I| (general_cc's abs)
    elif njet == 0:
        planes = derivative_planes(image, sigma, 0, 0, share=False)  # smoothed, signed; abs below
    elif njet == 1:
        gx, gy = derivative_planes(image, sigma, 1, 0), derivative_planes(image, sigma, 0, 1)
    else:  # Lxx, Lyy, Lxy (the x-passes of Lyy and Lxy are the 1st order's, shared)
        gxx = derivative_planes(image, sigma, 2, 0, share=False)
        gyy = derivative_planes(image, sigma, 0, 2, share=False)
        gxy = derivative_planes(image, sigma, 1, 1, share=False)
    est = np.empty(3)
    for c in range(3):
        if njet == 0:
            data = planes[c] if sigma == 0 else np.abs(planes[c])
            own = sigma != 0  # data is a temporary (not the shared planes)
            est[c] = minkowski_mean(data.ravel() if everything else data[keep], p, overwrite=own or not everything)
        else:
            terms = (gx[c], gy[c]) if njet == 1 else (gxx[c], gyy[c], gxy[c])
            est[c] = _edge_minkowski(terms, keep, everything, p)
    return finish(est)


#: Image rows per band of :func:`_edge_minkowski` (its temporaries stay in the L2 cache).
EDGE_BAND_ROWS = 16


def edge_strength(terms: tuple[np.ndarray, ...]) -> np.ndarray:
    """The edge strength of one channel from its derivatives (any equal shapes; a new float64 array).

    ``(Lx, Ly)``: ``sqrt(Lx^2 + Ly^2)``; ``(Lxx, Lyy, Lxy)``: ``sqrt(Lxx^2 + Lyy^2 + 4 Lxy^2)``
    (``norm_derivative.m``), summed in that order.
    """
    data = terms[0] * terms[0]
    data += terms[1] * terms[1]
    if len(terms) == 3:
        xy = terms[2] * terms[2]
        xy *= 4.0
        data += xy
    return np.sqrt(data, out=data)


def _edge_minkowski(terms: tuple[np.ndarray, ...], keep: np.ndarray, everything: bool, p: float) -> float:
    """``minkowski_mean`` of :func:`edge_strength` of (H, W) derivative planes at the ``keep`` pixels.

    A band of :data:`EDGE_BAND_ROWS` rows at a time (the same element-wise operations as on the
    whole image): the kept values are gathered in image order into one array, their maximum taken
    on the way (exact in any order; NaN propagates), then
    :func:`~ccnord_usd.constancy._image.minkowski_mean_given_max`: the same value bit for bit as
    ``minkowski_mean(edge_strength(terms)[keep], p)``, without the full-size temporaries.
    """
    h = keep.shape[0]
    values = np.empty(keep.size if everything else int(np.count_nonzero(keep)))
    pos, top = 0, np.float64(-np.inf)
    for r0 in range(0, h, EDGE_BAND_ROWS):
        band = edge_strength(tuple(t[r0 : r0 + EDGE_BAND_ROWS] for t in terms))
        kept = band.ravel() if everything else band[keep[r0 : r0 + EDGE_BAND_ROWS]]
        if kept.size:
            values[pos : pos + kept.size] = kept
            top = np.maximum(top, kept.max())
            pos += kept.size
    if values.size == 0:
        return 0.0
    return minkowski_mean_given_max(values, float(top), p, overwrite=True)
