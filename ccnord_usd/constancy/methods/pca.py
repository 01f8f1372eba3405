"""PCA-based illuminant estimation (Cheng, Prasad and Brown 2014).

Pixels are ranked by their projection on the Gray World direction; the
``percent`` % with the largest and the ``percent`` % with the smallest
projection are kept (bright and dark pixels span the illuminant direction);
the estimate is the principal eigenvector of ``X^T X`` of those pixels (no mean
centring), with its sign made non-negative.  Default ``percent = 3.5``.
Black pixels (all channels 0) and saturated pixels are excluded first.

References
----------
D. Cheng, D. K. Prasad, M. S. Brown, "Illuminant estimation for color
constancy: why spatial-domain methods work and the role of the color
distribution", JOSA A 31(5), 2014.
"""

from __future__ import annotations

import math

import numpy as np

from ccnord_usd.constancy._image import as_linear_image, as_mask, channel_max, finish, or_all, saturation_keep


def pca(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    percent: float = 3.5,
    saturation_level: float | None = 1.0,
) -> np.ndarray:
    """PCA-based estimate (unit-norm RGB).

    Parameters
    ----------
    percent
        Percentage (0, 50] of pixels kept at each end of the projection ranking.
    """
    if not 0 < percent <= 50:
        raise ValueError(f"percent must be in (0, 50], got {percent}")
    img = as_linear_image(image, planes=True)
    keep = as_mask(mask, img.shape[1:]) & saturation_keep(img, saturation_level, dilate=False)
    keep &= channel_max(img) > 0.0
    keep = or_all(keep)
    x = img.reshape(3, -1)  # (3, N), no copy
    kf = keep.ravel()
    n = int(kf.sum())
    peak = float(x.max())
    if not peak > 0.0:
        return finish(np.zeros(3))
    x *= 1.0 / peak  # scale-free: X^T X cannot overflow for HDR or underflow for tiny values
    gw = x @ kf.astype(np.float64) / n  # Gray World of the kept pixels
    gw /= math.sqrt(float(gw @ gw))
    proj = gw @ x
    k = max(1, int(math.ceil(n * percent / 100.0)))
    if 2 * k < n:
        low = np.where(kf, proj, np.inf)  # excluded pixels are never selected
        high = np.where(kf, -proj, np.inf)
        sel = x[:, np.concatenate([np.argpartition(low, k - 1)[:k], np.argpartition(high, k - 1)[:k]])]
    else:
        sel = x[:, kf]
    gram = sel @ sel.T
    _, vecs = np.linalg.eigh(gram)
    v = vecs[:, -1]
    if v.sum() < 0:
        v = -v
    return finish(v)
