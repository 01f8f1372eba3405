"""Double-opponent cells based colour constancy (DOCC), after Gao, Yang, Li and Li (2015).

No readable reference code or parameter list was found (see
docs/benchmark.md), so this is our reconstruction of the model the paper
describes, with our parameter choices:

1. Single-opponent (SO) cells with unbalanced cone weights: from the image
   smoothed with a Gaussian of ``sigma`` (1 px), four SO channels
   R + w G, G + w R, B + w Y, Y + w B with Y = (R + G) / 2 and ``w = -0.6``
   (unbalanced: |w| < 1, which keeps the transform invertible).
2. Double-opponent (DO) cells: centre-surround on each SO channel,
   ``DO = SO - k * G_{3 sigma} * SO`` with ``k = 1`` (uniform regions give 0:
   DO cells respond to colour edges), half-wave rectified (ON-centre cells).
3. The rectified DO responses are transformed back to R, G, B with the
   inverse of the 2 x 2 cone-weight transforms (Y's share goes back to R and G),
   and the illuminant is the Minkowski ``p``-norm (p = 2) of their absolute
   values per channel over the kept pixels (not saturated, 3x3 dilated).

On a gray scene under any light every DO response is the light times a
common edge signal, so the estimate is exact; on coloured scenes it behaves
like a rectified difference-of-Gaussians Gray-Edge.

References
----------
S.-B. Gao, K.-F. Yang, C.-Y. Li, Y.-J. Li, "Color Constancy Using
Double-Opponency", IEEE TPAMI 37(10), 2015.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from ccnord_usd.constancy._image import as_linear_image, finish, minkowski_mean
from ccnord_usd.constancy.methods.general import kept_pixels


def _smooth(a: np.ndarray, s: float) -> np.ndarray:
    return ndimage.gaussian_filter(a, s, mode="nearest", truncate=3.0)


def docc(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    sigma: float = 1.0,
    cone_weight: float = -0.6,
    surround_ratio: float = 3.0,
    surround_weight: float = 1.0,
    p: float = 2.0,
    saturation_level: float | None = 1.0,
) -> np.ndarray:
    """DOCC estimate (unit-norm RGB).

    Parameters
    ----------
    sigma
        Receptive-field scale of the SO cells (pixels, > 0).
    cone_weight
        ``w`` in (-1, 0]: weight of the opponent cone input.
    surround_ratio, surround_weight
        DO surround scale (x sigma) and weight ``k``.
    p
        Minkowski norm of the pooling.
    """
    if not -1.0 < cone_weight <= 0.0:
        raise ValueError(f"cone_weight must be in (-1, 0], got {cone_weight}")
    if not sigma > 0:
        raise ValueError(f"sigma must be > 0, got {sigma}")
    img = as_linear_image(image, planes=True)
    keep = kept_pixels(img, mask, saturation_level, 0)
    peak = float(img.max())
    if not peak > 0.0:
        return finish(np.zeros(3))
    img /= peak
    w = float(cone_weight)
    # The SO/DO stages are linear up to the rectification, so filter R, G, B and
    # Y = (R+G)/2 once: DoG(a R + b G) = a DoG(R) + b DoG(G).
    dog = np.empty_like(img)
    for c in range(3):
        centre = _smooth(img[c], sigma)
        dog[c] = centre - surround_weight * _smooth(centre, sigma * np.sqrt(surround_ratio**2 - 1.0))
    if keep.all():
        r, g, b = dog[0].ravel(), dog[1].ravel(), dog[2].ravel()
    else:
        r, g, b = dog[0][keep], dog[1][keep], dog[2][keep]
    y = 0.5 * (r + g)
    rg = np.maximum(r + w * g, 0.0)
    gr = np.maximum(g + w * r, 0.0)
    by = np.maximum(b + w * y, 0.0)
    yb = np.maximum(y + w * b, 0.0)
    det = 1.0 - w * w
    r_back = (rg - w * gr) / det
    g_back = (gr - w * rg) / det
    b_back = (by - w * yb) / det
    y_back = (yb - w * by) / det
    # Y = (R + G) / 2: its recovered part goes back to R and G equally.
    est = np.array(
        [
            minkowski_mean(np.abs(r_back) + 0.5 * np.abs(y_back), p),
            minkowski_mean(np.abs(g_back) + 0.5 * np.abs(y_back), p),
            minkowski_mean(np.abs(b_back), p),
        ]
    )
    return finish(est)
