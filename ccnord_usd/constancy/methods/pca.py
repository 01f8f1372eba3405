"""PCA-based illuminant estimation (Cheng, Prasad and Brown 2014).

Pixels are ranked by their projection on the Gray World direction; the
``percent`` % with the largest and the ``percent`` % with the smallest
projection are kept (bright and dark pixels span the illuminant direction);
the estimate is the principal eigenvector of ``X^T X`` of those pixels (no mean
centring), with its sign made non-negative.  Default ``percent = 3.5``.
Black pixels (all channels 0) and saturated pixels are excluded first.
Projections and selection run on float32 planes divided by the image peak;
the Gram matrix of the selected pixels is accumulated in float64.

References
----------
D. Cheng, D. K. Prasad, M. S. Brown, "Illuminant estimation for color
constancy: why spatial-domain methods work and the role of the color
distribution", JOSA A 31(5), 2014.
"""

from __future__ import annotations

import math

import numpy as np

from ccnord_usd.constancy._image import as_mask, as_scaled_planes, channel_max, finish, or_all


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
    img, scale = as_scaled_planes(image)  # float32 planes divided by the peak (no overflow in X^T X)
    cmax = channel_max(img)
    keep = as_mask(mask, img.shape[1:]) & (cmax > 0.0)
    if saturation_level is not None:
        keep &= cmax < saturation_level / scale
    keep = or_all(keep)
    x = img.reshape(3, -1)  # (3, N), no copy
    if not float(cmax.max()) > 0.0:
        return finish(np.zeros(3))
    kf = keep.ravel()
    everything = bool(kf.all())
    kept = None if everything else np.flatnonzero(kf)
    n = x.shape[1] if everything else len(kept)
    gw = x.sum(axis=1, dtype=np.float64) if everything else x.sum(axis=1, dtype=np.float64, where=kf[None, :])
    gw /= math.sqrt(float(gw @ gw))  # Gray World direction of the kept pixels
    g32 = gw.astype(np.float32)
    proj = g32[0] * x[0] + g32[1] * x[1] + g32[2] * x[2]
    k = max(1, int(math.ceil(n * percent / 100.0)))
    if 2 * k < n:
        pk = proj if everything else proj[kept]
        order = np.argpartition(pk, (k - 1, n - k))
        pick = np.concatenate([order[:k], order[n - k :]])
        sel = x[:, pick if everything else kept[pick]]
    else:
        sel = x if everything else x[:, kept]
    sel = sel.astype(np.float64)
    gram = sel @ sel.T
    _, vecs = np.linalg.eigh(gram)
    v = vecs[:, -1]
    if v.sum() < 0:
        v = -v
    return finish(v)
