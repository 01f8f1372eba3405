"""Double-opponent cells based colour constancy (DOCC), after Gao, Yang, Li and Li (2015).

No readable reference code or parameter list was found (see
docs/benchmark.md), so this is our reconstruction of the model the paper
describes, with our parameter choices:

1. Single-opponent (SO) cells with unbalanced cone weights: from the image
   smoothed with a Gaussian of ``sigma`` (1 px), the opponent channels
   R + w G, G + w R and B + w Y with Y = (R + G) / 2 and ``w = -0.6``
   (unbalanced: |w| < 1 keeps the transform invertible).
2. Double-opponent (DO) cells: centre-surround on each SO channel,
   ``DO = SO - k * G_{3 sigma} * SO`` with ``k = 1``: uniform regions give 0,
   DO cells respond to colour edges.
3. The DO responses are transformed back to R, G, B with the inverse of the
   cone-weight transform, and the illuminant is the Minkowski ``p``-norm
   (``p = 2``) of their absolute values per channel over the kept pixels (not
   saturated, 3x3 dilated; user mask).

With linear cells, step 3's inverse undoes step 1 exactly, so the estimate
equals the pooled centre-surround (difference-of-Gaussians) response of each
channel; this implementation computes that directly, which is why ``w`` does
not appear below.  (We tried half-wave rectified ON cells before the inverse:
for strongly coloured lights an opponent coefficient changes sign and the
inverse mixes ON and OFF responses, giving errors of ~9 degrees on gray
scenes, so we kept the cells linear.)

References
----------
S.-B. Gao, K.-F. Yang, C.-Y. Li, Y.-J. Li, "Color Constancy Using
Double-Opponency", IEEE TPAMI 37(10), 2015.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy import ndimage

from ccnord_usd.constancy._image import as_scaled_planes, finish, minkowski_mean
from ccnord_usd.constancy.methods._correlate import correlate1d_nearest, kernel_symmetry
from ccnord_usd.constancy.methods.general import kept_pixels


@functools.lru_cache(maxsize=8)
def _gaussian_weights(s: float) -> np.ndarray | None:
    """The kernel ``scipy.ndimage.gaussian_filter1d(..., s, truncate=3.0)`` correlates with (None if not symmetric).

    Read from its response to a unit impulse: each response value is one weight times 1 plus
    zeros, so it is that weight exactly (a symmetric kernel's response is the kernel itself).
    """
    r = int(3.0 * float(s) + 0.5) + 2  # wider than its support: the outer values are exact zeros
    impulse = np.zeros(2 * r + 1)
    impulse[r] = 1.0
    resp = ndimage.gaussian_filter1d(impulse, s, mode="constant", cval=0.0, truncate=3.0)
    nz = np.flatnonzero(resp)
    w = resp[nz[0] : nz[-1] + 1] if nz.size else resp[r : r + 1]
    if w.size % 2 == 0 or kernel_symmetry(w) != 1:
        return None
    w.setflags(write=False)
    return w


def _smooth(a: np.ndarray, s: float) -> np.ndarray:
    """``scipy.ndimage.gaussian_filter(a, s, mode="nearest", truncate=3.0)`` of a 2-D array, bit for bit.

    As scipy does it: along axis 0 into an array of ``a``'s dtype, then along axis 1 (scipy does
    that in place, line by line through a buffer: the same as into a new array), in bands
    (:func:`~ccnord_usd.constancy.methods._correlate.correlate1d_nearest`).
    """
    w = _gaussian_weights(float(s))
    if w is None or a.ndim != 2:
        return ndimage.gaussian_filter(a, s, mode="nearest", truncate=3.0)
    return correlate1d_nearest(correlate1d_nearest(a, w, axis=0), w, axis=1)


def docc(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    sigma: float = 1.0,
    surround_ratio: float = 3.0,
    surround_weight: float = 1.0,
    p: float = 2.0,
    saturation_level: float | None = 1.0,
) -> np.ndarray:
    """DOCC estimate (unit-norm RGB).

    Parameters
    ----------
    sigma
        Receptive-field (centre) scale of the cells, pixels (> 0).
    surround_ratio, surround_weight
        Surround scale as a multiple of ``sigma`` (> 1) and its weight ``k``.
    p
        Minkowski norm of the pooling.
    """
    if not sigma > 0:
        raise ValueError(f"sigma must be > 0, got {sigma}")
    if not surround_ratio > 1:
        raise ValueError(f"surround_ratio must be > 1, got {surround_ratio}")
    img, scale = as_scaled_planes(image)  # float32, divided by the peak
    keep = kept_pixels(img, mask, saturation_level, 0, scale)
    if not float(img.max()) > 0.0:
        return finish(np.zeros(3))
    # The surround G_{3 sigma} is applied to the centre-smoothed signal as G_{sigma'} with
    # sigma'^2 = (3 sigma)^2 - sigma^2 (Gaussians compose by adding variances).
    extra = sigma * math.sqrt(surround_ratio**2 - 1.0)
    everything = bool(keep.all())
    est = np.empty(3)
    for c in range(3):
        centre = _smooth(img[c], sigma)
        do = centre - surround_weight * _smooth(centre, extra)
        np.abs(do, out=do)
        est[c] = minkowski_mean(do.ravel() if everything else do[keep], p, overwrite=True)
    return finish(est)
