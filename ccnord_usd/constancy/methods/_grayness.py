"""Per-pixel grayness measures shared by Grayness Index and MSGP (gray-pixel methods).

A gray surface under one light has the same log-contrast in every channel
(the light is a constant offset in log space), so channel differences of log
derivatives vanish at gray pixels.  Zeros are replaced by ``tiny`` before the
logarithm (no log(0)); the derivative-of-Gaussian magnitude uses sigma 0.5.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from ccnord_usd.constancy.methods._derivatives import gradient_magnitude

#: Replaces zeros before logarithms (the reference uses MATLAB ``eps``).
TINY = 2.220446049250313e-16


def box7(a: np.ndarray) -> np.ndarray:
    """7x7 mean filter with wrap-around borders (MATLAB ``imfilter(.., 'circular')``)."""
    return ndimage.uniform_filter(a, size=7, mode="wrap")


def log_chroma_grayness(img: np.ndarray, sigma: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Grayness Index map and the low-contrast test input of a (3, H, W) image.

    Returns
    -------
    gi, contrast
        ``gi = || (|d log(r/(r+g+b))|, |d log(b/(r+g+b))|) ||_2`` per pixel after a
        7x7 box filter of the image (Qian et al. 2019), and the per-pixel maximum
        over channels of ``|d channel|`` (for the low-contrast mask).
    """
    sm = np.empty_like(img)
    for c in range(3):
        sm[c] = box7(img[c])
    np.maximum(sm, sm.dtype.type(TINY), out=sm)
    contrast = np.maximum.reduce([gradient_magnitude(sm[c], sigma) for c in range(3)])
    log_norm = np.log(sm[0] + sm[1] + sm[2])
    lr = np.log(sm[0]) - log_norm
    lb = np.log(sm[2]) - log_norm
    gr = gradient_magnitude(lr, sigma)
    gb = gradient_magnitude(lb, sigma)
    gi = np.sqrt(gr * gr + gb * gb)
    return gi, contrast


def angular_grayness(img: np.ndarray, sigma: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Yang et al.'s edge-based gray-pixel measure (Qian et al.'s angular form) of a (3, H, W) image.

    Returns
    -------
    angle, flat
        The angle (radians) between ``(|d log R|, |d log G|, |d log B|)`` and
        (1, 1, 1) per pixel, and a mask of pixels where all three log
        derivatives vanish (no information).
    """
    m = np.empty_like(img)
    for c in range(3):
        m[c] = gradient_magnitude(np.log(np.maximum(img[c], TINY)), sigma)
    flat = (m[0] < TINY) & (m[1] < TINY) & (m[2] < TINY)
    np.maximum(m, m.dtype.type(TINY), out=m)
    norm = np.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
    cosang = (m[0] + m[1] + m[2]) / (norm * math.sqrt(3.0))
    np.clip(cosang, -1.0, 1.0, out=cosang)
    return np.arccos(cosang), flat


def smallest(values: np.ndarray, k: int) -> np.ndarray:
    """Indices of the ``k`` smallest values (sorted indices; deterministic for the same input)."""
    n = values.size
    k = max(1, min(int(k), n))
    if k == n:
        return np.arange(n)
    idx = np.argpartition(values, k - 1)[:k]
    return np.sort(idx)
