"""van de Weijer, Gevers and Gijsenij's general framework ``general_cc(njet, p, sigma)``.

The estimate of channel c is the Minkowski p-norm over the kept pixels of the
n-th order Gaussian-derivative edge strength of channel c (n = 0: the smoothed
channel itself).  Gray World is (0, 1, 0), Shades of Gray (0, p, 0), White
Patch (0, inf, 0), Gray-Edge (1 or 2, p, sigma).  Kept pixels: not saturated
(max channel >= ``saturation_level``, dilated 3x3), not within ``sigma + 1``
pixels of the border, and inside the user mask.

References
----------
J. van de Weijer, Th. Gevers, A. Gijsenij, "Edge-Based Color Constancy",
IEEE TIP 16(9), 2007 (and the authors' ``general_cc.m``).
"""

from __future__ import annotations

import math

import numpy as np

from ccnord_usd.constancy._image import (
    as_linear_image,
    as_scaled_planes,
    as_mask,
    finish,
    minkowski_mean,
    or_all,
    remove_border,
    saturation_keep,
)
from ccnord_usd.constancy.methods._derivatives import gaussian_derivative, gradient_magnitude, second_order_magnitude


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
        Pixels whose largest channel reaches it are removed (3x3 dilated).  The
        reference uses the clip level of the data (255 for 8-bit); the rendered
        datasets are exposure-scaled to [0, 1], so the default is 1.0.

    Notes
    -----
    With derivatives or smoothing (``njet > 0`` or ``sigma > 0``) the image is
    filtered in float32 after division by its peak (statistics in float64);
    Gray World / Shades of Gray / White Patch work in float64.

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
    if njet == 0 and sigma == 0:
        img = as_linear_image(image, planes=True)  # plain statistics: float64, exact
        scale = 1.0
    else:
        # Filtering: float32 planes divided by the peak (derivative squares cannot overflow).
        img, scale = as_scaled_planes(image)
    keep = kept_pixels(img, mask, saturation_level, int(math.floor(sigma)) + 1, scale)
    if not float(img.max()) > 0.0:
        return finish(np.zeros(3))
    everything = bool(keep.all())
    est = np.empty(3)
    for c in range(3):
        ch = img[c]
        if njet == 0:
            data = gaussian_derivative(ch, sigma, 0, 0) if sigma > 0 else ch
            data = np.abs(data)
        elif njet == 1:
            data = gradient_magnitude(ch, sigma)
        else:
            data = second_order_magnitude(ch, sigma)
        est[c] = minkowski_mean(data.ravel() if everything else data[keep], p)
    return finish(est)
