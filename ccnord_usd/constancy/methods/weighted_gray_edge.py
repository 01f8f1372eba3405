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
with a zero channel is inverted as 1e12 (the reference divides by 0: NaN).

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
    as_planes64,
    dilate33,
    finish,
    integer_power,
    or_all,
    remove_border,
)
from ccnord_usd.constancy.methods._derivatives import gaussian_derivative

_SQRT3 = math.sqrt(3.0)
_INV_SQRT3 = 1.0 / math.sqrt(3.0)


class _ReferenceSaturation:
    """weightedGE.m's saturation test: ``max == level`` on its cumulatively corrected image, 3x3 dilated.

    The reference divides its image by ``sqrt(3) * ill`` in every iteration.  The
    corrected image is built only once some pixel could reach the level (the
    channel maxima divided by the divisors so far, with a margin for rounding)
    and is then divided in place each iteration, as the reference does.
    """

    def __init__(self, arr: np.ndarray, level: float, where: np.ndarray) -> None:
        self.arr, self.level, self.where = arr, float(level), where
        self.xmax = arr.reshape(-1, 3).max(axis=0).astype(np.float64)  # per channel maximum of the input
        self.divisors: list[np.ndarray] = []
        self.image: np.ndarray | None = None

    def drop(self, ill: np.ndarray) -> np.ndarray | None:
        """Bool over the candidate pixels: removed in this iteration (None: none, or all of them)."""
        d = _SQRT3 * ill  # the first one is exactly 1: sqrt(3) * (1 / sqrt(3))
        self.divisors.append(d)
        with np.errstate(divide="ignore", invalid="ignore"):  # a zero channel: the reference divides by 0 too
            if self.image is not None:
                self.image /= d[:, None, None]
            else:
                bound = np.nan_to_num(self.xmax / np.prod(self.divisors, axis=0), nan=0.0)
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
    """
    if max_iterations < 1:
        raise ValueError(f"max_iterations must be >= 1, got {max_iterations}")
    if not p > 0:
        raise ValueError(f"Minkowski norm p must be > 0, got {p}")
    img, _, arr = as_planes64(image, negative="keep")  # float64 / 2**k (exact), signed
    h, w = arr.shape[:2]
    base = or_all(remove_border(as_mask(mask, (h, w)), int(math.floor(sigma)) + 1))
    # Derivatives of the candidate pixels (1-D float64 arrays), computed once.
    dx = np.empty((3, int(base.sum())))
    dy = np.empty_like(dx)
    for c in range(3):
        dx[c] = gaussian_derivative(img[c], sigma, 1, 0)[base]
        dy[c] = gaussian_derivative(img[c], sigma, 0, 1)[base]
    del img
    mag2 = dx * dx + dy * dy  # per channel squared edge strength
    moving = mag2.max(axis=0) > 0.0  # zero gradients add nothing (the reference masks them: no 0/0)
    if not moving.any():
        return finish(np.zeros(3))  # no edges at all: nothing to weigh
    if not moving.all():
        dx, dy, mag2 = dx[:, moving], dy[:, moving], mag2[:, moving]
    top = float(mag2.max())
    dx *= 1.0 / math.sqrt(top)  # strongest edge 1: squares and powers cannot overflow
    dy *= 1.0 / math.sqrt(top)
    mag2 *= 1.0 / top
    mag = np.sqrt(mag2)
    if math.isinf(p):
        magp, wexp = mag, kappa / 2.0  # the maximum of w |grad I_c|
    else:
        magp = integer_power(mag, p)
        wexp = kappa * p / 2.0  # (w |grad I_c|)^p = min(S^2 / |grad|^2, 1)^(kappa p / 2) |grad I_c|^p
    # Where base pixels sit in the image, for the reference's saturation test (max == level, dilated).
    where = np.flatnonzero(base.ravel())
    if not moving.all():
        where = where[moving]
    saturation = None if saturation_level is None else _ReferenceSaturation(arr, saturation_level, where)
    ill = np.full(3, _INV_SQRT3)  # the previous iteration's estimate (white to start)
    total = np.ones(3)  # cumulative illuminant (product of the iterations' estimates)
    cos_tol = math.cos(math.radians(tolerance_deg))
    for _ in range(int(max_iterations)):
        inv = 1.0 / np.maximum(total, 1e-12)  # a zero channel of the estimate must not give inf
        s2 = inv @ dx  # sum_c of the corrected derivatives (sqrt(3) S), one pass over the three rows
        s2 *= s2
        sy = inv @ dy
        sy *= sy
        s2 += sy
        s2 *= 1.0 / 3.0  # S^2 of the corrected image
        grad2 = (inv * inv) @ mag2  # |grad|^2 of the corrected image
        np.divide(s2, grad2, out=s2)  # grad2 > 0: zero gradients were dropped
        np.minimum(s2, 1.0, out=s2)  # the weight is capped at 1
        wp = integer_power(s2, wexp) if kappa > 0 else np.ones_like(s2)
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
