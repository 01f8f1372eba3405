"""Gaussian derivatives of image channels (van de Weijer's ``gDer`` convention).

Kernels are sampled Gaussians (derivatives) truncated at 3 sigma, images are
extended by replicating the edge pixel (MATLAB ``imfilter(..., 'replicate')``,
scipy ``mode='nearest'``).  ``sigma = 0`` means no filtering (order 0) or
central differences (order > 0).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

TRUNCATE = 3.0


def gaussian_derivative(channel: np.ndarray, sigma: float, dx: int, dy: int) -> np.ndarray:
    """The (dy, dx)-th Gaussian derivative of a 2-D array (x = column, y = row)."""
    if sigma > 0:
        return ndimage.gaussian_filter(channel, sigma, order=(dy, dx), mode="nearest", truncate=TRUNCATE)
    out = channel
    for axis, n in ((1, dx), (0, dy)):
        for _ in range(n):
            out = np.gradient(out, axis=axis) if out.shape[axis] > 1 else np.zeros_like(out)
    return np.array(out, copy=True)


def gradient_magnitude(channel: np.ndarray, sigma: float) -> np.ndarray:
    """sqrt(Lx^2 + Ly^2) of the Gaussian-smoothed channel."""
    gx = gaussian_derivative(channel, sigma, 1, 0)
    gy = gaussian_derivative(channel, sigma, 0, 1)
    np.multiply(gx, gx, out=gx)
    np.multiply(gy, gy, out=gy)
    gx += gy
    return np.sqrt(gx, out=gx)


def second_order_magnitude(channel: np.ndarray, sigma: float) -> np.ndarray:
    """sqrt(Lxx^2 + 4 Lxy^2 + Lyy^2), van de Weijer's 2nd-order edge strength."""
    gxx = gaussian_derivative(channel, sigma, 2, 0)
    gyy = gaussian_derivative(channel, sigma, 0, 2)
    gxy = gaussian_derivative(channel, sigma, 1, 1)
    np.multiply(gxx, gxx, out=gxx)
    np.multiply(gyy, gyy, out=gyy)
    np.multiply(gxy, gxy, out=gxy)
    gxy *= gxy.dtype.type(4.0)
    gxx += gyy
    gxx += gxy
    return np.sqrt(gxx, out=gxx)
