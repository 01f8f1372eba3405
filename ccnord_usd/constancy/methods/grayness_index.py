"""Grayness Index (GI, Qian et al. 2019): average the grayest pixels.

Per pixel, after a 7x7 box filter of the image, GI is the L2 norm of the
derivative-of-Gaussian (sigma 0.5) magnitudes of the two log-chroma channels
log(r/(r+g+b)) and log(b/(r+g+b)); it is 0 where a pixel's log-contrast is the
same in every channel (a gray surface).  Excluded pixels (given the largest GI):
saturated (max channel >= ``saturation_level``), dark (channel sum <=
``dark_level``), zero after the box filter, low contrast (every channel's
derivative magnitude <= ``delta``), and outside the user mask.  The GI map is
box-filtered (7x7) again, the ``npre_percent`` % of pixels with the smallest GI
are chosen, and the estimate is the mean of their (unfiltered) RGB values.

Defaults from the official code (``runme.m``, ``GPconstancy_GI.m``): Npre = 0.1 %,
delta = 1e-4, saturated at 0.95 and dark at 0.0315 on images in [0, 1].  These
thresholds are absolute, as in the reference; HDR or very dark images fall back
to using all pixels when every pixel is excluded.

References
----------
Y. Qian, J.-K. Kamarainen, J. Nikkanen, J. Matas, "On Finding Gray Pixels", CVPR 2019.
"""

from __future__ import annotations

import numpy as np

from ccnord_usd.constancy._image import as_mask, as_scaled_planes, channel_max, channel_sum, finish, or_all
from ccnord_usd.constancy.methods._grayness import box7, log_chroma_grayness, smallest


def grayness_index(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    npre_percent: float = 0.1,
    delta: float = 1e-4,
    saturation_level: float | None = 0.95,
    dark_level: float = 0.0315,
) -> np.ndarray:
    """Grayness Index estimate (unit-norm RGB)."""
    if not 0 < npre_percent <= 100:
        raise ValueError(f"npre_percent must be in (0, 100], got {npre_percent}")
    img, scale = as_scaled_planes(image)  # float32, divided by the peak: thresholds scale too
    keep = as_mask(mask, img.shape[1:])
    if saturation_level is not None:
        keep &= channel_max(img) < saturation_level / scale
    keep &= channel_sum(img) > dark_level / scale
    gi, contrast = log_chroma_grayness(img)
    keep &= contrast > delta / scale
    keep = or_all(keep)
    top = float(gi.max())
    gi[~keep] = top
    gi = box7(gi)
    n = gi.size
    k = int(np.floor(npre_percent * n / 100.0))
    chosen = smallest(gi.ravel(), k)
    est = img.reshape(3, -1)[:, chosen].mean(axis=1, dtype=np.float64)
    return finish(est)
