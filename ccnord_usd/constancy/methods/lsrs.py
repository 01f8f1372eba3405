"""Local surface reflectance statistics (LSRS, Gao et al. 2014).

The image is divided into non-overlapping ``patch_size`` x ``patch_size``
blocks; in each block the per-channel maximum is taken as the local white, so
the local surface reflectance of a pixel is ``R_c = I_c / max_block I_c``.
The illuminant is ``e_c = sum I_c / sum R_c`` (the mean intensity divided by
the mean local reflectance).  Computed exactly from per-block sums and maxima.
Blocks whose channel maximum is 0 contribute nothing to that channel.
Default ``patch_size = 100`` pixels (edge blocks are smaller).

References
----------
S. Gao, W. Han, K. Yang, C. Li, Y. Li, "Efficient Color Constancy with Local
Surface Reflectance Statistics", ECCV 2014.
"""

from __future__ import annotations


import numpy as np

from ccnord_usd.constancy._image import as_linear_image, as_mask, finish, saturation_keep


def _blocks(arr: np.ndarray, b: int) -> np.ndarray:
    """Zero-pad (C, H, W) to multiples of ``b`` and view as (C, nby, b, nbx, b)."""
    c, h, w = arr.shape
    ph, pw = -h % b, -w % b
    if ph or pw:
        arr = np.pad(arr, ((0, 0), (0, ph), (0, pw)))
    return arr.reshape(c, (h + ph) // b, b, (w + pw) // b, b)


def lsrs(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    patch_size: int = 100,
    saturation_level: float | None = 1.0,
) -> np.ndarray:
    """LSRS estimate (unit-norm RGB)."""
    if patch_size < 1:
        raise ValueError(f"patch_size must be >= 1, got {patch_size}")
    img = as_linear_image(image, planes=True)
    keep = as_mask(mask, img.shape[1:]) & saturation_keep(img, saturation_level, dilate=False)
    peak = float(img.max())
    if not peak > 0.0:
        return finish(np.zeros(3))
    img *= 1.0 / peak
    if keep.any() and not keep.all():
        img *= keep  # masked pixels count in neither the sums nor the block maxima
    blk = _blocks(img, int(patch_size))
    sums = blk.sum(axis=(2, 4))  # (3, nby, nbx)
    maxs = blk.max(axis=(2, 4))
    refl = np.divide(sums, maxs, out=np.zeros_like(sums), where=maxs > 0.0)
    num = sums.sum(axis=(1, 2))
    den = refl.sum(axis=(1, 2))
    est = np.divide(num, den, out=np.zeros(3), where=den > 0.0)
    return finish(est)
