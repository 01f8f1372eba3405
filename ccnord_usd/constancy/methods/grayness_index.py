"""Grayness Index (GI, Qian et al. 2019): average the grayest pixels.

A port of the authors' ``GPconstancy_GI.m`` with the settings of their
``runme.m`` (see :mod:`ccnord_usd.constancy.methods._grayness` for the shared
kernels):

1. 7x7 mean filter (wrap-around) of each channel; exact zeros after it are
   masked and set to ``eps``.
2. GI = sqrt(|d log(r/(r+g+b))|^2 + |d log(b/(r+g+b))|^2), with ``DerivGauss.m``'s
   unnormalised derivative of Gaussian (sigma 0.5, replicated edges).
3. Masked (given the largest GI of the map): saturated (max channel >=
   ``saturation_level``), dark (channel sum <= ``dark_level``), outside the user
   mask, zero after the filter, and low contrast (every channel's derivative
   magnitude of the filtered image <= ``delta``, on ``DerivGauss.m``'s scale:
   0.4425 per unit step for sigma 0.5).
4. 7x7 mean filter (wrap-around) of the GI map; ``N = floor(npre_percent * H *
   W / 100)``; every pixel whose filtered GI is <= the N-th smallest is chosen
   (ties at the threshold are all chosen, as in the reference); the estimate is
   the mean of their RGB values.

Everything runs in float64 on the image as given (no rescaling): the ranking
is decided by differences near round-off on evenly shaded surfaces.

Deviations from the reference (measured in ``docs/benchmark.md``): negative
pixels (noise) follow the project's policy (the reference takes the logarithm
of a negative number and fails); when every pixel is masked the pixels are
ranked without masks (the reference then picks a subset decided by the mean
filter's round-off); at least one pixel is chosen on tiny images (the
reference indexes element 0 and fails).  The thresholds are absolute, for
images with white level 1, as in the reference.

References
----------
Y. Qian, J.-K. Kamarainen, J. Nikkanen, J. Matas, "On Finding Gray Pixels", CVPR 2019.
Code: github.com/yanlinqian/Grayness-Index (``greypixel_kaifu``).
"""

from __future__ import annotations

import numpy as np

from ccnord_usd.constancy._image import as_mask, channel_max, channel_sum, finish
from ccnord_usd.constancy.methods._grayness import (
    box7,
    gray_pixel_planes,
    grayest_threshold,
    log_chroma_grayness,
    number_of_gray_pixels,
)


def grayness_index(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    npre_percent: float = 0.1,
    delta: float = 1e-4,
    saturation_level: float | None = 0.95,
    dark_level: float = 0.0315,
) -> np.ndarray:
    """Grayness Index estimate (unit-norm RGB).

    Parameters
    ----------
    image
        (H, W, 3) linear RGB, white level 1 (the thresholds are absolute).
        Black pixels are masked (dark), saturated ones too; NaN / Inf raise
        :class:`~ccnord_usd.constancy._image.InvalidImageError`.
    mask
        Optional (H, W) boolean, True where a pixel may be used.
    npre_percent
        Percentage of pixels averaged (0.1 %).
    delta
        Low-contrast threshold on ``DerivGauss.m``'s derivative scale.
    saturation_level, dark_level
        Masks: max channel >= saturation_level (None: off), channel sum <= dark_level.

    Returns
    -------
    numpy.ndarray
        (3,) float64 unit vector; neutral for a black image.
    """
    if not 0 < npre_percent <= 100:
        raise ValueError(f"npre_percent must be in (0, 100], got {npre_percent}")
    img = gray_pixel_planes(image)  # (3, H, W) float64, non-negative
    h, w = img.shape[1:]
    excluded = ~as_mask(mask, (h, w))
    if saturation_level is not None:
        excluded |= channel_max(img) >= saturation_level
    excluded |= channel_sum(img) <= dark_level
    gi, low, zero = log_chroma_grayness(img, delta=delta, need=~excluded)
    excluded |= zero
    excluded |= low  # every channel's |d channel| <= delta
    excluded |= np.isinf(gi)
    if excluded.all():
        excluded[:] = False  # documented fallback: rank every pixel
    if excluded.any():
        gi[excluded] = gi.max()
    gi = box7(gi)
    threshold = grayest_threshold(gi, number_of_gray_pixels(npre_percent, h, w))
    chosen = gi <= threshold
    est = img[:, chosen].mean(axis=1)
    return finish(est)
