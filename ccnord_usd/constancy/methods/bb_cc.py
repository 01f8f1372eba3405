"""Block-based colour constancy (BB-CC), after Ulucan, Ulucan and Ebner (ICASSP 2023).

No official code was found; this is our reading of the method's idea ("the
deviation of salient pixels" within blocks), with our parameter choices:

1. The image is divided into non-overlapping ``block_size`` x ``block_size``
   blocks (64 px; edge blocks smaller).
2. In each block the salient pixels are those whose brightness (R + G + B)
   deviates from the block mean brightness by more than ``k_std`` (1.0) block
   standard deviations; a block without such pixels (flat) uses all its pixels.
3. A block's estimate is the mean RGB of its salient pixels, normalised to
   unit sum; blocks with no light (sum 0) are skipped.
4. The global estimate is the mean of the block estimates weighted by each
   block's salient mean brightness (bright, contrasted blocks count more).

Kept pixels exclude saturated pixels (max >= ``saturation_level``) and the user mask.

References
----------
O. Ulucan, D. Ulucan, M. Ebner, "Block-Based Color Constancy: The Deviation of
Salient Pixels", ICASSP 2023.
"""

from __future__ import annotations

import numpy as np

from ccnord_usd.constancy._image import abs_planes64, as_mask, finish, saturation_keep


def bb_cc(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    block_size: int = 64,
    k_std: float = 1.0,
    saturation_level: float | None = 1.0,
) -> np.ndarray:
    """BB-CC estimate (unit-norm RGB)."""
    if block_size < 1:
        raise ValueError(f"block_size must be >= 1, got {block_size}")
    img = abs_planes64(image)  # float64 |I|, read-only (shared)
    keep = as_mask(mask, img.shape[1:]) & saturation_keep(img, saturation_level, dilate=False)
    if not keep.any():
        keep[:] = True
    peak = float(img.max())
    if not peak > 0.0:
        return finish(np.zeros(3))
    img = img * (1.0 / peak)
    b = int(block_size)
    h, w = keep.shape
    ph, pw = -h % b, -w % b
    if ph or pw:
        img = np.pad(img, ((0, 0), (0, ph), (0, pw)))
        keep = np.pad(keep, ((0, ph), (0, pw)))
    nby, nbx = img.shape[1] // b, img.shape[2] // b
    x = img.reshape(3, nby, b, nbx, b)  # views, no copies
    k = keep.reshape(nby, b, nbx, b)
    bright = (img[0] + img[1] + img[2]).reshape(nby, b, nbx, b)
    kf = k.astype(np.float64)
    count = kf.sum(axis=(1, 3))  # (nby, nbx)
    safe = np.maximum(count, 1.0)
    mean_b = (bright * kf).sum(axis=(1, 3)) / safe
    dev = np.abs(bright - mean_b[:, None, :, None])
    std_b = np.sqrt(((dev * dev) * kf).sum(axis=(1, 3)) / safe)
    salient = (dev > k_std * std_b[:, None, :, None]) & k
    n_sal = salient.sum(axis=(1, 3))
    flat_blocks = n_sal == 0
    if flat_blocks.any():
        salient |= flat_blocks[:, None, :, None] & k
        n_sal = salient.sum(axis=(1, 3))
    sal = salient.astype(np.float64)
    denom = np.maximum(n_sal, 1).astype(np.float64)
    block_rgb = np.stack([(x[c] * sal).sum(axis=(1, 3)) / denom for c in range(3)], axis=-1)  # (nby, nbx, 3)
    block_sum = block_rgb.sum(axis=2)
    use = (block_sum > 0.0) & (count > 0)
    if not use.any():
        return finish(np.zeros(3))
    chroma = block_rgb[use] / block_sum[use, None]
    weight = block_sum[use]
    est = (chroma * weight[:, None]).sum(axis=0) / weight.sum()
    return finish(est)
