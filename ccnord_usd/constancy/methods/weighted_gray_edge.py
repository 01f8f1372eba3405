"""Weighted Gray-Edge: Gray-Edge with photometric edge weights favouring specular edges.

Each pixel's 1st-order edge is weighted by ``w = (|S| / |grad|)^kappa`` where
``S`` is the specular variant (the derivative projected on the current
illuminant direction, i.e. on (1,1,1)/sqrt(3) of the image corrected with the
current estimate) and ``|grad|`` the full colour gradient magnitude
(``w <= 1`` by Cauchy-Schwarz).  The estimate is refined iteratively: correct,
re-weight, re-estimate, until the new estimate is within ``tolerance_deg`` of
white or ``max_iterations`` is reached.  Because derivatives are linear, the
correction is applied to the derivatives (computed once), which is equivalent
to re-filtering the corrected image.

Defaults (Gijsenij et al. 2012, reference ``weightedGE.m``): kappa = 10, p = 5,
sigma = 2, at most 100 iterations, stop within 0.05 degrees.

Flat regions (``|grad| = 0``) get weight 0 (no 0/0).

References
----------
A. Gijsenij, Th. Gevers, J. van de Weijer, "Improving Color Constancy by
Photometric Edge Weighting", IEEE TPAMI 34(5), 2012.
"""

from __future__ import annotations

import math

import numpy as np

from ccnord_usd.constancy._image import as_scaled_planes, finish, integer_power, minkowski_mean
from ccnord_usd.constancy.methods._derivatives import gaussian_derivative
from ccnord_usd.constancy.methods.general import kept_pixels

_INV_SQRT3 = 1.0 / math.sqrt(3.0)


def weighted_gray_edge(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    kappa: float = 10.0,
    p: float = 5.0,
    sigma: float = 2.0,
    max_iterations: int = 100,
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
        Bound on the refinement loop (>= 1).
    tolerance_deg
        Stop when an iteration's estimate is within this angle of white.
    """
    if max_iterations < 1:
        raise ValueError(f"max_iterations must be >= 1, got {max_iterations}")
    img, scale = as_scaled_planes(image)  # float32, divided by the peak
    keep = kept_pixels(img, mask, saturation_level, int(math.floor(sigma)) + 1, scale)
    # Derivatives of the kept pixels only (1-D float32 arrays), computed once.
    dx = np.empty((3, int(keep.sum())), dtype=np.float32)
    dy = np.empty_like(dx)
    for c in range(3):
        dx[c] = gaussian_derivative(img[c], sigma, 1, 0)[keep]
        dy[c] = gaussian_derivative(img[c], sigma, 0, 1)[keep]
    scale = max(float(np.abs(dx).max(initial=0.0)), float(np.abs(dy).max(initial=0.0)))
    if not scale > 0.0 or not scale >= 1e-30:  # no edges at all: nothing to weigh
        return finish(np.zeros(3))
    dx *= np.float32(1.0 / scale)  # strongest edge 1: squares cannot overflow or underflow to 0
    dy *= np.float32(1.0 / scale)
    mag2 = dx * dx + dy * dy  # per channel squared edge strength
    mag = np.sqrt(mag2)
    total = np.ones(3)  # cumulative illuminant (product of the iterations' estimates)
    cos_tol = math.cos(math.radians(tolerance_deg))
    for _ in range(int(max_iterations)):
        inv = (1.0 / np.maximum(total, 1e-12)).astype(np.float32)
        sx = (dx[0] * inv[0] + dx[1] * inv[1] + dx[2] * inv[2]) * _INV_SQRT3
        sy = (dy[0] * inv[0] + dy[1] * inv[1] + dy[2] * inv[2]) * _INV_SQRT3
        spec2 = sx * sx + sy * sy
        grad2 = mag2[0] * inv[0] ** 2 + mag2[1] * inv[1] ** 2 + mag2[2] * inv[2] ** 2
        ratio2 = np.divide(spec2, grad2, out=np.zeros_like(spec2), where=grad2 > 0.0)
        np.minimum(ratio2, np.float32(1.0), out=ratio2)
        weight = integer_power(ratio2, kappa / 2.0) if kappa > 0 else np.ones_like(ratio2)
        est = np.array([minkowski_mean(weight * mag[c] * inv[c], p) for c in range(3)])
        if not (np.isfinite(est).all() and est.max() > 0.0):
            break
        est = est / math.sqrt(float(est @ est))
        total = total * est
        total /= total.max()
        if float(est.sum()) * _INV_SQRT3 >= cos_tol:
            break
    return finish(total)
