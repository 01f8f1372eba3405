"""Gaussian derivatives of image channels, following van de Weijer's ``gDer.m``.

Kernel (1-D, separable), for ``sigma > 0``: support ``x = -r..r`` with
``r = floor(3 sigma + 0.5)`` (the Gaussian is cut off at 3 sigma), sampled
``G(x) = exp(-x^2 / (2 sigma^2))`` and

* order 0: ``G / sum(G)`` (sums to 1);
* order 1: ``-x G``, scaled so that ``sum(x k) = 1`` (a unit ramp gives exactly 1);
* order 2: ``(x^2 / sigma^4 - 1 / sigma^2) G``, made zero-mean (its mean is
  subtracted, so a constant gives exactly 0) and then scaled so that
  ``sum(x^2 k / 2) = 1`` (a parabola ``x^2 / 2`` gives exactly 1).

scipy's ``gaussian_filter(order=...)`` kernels are not normalised this way (its
2nd-order kernel is not zero-mean and has ``sum(x^2 k / 2) = 0.921`` at sigma 2),
which changes the balance of ``Lxx``, ``Lyy`` and ``Lxy`` in the 2nd-order edge
strength.  The image is filtered by correlation (MATLAB ``filter2``) after
replicating its edge pixels (``fill_border.m``; scipy ``mode='nearest'``), so
the result has the input's size.  ``sigma = 0`` (which gDer cannot do: its
kernel is 0/0) means no filtering (order 0) or central differences (order > 0).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy import ndimage

from ccnord_usd.constancy.methods._correlate import correlate1d_nearest

TRUNCATE = 3.0


def kernel_radius(sigma: float) -> int:
    """Half-width of the kernels: ``floor(3 sigma + 0.5)`` pixels (gDer's ``filtersize``)."""
    return int(math.floor(TRUNCATE * float(sigma) + 0.5))


@functools.lru_cache(maxsize=64)
def _kernel(sigma: float, order: int) -> np.ndarray:
    r = kernel_radius(sigma)
    x = np.arange(-r, r + 1, dtype=np.float64)
    g = np.exp(x * x / (-2.0 * sigma * sigma)) / (math.sqrt(2.0 * math.pi) * sigma)
    if order == 0:
        k = g / g.sum()
    elif order == 1:
        k = -(x / sigma**2) * g
        k = k / np.sum(x * k)
    elif order == 2:
        k = (x * x / sigma**4 - 1.0 / sigma**2) * g
        k = k - k.sum() / k.size
        k = k / np.sum(0.5 * x * x * k)
    else:
        raise ValueError(f"derivative order must be 0, 1 or 2, got {order}")
    k.setflags(write=False)
    return k


def gder_kernel(sigma: float, order: int) -> np.ndarray:
    """The 1-D correlation kernel of ``gDer`` (float64, length ``2 r + 1``); see the module docstring."""
    if not sigma > 0:
        raise ValueError(f"sigma must be > 0 for a Gaussian kernel, got {sigma}")
    return _kernel(float(sigma), int(order))


def gaussian_derivative(channel: np.ndarray, sigma: float, dx: int, dy: int) -> np.ndarray:
    """The (dy, dx)-th Gaussian derivative of a 2-D array (x = column, y = row), gDer's kernels.

    The output has the input's dtype (float32 stays float32; scipy accumulates in float64).
    """
    if sigma > 0:
        out = ndimage.correlate1d(channel, gder_kernel(sigma, dx), axis=1, mode="nearest")
        return ndimage.correlate1d(out, gder_kernel(sigma, dy), axis=0, mode="nearest", output=out)
    out = channel
    for axis, n in ((1, dx), (0, dy)):
        for _ in range(n):
            out = np.gradient(out, axis=axis) if out.shape[axis] > 1 else np.zeros_like(out)
    return np.array(out, copy=True)


def _x_pass(image: np.ndarray, sigma: float, order: int) -> np.ndarray:
    """gDer's first (along-row, x) correlation of every signed float64 plane of ``image`` (shared)."""
    from ccnord_usd.constancy._image import shared, signed_planes64

    def compute() -> np.ndarray:
        planes = signed_planes64(image)[0]
        return correlate1d_nearest(planes, gder_kernel(sigma, order), axis=2)  # scipy's bits, in bands

    return shared(image, ("gder_x", float(sigma), int(order)), compute)


def derivative_planes(image: np.ndarray, sigma: float, dx: int, dy: int, *, share: bool = True) -> np.ndarray:
    """The (dy, dx)-th gDer derivative of every channel of ``image``: (3, H, W) float64.

    The channels are those of :func:`ccnord_usd.constancy._image.signed_planes64` (signed,
    divided by the power of two that puts the peak in [1, 2): exact), so a channel's
    derivative is :func:`gaussian_derivative` of that plane, bit for bit (the same
    sums as scipy's correlations, :mod:`._correlate`).  Inside
    :func:`ccnord_usd.constancy._image.shared_image_work` the x-passes, and with ``share``
    the result, are computed once per image: the 1st-order Gray-Edge, the 2nd-order
    Gray-Edge and Weighted Gray-Edge use the same ones at sigma 2.  The result may be
    read-only; do not modify it.  ``sigma > 0``; ``sigma = 0`` falls back to
    :func:`gaussian_derivative` per channel (central differences), unshared.
    """
    from ccnord_usd.constancy._image import shared, signed_planes64

    if not sigma > 0:
        planes = signed_planes64(image)[0]
        return np.stack([gaussian_derivative(planes[c], sigma, dx, dy) for c in range(planes.shape[0])])

    def compute() -> np.ndarray:  # the y-pass in row bands: scipy's bits, faster (._correlate)
        return correlate1d_nearest(_x_pass(image, sigma, dx), gder_kernel(sigma, dy), axis=1)

    if not share:
        return compute()
    return shared(image, ("gder", float(sigma), int(dx), int(dy)), compute)
